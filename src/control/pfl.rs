use std::f64::consts::FRAC_PI_2;

use super::Controller;
use crate::model::{Params, State, Terms};

/// Spong and Block's swing-up by collocated partial feedback linearization:
/// M. W. Spong and D. J. Block, "The Pendubot: a mechatronic system for control
/// research and education", Proc. 34th IEEE CDC, 1995 (the book's reference [107]).
///
/// The torque linearizes link 1 exactly, `ddq1 = v`, and the outer loop
/// `v = kp (q1_target - q1) - kd dq1` drives it to the vertical; link 2 then swings up
/// through the coupling, and good gains bring it near the top for the balancer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PflSwingUp {
    pub params: Params,
    pub kp: f64,
    pub kd: f64,
    pub q1_target: f64,
}

impl PflSwingUp {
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
        let [t1, t2, t3, t4, t5] = self.params.theta;
        let g = self.params.g;
        let v = self.kp * (self.q1_target - x.q1) - self.kd * x.dq1;
        // D ddq + C dq + g = (tau, 0): eliminate ddq2 with the second (unactuated) row.
        let d11 = t1 + t2 + 2.0 * t3 * terms.c2;
        let d12 = t2 + t3 * terms.c2;
        let h1 = -t3 * terms.s2 * (2.0 * x.dq1 * x.dq2 + x.dq2 * x.dq2);
        let h2 = t3 * terms.s2 * x.dq1 * x.dq1;
        let phi1 = t4 * g * terms.c1 + t5 * g * terms.c12;
        let phi2 = t5 * g * terms.c12;
        (d11 - d12 * d12 / t2) * v + h1 + phi1 - d12 * (h2 + phi2) / t2
    }
}
