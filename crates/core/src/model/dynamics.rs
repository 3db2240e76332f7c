use wide::f64x2;

use super::{Model, Params, State};

/// The trigonometric and inertia terms of one state, computed once and shared by the
/// dynamics and the controllers (each RK stage evaluates them exactly once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// sin q1.
    pub s1: f64,
    /// cos q1.
    pub c1: f64,
    /// sin q2.
    pub s2: f64,
    /// cos q2.
    pub c2: f64,
    /// sin(q1 + q2).
    pub s12: f64,
    /// cos(q1 + q2).
    pub c12: f64,
    /// `Delta = theta1 theta2 - theta3^2 cos^2 q2 > 0` (5.18).
    pub delta: f64,
    /// `1 / Delta`, computed once: both accelerations divide by it.
    pub inv_delta: f64,
    /// `D11 = theta1 + theta2 + 2 theta3 cos q2` (5.5).
    pub d11: f64,
    /// `D12 = theta2 + theta3 cos q2` (5.5).
    pub d12: f64,
    /// The bias forces `-C(q, dq) dq - g(q)`: `D ddq = (tau1, 0) + bias` (5.4).
    pub bias: [f64; 2],
    /// `F` of (5.17), `theta2 bias1 - D12 bias2`: the drift of `Delta ddq1` when
    /// `tau1 = 0`.
    pub f: f64,
    /// Potential energy `theta4 g sin q1 + theta5 g sin(q1 + q2)`.
    pub potential: f64,
    /// Total energy `E` (5.13).
    pub energy: f64,
}

/// Joint accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accelerations {
    /// The shoulder's acceleration, rad/s^2.
    pub ddq1: f64,
    /// The elbow's acceleration, rad/s^2.
    pub ddq2: f64,
}

/// The accelerations of one state as affine functions of the shoulder torque:
/// `ddq = free + gain tau1` ((5.17)-(5.18) are linear in `tau1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AffineAccelerations {
    /// The accelerations under zero torque.
    pub free: [f64; 2],
    /// `d ddq / d tau1 = (theta2, -D12) / Delta`.
    pub gain: [f64; 2],
}

impl AffineAccelerations {
    /// The accelerations under torque `tau1`.
    #[inline(always)]
    pub fn at(&self, tau1: f64) -> Accelerations {
        Accelerations {
            ddq1: self.gain[0].mul_add(tau1, self.free[0]),
            ddq2: self.gain[1].mul_add(tau1, self.free[1]),
        }
    }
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
        let (s1, c1) = x.q1.sin_cos();
        let (s2, c2) = x.q2.sin_cos();
        self.terms_with_trig(x, [s1, c1, s2, c2])
    }

    /// The terms of `x`, given `[sin q1, cos q1, sin q2, cos q2]` (the integrator gets
    /// them cheaply for its inner stages, by rotation: see [`rotate_pair`]).
    #[inline(always)]
    pub fn terms_with_trig(&self, x: &State, [s1, c1, s2, c2]: [f64; 4]) -> Terms {
        let [t1, t2, t3, t4, t5] = self.theta;
        let g = self.g;
        // Products and sums fused as `a.mul_add(b, c)` = a b + c rounded once: fewer
        // operations for the integrator, and the same bits on every CPU (see
        // `Simulation::step`).
        let s12 = s1.mul_add(c2, c1 * s2);
        let c12 = c1.mul_add(c2, -(s1 * s2));
        let delta = (-(t3 * t3) * c2).mul_add(c2, t1 * t2);
        let d11 = (2.0 * t3).mul_add(c2, t1 + t2);
        let d12 = t3.mul_add(c2, t2);
        // -C dq - g from (5.6)-(5.7), with h = theta3 sin q2.
        let h = t3 * s2;
        let g2 = t5 * g * c12;
        let bias1 = h.mul_add(x.dq2 * 2.0f64.mul_add(x.dq1, x.dq2), -(t4 * g).mul_add(c1, g2));
        let bias2 = -h.mul_add(x.dq1 * x.dq1, g2);
        // Inverting D = [[D11, D12], [D12, theta2]] gives Delta ddq1 = theta2 tau1 + F.
        let f = t2.mul_add(bias1, -(d12 * bias2));
        // E = 1/2 dq^T D dq + theta4 g sin q1 + theta5 g sin(q1 + q2)   (5.13)
        // 1/2 dq^T D dq, grouped so the speeds pass through few dependent operations.
        let kinetic = x
            .dq1
            .mul_add((0.5 * d11).mul_add(x.dq1, d12 * x.dq2), (0.5 * t2) * (x.dq2 * x.dq2));
        let potential = (t4 * g).mul_add(s1, t5 * g * s12);
        Terms {
            s1,
            c1,
            s2,
            c2,
            s12,
            c12,
            delta,
            inv_delta: 1.0 / delta,
            d11,
            d12,
            bias: [bias1, bias2],
            f,
            potential,
            energy: kinetic + potential,
        }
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
    /// The accelerations (5.17)-(5.18), plus viscous friction `-b1 dq1`, `-b2 dq2` at
    /// the joints (zero by default, in which case these are the book's formulas).
    #[inline(always)]
    pub fn accelerations(&self, x: &State, t: &Terms, tau1: f64) -> Accelerations {
        self.affine_accelerations(x, t).at(tau1)
    }

    /// The accelerations as affine functions of `tau1`. The integrator computes the
    /// parts without the torque while the controller's division is still running, so
    /// the torque enters the next stage's speeds through one multiply-add.
    #[inline(always)]
    pub(crate) fn affine_accelerations(&self, x: &State, t: &Terms) -> AffineAccelerations {
        let t2 = self.params.theta[1];
        let [b1, b2] = self.friction;
        let (d11, d12) = (t.d11, t.d12);
        // ddq = D^-1 ((tau1, 0) + bias - (b1 dq1, b2 dq2)), D^-1 = [[theta2, -D12],
        // [-D12, D11]] / Delta; the first row without friction is F (5.17).
        let (u1, u2) = (b1 * x.dq1, b2 * x.dq2);
        let free1 = (t.f - t2.mul_add(u1, -(d12 * u2))) * t.inv_delta;
        let free2 = d11.mul_add(t.bias[1] - u2, -(d12 * (t.bias[0] - u1))) * t.inv_delta;
        AffineAccelerations {
            free: [free1, free2],
            gain: [t2 * t.inv_delta, -d12 * t.inv_delta],
        }
    }
}

