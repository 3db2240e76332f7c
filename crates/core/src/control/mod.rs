//! Controllers for the pendubot, behind one trait: the energy-based swing-up (5.33),
//! Spong and Block's partial-feedback-linearization swing-up, linear balancers (LQR
//! from the Riccati equation, or the book's gains) and the supervisor that switches
//! between them, and trajectory tracking with the file's gains or a TVLQR.

mod energy;
mod lanes;
mod lqr;
mod pfl;
mod pfl_energy;
mod supervisor;
mod trajectory;
mod tvlqr;

pub use energy::{Condition, EnergySwingUp, Gains};
pub use lanes::{BalancerLaw, EnergyLaw, Law, PflLaw, Single, SupervisorLaw, saturate};
pub use lqr::{LinearBalancer, LqrError, Riccati, lyapunov_matrix, solve_riccati};
pub use pfl::PflSwingUp;
pub use pfl_energy::PflEnergy;
pub(crate) use supervisor::BalancerChoice;
pub use supervisor::{LostRule, Mode, Supervisor, SwingUp, SwitchRule};
pub use trajectory::{
    COLUMNS, FileGain, GAIN_COLUMNS, Piecewise, PiecewiseError, Trajectory, TrajectoryError, from_platform,
    gain_from_platform,
};
pub use tvlqr::{Reference, TrajectoryLaw, TvlqrWeights, tvlqr_gains};

use crate::model::{State, Terms};

/// A feedback law for the shoulder torque `tau1`.
///
/// `torque` is evaluated at every stage of the integrator (continuous feedback), so it
/// must be a pure function of its arguments; `after_step` is where a controller with a
/// discrete state (the supervisor's mode) updates it: once on the initial state at
/// t = 0, then once per integration step.
pub trait Controller {
    /// The shoulder torque at time `t` in state `x`, whose terms are `terms`.
    fn torque(&self, t: f64, x: &State, terms: &Terms) -> f64;

    /// Called with the initial state at t = 0 and after every integration step with the
    /// new state (under a sensor that is not exact: at every control instant, with
    /// the measurement); returns true when the controller switched mode.
    fn after_step(&mut self, _t: f64, _x: &State) -> bool {
        false
    }

    /// The mode the controller is in.
    fn mode(&self) -> Mode {
        Mode::Swing
    }

    /// The denominator of (5.33) at this state, where the energy law is active.
    fn denominator(&self, _x: &State, _terms: &Terms) -> Option<f64> {
        None
    }

    /// [`Self::torque`] and [`Self::denominator`] from one evaluation of the law: the
    /// integrator takes the smallest denominator at every stage where it evaluates it.
    #[inline(always)]
    fn torque_and_denominator(&self, t: f64, x: &State, terms: &Terms) -> (f64, Option<f64>) {
        (self.torque(t, x, terms), self.denominator(x, terms))
    }

    /// The swing-up's Lyapunov function V (5.21) at this state, where it has one.
    fn lyapunov(&self, _x: &State, _terms: &Terms) -> f64 {
        f64::NAN
    }
}

/// A torque given as a function of time: open-loop input, for tests of passivity.
pub struct OpenLoop<F: Fn(f64) -> f64>(pub F);

impl<F: Fn(f64) -> f64> Controller for OpenLoop<F> {
    fn torque(&self, t: f64, _x: &State, _terms: &Terms) -> f64 {
        (self.0)(t)
    }
}
