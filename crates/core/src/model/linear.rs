use nalgebra::{Matrix4, SMatrix, Vector4};

use super::{Params, State};

/// The linearization about the top, `d/dt e = A e + B tau1` with
/// `e = (q1 - pi/2, dq1, q2, dq2)` (section 5.4), in closed form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearization {
    /// `A`, the Jacobian of the dynamics at the top.
    pub a: Matrix4<f64>,
    /// `B`, the input column of `tau1`.
    pub b: Vector4<f64>,
}

impl Params {
    /// The linearization about the top (section 5.4).
    pub fn linearization(&self) -> Linearization {
        let [t1, t2, t3, t4, t5] = self.theta;
        let g = self.g;
        let delta0 = t1 * t2 - t3 * t3;
        let a21 = g * (t2 * t4 - t3 * t5) / delta0;
        let a23 = -g * t3 * t5 / delta0;
        let a41 = g * (t5 * (t1 + t3) - t4 * (t2 + t3)) / delta0;
        let a43 = g * t5 * (t1 + t3) / delta0;
        #[rustfmt::skip]
        let a = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            a21, 0.0, a23, 0.0,
            0.0, 0.0, 0.0, 1.0,
            a41, 0.0, a43, 0.0,
        );
        let b = Vector4::new(0.0, t2 / delta0, 0.0, -(t2 + t3) / delta0);
        Linearization { a, b }
    }
}

/// Whether `(A, B)` is controllable: the controllability matrix `[B AB A^2B A^3B]`
/// has full rank (judged by its singular values relative to the largest).
pub fn controllable(lin: &Linearization) -> bool {
    let mut c = SMatrix::<f64, 4, 4>::zeros();
    let mut col = lin.b;
    for k in 0..4 {
        c.set_column(k, &col);
        col = lin.a * col;
    }
    let sv = c.singular_values();
    let max = sv.max();
    max > 0.0 && sv.min() > 1e-10 * max
}

/// The relative step of the central differences in [`Params::linearization_at`].
const JACOBIAN_STEP: f64 = 1e-6;

impl Params {
    /// The linearization of the dynamics (5.17)-(5.18) about any state `x` and
    /// shoulder torque `tau1`, `d/dt dx = A dx + B dtau1`, for a controller that
    /// tracks a path: `B` exact (the accelerations are affine in `tau1`), `A` by
    /// central differences (error about 1e-9 relative). About the top at rest with
    /// no torque it is [`Params::linearization`].
    pub fn linearization_at(&self, x: &State, tau1: f64) -> Linearization {
        let f = |x: &State| {
            let acc = self.accelerations(x, tau1);
            Vector4::new(x.dq1, acc.ddq1, x.dq2, acc.ddq2)
        };
        let mut a = Matrix4::zeros();
        let base = x.to_array();
        for j in 0..4 {
            let h = JACOBIAN_STEP * base[j].abs().max(1.0);
            let (mut up, mut down) = (base, base);
            up[j] += h;
            down[j] -= h;
            let column = (f(&State::from_array(up)) - f(&State::from_array(down))) / (up[j] - down[j]);
            a.set_column(j, &column);
        }
        // d ddq / d tau1 = (theta2, -D12) / Delta (5.17)-(5.18).
        let terms = self.terms(x);
        let b = Vector4::new(0.0, self.theta[1] * terms.inv_delta, 0.0, -terms.d12 * terms.inv_delta);
        Linearization { a, b }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_linearization_about_the_top_at_rest_is_the_closed_form() {
        let params = Params::BOOK;
        let top = State::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0);
        let (num, exact) = (params.linearization_at(&top, 0.0), params.linearization());
        assert!(
            (num.a - exact.a).abs().max() < 1e-6 * exact.a.abs().max(),
            "{} vs {}",
            num.a,
            exact.a
        );
        assert!((num.b - exact.b).abs().max() < 1e-12 * exact.b.abs().max());
    }

    #[test]
    fn the_linearization_predicts_a_small_change_of_state_and_torque() {
        let params = Params::BOOK;
        let (x, tau) = (State::new(0.3, 1.2, -0.7, 2.0), 0.4);
        let lin = params.linearization_at(&x, tau);
        let dx = Vector4::new(1e-4, -2e-4, 3e-4, 1e-4);
        let moved = State::from_array([x.q1 + dx[0], x.dq1 + dx[1], x.q2 + dx[2], x.dq2 + dx[3]]);
        let f = |x: &State, tau: f64| {
            let acc = params.accelerations(x, tau);
            Vector4::new(x.dq1, acc.ddq1, x.dq2, acc.ddq2)
        };
        let predicted = f(&x, tau) + lin.a * dx + lin.b * 1e-4;
        let actual = f(&moved, tau + 1e-4);
        // Second order in the change: 1e-4 squared times the curvature.
        assert!((predicted - actual).norm() < 1e-5, "{}", (predicted - actual).norm());
    }
}