/// The plant's mass matrix at one state in its general form, `D = [[d11, d12], [d12,
/// d22]]` (with a rotor, D22 is no longer theta2), and its determinant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MassMatrix {
    pub d11: f64,
    pub d12: f64,
    pub d22: f64,
    pub det: f64,
}

impl Model {
    /// The mass matrix at a state whose terms are `t`, rotor included.
    #[inline]
    pub(crate) fn mass_matrix(&self, t: &Terms) -> MassMatrix {
        let [a11, a12, a22] = self.rotor.added_inertia();
        let (d11, d12, d22) = (t.d11 + a11, t.d12 + a12, self.params.theta[1] + a22);
        MassMatrix {
            d11,
            d12,
            d22,
            det: d11 * d22 - d12 * d12,
        }
    }

    /// The friction torques `(b1 dq1 + cf1 atan(k dq1), b2 dq2 + cf2 atan(k dq2))` that
    /// oppose the joints' motion.
    #[inline]
    pub(crate) fn friction_torques(&self, x: &State) -> [f64; 2] {
        let k = self.coulomb_steepness;
        let [b1, b2] = self.friction;
        // Most plants have no Coulomb friction: no arctangent for them.
        let coulomb = |c: f64, dq: f64| if c == 0.0 { 0.0 } else { c * (k * dq).atan() };
        [
            b1 * x.dq1 + coulomb(self.coulomb[0], x.dq1),
            b2 * x.dq2 + coulomb(self.coulomb[1], x.dq2),
        ]
    }

    /// The accelerations of the plant in full: `D ddq = tau + bias - friction`, with
    /// `tau = (tau1, tau2)` the torques on the two joints (the motor's and any
    /// disturbance), Coulomb friction and the rotor's inertia. The ideal integrator
    /// uses the book's form, (5.17)-(5.18) affine in `tau1`, instead.
    #[inline]
    pub fn accelerations_general(&self, x: &State, t: &Terms, tau: [f64; 2]) -> Accelerations {
        self.accelerations_with_friction(t, tau, self.friction_torques(x))
    }

    /// [`Self::accelerations_general`] given the friction torques (the integrator
    /// needs them for the energy balance too, and computes them once).
    #[inline]
    pub(crate) fn accelerations_with_friction(&self, t: &Terms, tau: [f64; 2], [f1, f2]: [f64; 2]) -> Accelerations {
        let m = self.mass_matrix(t);
        let u1 = tau[0] + t.bias[0] - f1;
        let u2 = tau[1] + t.bias[1] - f2;
        let inv = 1.0 / m.det;
        Accelerations {
            ddq1: (m.d22 * u1 - m.d12 * u2) * inv,
            ddq2: (m.d11 * u2 - m.d12 * u1) * inv,
        }
    }

