use super::{Model, Params, State};

/// The trigonometric and inertia terms of one state, computed once and shared by the
/// dynamics and the controllers (each RK stage evaluates them exactly once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    pub s1: f64,
    pub c1: f64,
    pub s2: f64,
    pub c2: f64,
    /// sin(q1 + q2), cos(q1 + q2).
    pub s12: f64,
    pub c12: f64,
    /// `Delta = theta1 theta2 - theta3^2 cos^2 q2 > 0` (5.18).
    pub delta: f64,
    /// `1 / Delta`, computed once: both accelerations divide by it.
    pub inv_delta: f64,
    /// `F` of (5.17): the drift of `Delta ddq1` when `tau1 = 0`.
    pub f: f64,
    /// Total energy `E` (5.13).
    pub energy: f64,
}

/// Joint accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accelerations {
    pub ddq1: f64,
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
        let (s1, c1) = x.q1.sin_cos();
        let (s2, c2) = x.q2.sin_cos();
        self.terms_with_trig(x, [s1, c1, s2, c2])
    }

    /// The terms of `x`, given `[sin q1, cos q1, sin q2, cos q2]` (the integrator gets
    /// them cheaply for its inner stages, see [`rotate`]).
    #[inline(always)]
    pub fn terms_with_trig(&self, x: &State, [s1, c1, s2, c2]: [f64; 4]) -> Terms {
        let [t1, t2, t3, t4, t5] = self.theta;
        let g = self.g;
        let s12 = s1 * c2 + c1 * s2;
        let c12 = c1 * c2 - s1 * s2;
        let delta = t1 * t2 - t3 * t3 * c2 * c2;
        let w12 = x.dq1 + x.dq2;
        let f =
            t2 * t3 * s2 * w12 * w12 + t3 * t3 * c2 * s2 * x.dq1 * x.dq1 - t2 * t4 * g * c1 + t3 * t5 * g * c2 * c12;
        // E = 1/2 dq^T D dq + theta4 g sin q1 + theta5 g sin(q1 + q2)   (5.13)
        // 1/2 dq^T D dq, grouped so the speeds pass through few dependent operations
        // (the integrator's stages wait on this value through the control law).
        let kinetic =
            x.dq1 * (0.5 * (t1 + t2 + 2.0 * t3 * c2) * x.dq1 + (t2 + t3 * c2) * x.dq2) + (0.5 * t2) * (x.dq2 * x.dq2);
        let energy = kinetic + t4 * g * s1 + t5 * g * s12;
        Terms {
            s1,
            c1,
            s2,
            c2,
            s12,
            c12,
            delta,
            inv_delta: 1.0 / delta,
            f,
            energy,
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
        let [t1, t2, t3, t4, t5] = self.params.theta;
        let g = self.params.g;
        let [b1, b2] = self.friction;
        let d12 = t2 + t3 * t.c2;
        let d11 = t1 + t2 + 2.0 * t3 * t.c2;
        let u2 = -b2 * x.dq2;
        let w12 = x.dq1 + x.dq2;
        // Both accelerations are affine in tau1: the parts without it are ready before
        // the controller's division ends, so tau1 enters through one multiply-add.
        let free1 = (t.f - t2 * b1 * x.dq1 - d12 * u2) * t.inv_delta;
        let free2 = (-t3 * d12 * t.s2 * w12 * w12 - t3 * (t1 + t3 * t.c2) * t.s2 * x.dq1 * x.dq1
            + d12 * (t4 * g * t.c1 + b1 * x.dq1)
            - (t1 + t3 * t.c2) * t5 * g * t.c12
            + d11 * u2)
            * t.inv_delta;
        let ddq1 = (t2 * t.inv_delta) * tau1 + free1;
        let ddq2 = (-d12 * t.inv_delta) * tau1 + free2;
        Accelerations { ddq1, ddq2 }
    }
}

/// `(sin(a + d), cos(a + d))` from `(sin a, cos a)` and a small step `d`, by the
/// addition formulas: the RK stages move each angle by `h dq`, far less than a radian,
/// and a short series for `d` costs much less than a full `sin_cos`.
#[inline(always)]
pub fn rotate(sin_a: f64, cos_a: f64, d: f64) -> (f64, f64) {
    let (sd, cd) = if d.abs() < 0.015625 {
        // Taylor to d^7 and d^8 (Estrin's scheme, for a short dependency chain): for
        // |d| < 2^-6 the first omitted terms are below 2^-60 of the result.
        let d2 = d * d;
        let d4 = d2 * d2;
        let sd = d * ((1.0 - d2 * (1.0 / 6.0)) + d4 * ((1.0 / 120.0) - d2 * (1.0 / 5040.0)));
        let cd = (1.0 - 0.5 * d2) + d4 * (((1.0 / 24.0) - d2 * (1.0 / 720.0)) + d4 * (1.0 / 40_320.0));
        (sd, cd)
    } else {
        d.sin_cos()
    };
    (sin_a * cd + cos_a * sd, cos_a * cd - sin_a * sd)
}
