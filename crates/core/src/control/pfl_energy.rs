//! The DFKI underactuated lab's "Energy PFL" pendubot controller (`pflcol_lqr` in its
//! double pendulum library): a collocated partial feedback linearization that shapes
//! the energy, and an LQR that takes over wherever its quadratic cost says it can
//! (no latch). Here as the peer that the robustness protocol is checked against.

use std::f64::consts::{PI, TAU};

use nalgebra::{Matrix4, Vector4};

use super::Controller;
use crate::model::{Params, State, Terms};

/// The DFKI platform's Energy PFL: a collocated inversion of (5.17) whose outer loop
/// pumps the energy towards `E_top`, with its own LQR wherever `y^T S y <= level`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PflEnergy {
    /// The controller's model of the plant, for the inversion of (5.17) and `E_top`.
    pub params: Params,
    /// `v = -k1 (q1 - pi) - k2 dq1 + k3 dq2 (E - E_top)` in the platform's coordinates.
    pub k: [f64; 3],
    /// The LQR's shoulder row `u = -K y` and its Riccati solution `S` (both in our
    /// order `(q1 - pi/2, dq1, q2, dq2)`), used while `y^T S y <= level`.
    pub lqr_k: [f64; 4],
    /// The Riccati solution `S` of the LQR, whose cost `y^T S y` decides the catch.
    pub s: Matrix4<f64>,
    /// The level of `y^T S y` at and below which the LQR acts.
    pub level: f64,
    /// The torque the published controller gives at rest hanging down (its torque
    /// limit), to leave the equilibrium where its law gives zero.
    pub kick: f64,
}

impl PflEnergy {
    /// `y`, the error from the top with the platform's wrapping: `q1 - pi` with its
    /// `q1` (ours + pi/2) in [0, 2 pi), `q2` in [-pi, pi).
    #[inline]
    fn error(x: &State) -> [f64; 4] {
        let q1 = rem_tau(x.q1 + 0.5 * PI);
        let q2 = rem_tau(x.q2 + PI) - PI;
        [q1 - PI, x.dq1, q2, x.dq2]
    }

    /// The LQR's quadratic cost `y^T S y` at this state.
    #[inline]
    pub(crate) fn cost(&self, x: &State) -> f64 {
        let y = Vector4::from(Self::error(x));
        (y.transpose() * self.s * y)[0]
    }

    /// The LQR takes over here.
    #[inline]
    pub(crate) fn catches(&self, x: &State) -> bool {
        self.cost(x) <= self.level
    }
}

/// `a.rem_euclid(TAU)`, to the bit, without the C library's `fmod` for the angles a
/// run meets: within one turn either side the remainder is `a`, `a - TAU` (exact, by
/// Sterbenz's lemma, as `fmod` is) or `a + TAU` (rounded, as `rem_euclid` rounds it).
#[inline]
fn rem_tau(a: f64) -> f64 {
    if (0.0..TAU).contains(&a) {
        a
    } else if (TAU..2.0 * TAU).contains(&a) {
        a - TAU
    } else if a > -TAU && a < 0.0 {
        a + TAU
    } else {
        a.rem_euclid(TAU)
    }
}

impl Controller for PflEnergy {
    #[inline]
    fn torque(&self, _t: f64, x: &State, terms: &Terms) -> f64 {
        let y = Self::error(x);
        if self.catches(x) {
            let k = &self.lqr_k;
            return -(k[0] * y[0] + k[1] * y[1] + k[2] * y[2] + k[3] * y[3]);
        }
        // The published test: |q1| < 0.01 near hanging (its q1 in [0, 2 pi)), and the
        // others below 0.01 without the absolute value, as published.
        let q1 = y[0] + PI;
        if q1.abs() < 0.01 && y[2] < 0.01 && x.dq1 < 0.01 && x.dq2 < 0.01 {
            return self.kick;
        }
        let [k1, k2, k3] = self.k;
        let energy_error = terms.energy - self.params.energy_top();
        let v = -k1 * y[0] - k2 * x.dq1 + k3 * x.dq2 * energy_error;
        // ddq1 = (theta2 tau1 + F) / Delta (5.17), solved for the tau1 that makes it v.
        (terms.delta * v - terms.f) / self.params.theta[1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::solve_riccati;

    fn dfki() -> PflEnergy {
        let params = Params::new(
            [
                0.10786194548689829,
                0.02392374528789766,
                0.033319440295199974,
                0.3491179686183581,
                0.11106480098399991,
            ],
            9.81,
        )
        .expect("valid");
        // The published Q = diag(0.00125, 0.65, 0.000688, 0.000936) in the order
        // (q1, q2, dq1, dq2), R = 25 (its R = diag(25, 25) with the elbow's column of B
        // zero: the platform's pendubot has no elbow motor).
        let ric = solve_riccati(&params.linearization(), &[0.00125, 0.000688, 0.65, 0.000936], 25.0).expect("solvable");
        let (s, lqr_k) = (ric.p, ric.k);
        PflEnergy {
            params,
            k: [1.0, 1.0, 0.5],
            lqr_k,
            s,
            level: 15.0,
            kick: 3.0,
        }
    }

    #[test]
    fn the_remainder_is_rem_euclids_to_the_bit() {
        let next = |a: f64, up: bool| {
            let b = a.to_bits();
            f64::from_bits(if (a > 0.0) == up { b + 1 } else { b - 1 })
        };
        let mut angles = vec![0.0, -0.0, 1e-300, -1e-300, f64::NAN, f64::INFINITY, -50.0, 1e6];
        for edge in [TAU, 2.0 * TAU, -TAU, -2.0 * TAU, PI, -PI] {
            angles.extend([edge, next(edge, true), next(edge, false)]);
        }
        angles.extend((0..20_000).map(|k| -15.0 + 0.0015 * k as f64));
        for a in angles {
            assert_eq!(rem_tau(a).to_bits(), a.rem_euclid(TAU).to_bits(), "{a:e}");
        }
    }

    #[test]
    fn the_law_gives_the_commanded_shoulder_acceleration() {
        let c = dfki();
        let x = State::new(-1.0, 0.5, 2.0, -1.5);
        assert!(!c.catches(&x));
        let terms = c.params.terms(&x);
        let tau = c.torque(0.0, &x, &terms);
        let ddq1 = c.params.accelerations(&x, tau).ddq1;
        // q1 = -1 ours is 0.5708 theirs: v = -(0.5708 - pi) - 0.5 + 0.5 (-1.5) E~.
        let e = terms.energy - c.params.energy_top();
        let v = -((-1.0 + 0.5 * PI) - PI) - 0.5 + 0.5 * -1.5 * e;
        assert!((ddq1 - v).abs() < 1e-9, "{ddq1} vs {v}");
    }

    #[test]
    fn the_lqr_catches_near_the_top_and_the_kick_leaves_hanging() {
        let c = dfki();
        let top = State::new(0.5 * PI + 0.01, 0.0, -0.02, 0.0);
        assert!(c.catches(&top));
        let k = c.lqr_k;
        let expected = -(k[0] * 0.01 + k[2] * -0.02);
        let tau = c.torque(0.0, &top, &c.params.terms(&top));
        assert!((tau - expected).abs() < 1e-12);
        // The closed loop is stable.
        let lin = c.params.linearization();
        let closed = lin.a - lin.b * nalgebra::RowVector4::from(k);
        assert!(closed.complex_eigenvalues().iter().all(|l| l.re < 0.0));
        let hanging = State::HANGING;
        assert!(!c.catches(&hanging));
        assert_eq!(c.torque(0.0, &hanging, &c.params.terms(&hanging)), 3.0);
    }
}