    /// The plant's total energy, `1/2 dq^T D dq + potential`, rotor included (the
    /// controller's E (5.13) is that of its own five parameters).
    pub fn energy(&self, x: &State) -> f64 {
        let t = self.params.terms(x);
        let m = self.mass_matrix(&t);
        let kinetic = 0.5 * (m.d11 * x.dq1 * x.dq1 + 2.0 * m.d12 * x.dq1 * x.dq2 + m.d22 * x.dq2 * x.dq2);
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

/// `(sin(a + d), cos(a + d))` from `(sin a, cos a)` and a small step `d`, by the
/// addition formulas: the RK stages move each angle by `h dq`, far less than a radian,
/// and a short series for `d` costs much less than a full `sin_cos`.
#[inline(always)]
pub(crate) fn rotate(sin_a: f64, cos_a: f64, d: f64) -> (f64, f64) {
    let (sd, cd) = if d.abs() < ROTATE_SERIES_BOUND {
        small_sin_cos(d)
    } else {
        d.sin_cos()
    };
    (sin_a * cd + cos_a * sd, cos_a * cd - sin_a * sd)
}

/// `(sin(a + d), cos(a + d))` from `(sin a, cos a)` and a small step `d`, by the
/// addition formulas, for both joint angles at once, `[q1, q2]`: the two lanes side by
/// side in one vector register, the same IEEE operations lane by lane, so the same bits
/// as rotating each angle alone, for half the instructions. Below
/// [`ROTATE_SERIES_BOUND`] `sin d` and `cos d` come from a short Taylor series.
#[inline(always)]
pub fn rotate_pair(sin_a: [f64; 2], cos_a: [f64; 2], d: [f64; 2]) -> ([f64; 2], [f64; 2]) {
    if d[0].abs() < ROTATE_SERIES_BOUND && d[1].abs() < ROTATE_SERIES_BOUND {
        let (s, c, d) = (f64x2::new(sin_a), f64x2::new(cos_a), f64x2::new(d));
        let d2 = d * d;
        let sd = d - (d * d2) * (f64x2::splat(1.0 / 6.0) - d2 * f64x2::splat(1.0 / 120.0));
        let cd = f64x2::ONE - d2 * (f64x2::HALF - d2 * (f64x2::splat(1.0 / 24.0) - d2 * f64x2::splat(1.0 / 720.0)));
        ((s * cd + c * sd).to_array(), (c * cd - s * sd).to_array())
    } else {
        let (s1, c1) = rotate(sin_a[0], cos_a[0], d[0]);
        let (s2, c2) = rotate(sin_a[1], cos_a[1], d[1]);
        ([s1, s2], [c1, c2])
    }
}

/// Below this step `d` the Taylor series of [`rotate_pair`] for `sin d` and `cos d` is
/// exact to the last bit or so.
pub const ROTATE_SERIES_BOUND: f64 = 0.015625;

/// Taylor to d^5 and d^6: for |d| < 2^-6 the first omitted terms, d^7 / 7! and
/// d^8 / 8!, are below 2^-54, half an ulp of a sine near 1 (and far below for the
/// usual |d| ~ 1e-3).
#[inline(always)]
fn small_sin_cos(d: f64) -> (f64, f64) {
    let d2 = d * d;
    (sin_series(d, d2), cos_series(d2))
}

#[inline(always)]
fn sin_series(d: f64, d2: f64) -> f64 {
    d - (d * d2) * ((1.0 / 6.0) - d2 * (1.0 / 120.0))
}

#[inline(always)]
fn cos_series(d2: f64) -> f64 {
    1.0 - d2 * (0.5 - d2 * ((1.0 / 24.0) - d2 * (1.0 / 720.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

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
                // The paired form gives the same bits as two single rotations.
                let (b, e) = (a * 0.37 + 0.1, -d * 0.61);
                let (sb, cb) = b.sin_cos();
                let (ps, pc) = rotate_pair([sa, sb], [ca, cb], [d, e]);
                let (s2, c2) = rotate(sb, cb, e);
                assert_eq!(
                    [ps[0], ps[1], pc[0], pc[1]].map(f64::to_bits),
                    [s, s2, c, c2].map(f64::to_bits),
                    "a = {a}, d = {d}"
                );
            }
        }
    }
}
