use nalgebra::{Matrix4, SMatrix, Vector4};

use super::Params;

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
