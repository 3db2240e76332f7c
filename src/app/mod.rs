//! The application runtime: the worker thread that owns a running simulation, the
//! commands it takes and the snapshots it sends. Above `scenario` and `sim`, below the UI.

pub mod backlog;
pub mod compare;
mod pacer;
pub mod worker;
