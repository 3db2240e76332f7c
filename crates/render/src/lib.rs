//! Rendering: the arm pipeline and the one frame routine that draws a whole frame
//! (egui UI with the arm inside it) into whatever texture view it is handed, so the
//! window and the headless path show exactly the same pixels.

pub mod arm;
pub mod frame;
pub mod video;

pub use arm::{ArmCallback, ArmLayout, ArmPalette, ArmResources, ArmScene, GhostArm, ShapeInstance};
pub use frame::{FrameRenderer, Offscreen, PendingFrame};
