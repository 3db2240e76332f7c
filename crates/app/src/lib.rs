//! The application runtime (the worker thread that owns a running simulation, the
//! commands it takes and the snapshots it sends; the background jobs with their stop
//! tokens), the UI that reads them, and the headless path that draws the UI's frames
//! offscreen. The window is behind the feature `window`.

pub mod backlog;
pub mod compare;
pub mod headless;
pub(crate) mod jobs;
mod pacer;
pub mod ui;
pub mod worker;
