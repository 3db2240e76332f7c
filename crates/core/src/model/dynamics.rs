pub use super::lanes::Terms;
use super::lanes::{Extras, Plant, States, Thetas};
use super::{Model, Params, State};

/// Joint accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accelerations {
    /// The shoulder's acceleration, rad/s^2.
    pub ddq1: f64,
    /// The elbow's acceleration, rad/s^2.
    pub ddq2: f64,
}

impl Params {
    /// `D(q)` (5.5).
    pub fn inertia(&self, q2: f64) -> [[f64; 2]; 2] {
        let [t1, t2, t3, _, _] = self.theta;
        let c2 = q2.cos();
        [[t1 + t2 + 2.0 * t3 * c2, t2 + t3 * c2], [t2 + t3 * c2, t2]]
    }

    /// `C(q, dq)` (5.6).
    pub fn coriolis(&self, x: &State) -> [[f64; 2]; 2] {
        let h = self.theta[2] * x.q2.sin();
        [[-h * x.dq2, -h * (x.dq1 + x.dq2)], [h * x.dq1, 0.0]]
    }

    /// `g(q)` (5.7).
    pub fn gravity(&self, x: &State) -> [f64; 2] {
        let [_, _, _, t4, t5] = self.theta;
        let c12 = (x.q1 + x.q2).cos();
        [t4 * self.g * x.q1.cos() + t5 * self.g * c12, t5 * self.g * c12]
    }

    /// Every term of one state (see [`Terms`]).
    #[inline(always)]
    pub fn terms(&self, x: &State) -> Terms {
        let trig = States::from(*x).trig();
        self.terms_with_trig(x, trig)
    }

    /// The terms of `x`, given `[sin q1, cos q1, sin q2, cos q2]` (the integrator gets
    /// them cheaply for its inner stages, by rotation).
    #[inline(always)]
    pub fn terms_with_trig(&self, x: &State, trig: [f64; 4]) -> Terms {
        Thetas::of(self).terms(&States::from(*x), trig)
    }

    /// Total energy `E` (5.13).
    pub fn energy(&self, x: &State) -> f64 {
        self.terms(x).energy
    }

    /// The accelerations (5.17)-(5.18) under shoulder torque `tau1`, without friction.
    pub fn accelerations(&self, x: &State, tau1: f64) -> Accelerations {
        Model::new(*self).accelerations(x, &self.terms(x), tau1)
    }
}

impl Model {
    /// The plant's lane form: its thetas, friction and rotor.
    #[inline(always)]
    pub fn plant(&self) -> Plant {
        let [a11, a12, a22] = self.rotor.added_inertia();
        Plant {
            thetas: Thetas::of(&self.params),
            extras: Extras {
                b1: self.friction[0],
                b2: self.friction[1],
                cf1: self.coulomb[0],
                cf2: self.coulomb[1],
                steepness: self.coulomb_steepness,
                a11,
                a12,
                a22,
            },
        }
    }

    /// The accelerations (5.17)-(5.18), plus viscous friction `-b1 dq1`, `-b2 dq2` at
    /// the joints (zero by default, in which case these are the book's formulas).
    #[inline(always)]
    pub fn accelerations(&self, x: &State, t: &Terms, tau1: f64) -> Accelerations {
        let plant = self.plant();
        let a = plant.accelerations::<false>(t, plant.friction::<false>(&States::from(*x), [false; 2]));
        Accelerations {
            ddq1: a.ddq1(tau1),
            ddq2: a.ddq2(tau1),
        }
    }

    /// The accelerations of the plant in full: `D ddq = tau + bias - friction`, with
    /// `tau = (tau1, tau2)` the torques on the two joints (the motor's and any
    /// disturbance), Coulomb friction and the rotor's inertia: the simulator's own
    /// formula.
    #[inline]
    pub fn accelerations_general(&self, x: &State, t: &Terms, tau: [f64; 2]) -> Accelerations {
        let plant = self.plant();
        let [f1, f2] = plant.friction::<true>(&States::from(*x), [true; 2]);
        let a = plant.accelerations::<true>(t, [f1, f2 - tau[1]]);
        Accelerations {
            ddq1: a.ddq1(tau[0]),
            ddq2: a.ddq2(tau[0]),
        }
    }

    /// The plant's total energy, `1/2 dq^T D dq + potential`, rotor included (the
    /// controller's E (5.13) is that of its own five parameters).
    pub fn energy(&self, x: &State) -> f64 {
        let t = self.params.terms(x);
        let [a11, a12, a22] = self.rotor.added_inertia();
        let (d11, d12, d22) = (t.d11 + a11, t.d12 + a12, self.params.theta[1] + a22);
        let kinetic = 0.5 * (d11 * x.dq1 * x.dq1 + 2.0 * d12 * x.dq1 * x.dq2 + d22 * x.dq2 * x.dq2);
        kinetic + t.potential
    }

    /// The smallest determinant of the mass matrix over every q2: the determinant is a
    /// concave quadratic in cos q2, so its minimum is at cos q2 = 1 or -1.
    pub(crate) fn min_mass_determinant(&self) -> f64 {
        let [t1, t2, t3, _, _] = self.params.theta;
        let [a11, a12, a22] = self.rotor.added_inertia();
        let det = |c: f64| (t1 + t2 + a11 + 2.0 * t3 * c) * (t2 + a22) - (t2 + a12 + t3 * c).powi(2);
        det(1.0).min(det(-1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::super::lanes::rotate;

    #[test]
    fn rotation_by_a_small_angle_matches_sin_cos() {
        // Angles of every size, steps from tiny to past the series' bound (2^-6).
        let steps = [1e-9, -3.7e-4, 2.5e-3, -0.0099, 0.015, -0.0156, 0.02, -0.4, 1.3];
        for k in 0..200 {
            let a = -7.0 + 0.07 * k as f64;
            let (sa, ca) = a.sin_cos();
            for &d in &steps {
                let (s, c) = rotate(sa, ca, d);
                let (se, ce) = (a + d).sin_cos();
                // sin_cos(a + d) itself rounds a + d: allow a few ulps of the angle's size.
                let tol = 4.0 * f64::EPSILON * (1.0 + a.abs());
                assert!(
                    (s - se).abs() < tol && (c - ce).abs() < tol,
                    "a = {a}, d = {d}: {s} {c} vs {se} {ce}"
                );
            }
        }
    }
}
