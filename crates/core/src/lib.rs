//! The pendubot's physics and control: the model (5.1)-(5.18), the laws, the
//! closed-loop simulation with its sensors and motor, scenarios and their typed keys,
//! the report, and the one stop flag every long loop polls. No GPU, no UI.

pub mod cancel;
pub mod control;
pub mod model;
pub mod output;
pub mod scenario;
pub mod sim;
pub mod summary;
