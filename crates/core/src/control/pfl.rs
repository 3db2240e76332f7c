use std::f64::consts::FRAC_PI_2;

use super::Controller;
use super::lanes::PflLaw;
use crate::model::{Params, State, States, Terms};

/// Spong and Block's swing-up by collocated partial feedback linearization:
/// M. W. Spong and D. J. Block, "The Pendubot: a mechatronic system for control
/// research and education", Proc. 34th IEEE CDC, 1995 (the book's reference \[107\]).
///
/// The torque linearizes link 1 exactly, `ddq1 = v`, and the outer loop
/// `v = kp (q1_target - q1) - kd dq1` drives it to the vertical; link 2 then swings up
/// through the coupling, and good gains bring it near the top for the balancer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PflSwingUp {
    /// The controller's model of the plant, for the inversion of (5.17).
    pub params: Params,
    /// The outer loop's stiffness `kp`, 1/s^2.
    pub kp: f64,
    /// The outer loop's damping `kd`, 1/s.
    pub kd: f64,
    /// The angle link 1 is driven to, rad (pi/2: upright).
    pub q1_target: f64,
}

impl PflSwingUp {
    /// The law for a model and outer-loop gains, driving link 1 to the vertical.
    pub fn new(params: Params, kp: f64, kd: f64) -> Self {
        Self {
            params,
            kp,
            kd,
            q1_target: FRAC_PI_2,
        }
    }
}

impl Controller for PflSwingUp {
    #[inline(always)]
    fn torque(&self, _t: f64, x: &State, terms: &Terms) -> f64 {
        // ddq1 = (theta2 tau1 + F) / Delta (5.17), solved for the tau1 that makes it v.
        PflLaw::of(self).torque(&States::from(*x), terms)
    }
}
