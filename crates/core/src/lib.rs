//! The pendubot's physics and control: the model (5.1)-(5.18), the laws, the
//! closed-loop simulation with its sensors and motor, scenarios and their typed keys,
//! the report, and the one stop flag every long loop polls. No GPU, no UI.
//!
//! A [`scenario::Scenario`] (a preset or a TOML file) is validated once into a
//! [`scenario::Setup`]: the plant, the controller's model of it, the supervisor with
//! its swing-up law and balancer, the sensors and motor, the start and the step. The
//! setup's [`sim::Simulation`] runs the closed loop by RK4; each [`sim::Sample`] holds
//! the state, the torque, the energy error `E~ = E - E_top` (5.13) and the swing-up's
//! Lyapunov function `V` (5.21).
//!
//! # Example
//!
//! The book's simulation (figure 5.2): link 1 horizontal at rest, the energy law
//! (5.33) with continuous feedback. `V` never grows, it falls by exactly the integral
//! of `dq1^2` (5.26), and the arm is still swinging up after ten seconds.
//!
//! ```
//! use pendubot_core::control::Mode;
//! use pendubot_core::scenario::Scenario;
//!
//! let setup = Scenario::preset("book-sim")?.setup()?;
//! let mut sim = setup.simulation();
//! let start = sim.sample();
//! // E~(0) = -2.825 J and V(0) = 21.19, as the axes of figure 5.2 show.
//! assert!((start.energy_error + 2.825).abs() < 1e-3);
//! assert!((start.lyapunov - 21.19).abs() < 1e-2);
//!
//! let mut v = start.lyapunov;
//! sim.run_until(10.0, |sim, _| {
//!     let now = sim.sample().lyapunov;
//!     assert!(now <= v + 1e-9, "V grew from {v} to {now}");
//!     v = now;
//! })?;
//! // dV/dt = -dq1^2 (5.26): what V lost is what the shoulder's speed dissipated.
//! assert!(sim.dissipation() > 0.1);
//! assert!((start.lyapunov - sim.dissipation() - v).abs() < 1e-6 * start.lyapunov);
//! assert_eq!(sim.sample().mode, Mode::Swing);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod cancel;
pub mod control;
pub mod lane;
pub mod math;
pub mod model;
pub mod output;
pub mod record;
pub mod scenario;
pub mod sim;
pub mod summary;
