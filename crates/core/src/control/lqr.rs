use nalgebra::{Complex, DMatrix, Matrix4, RowVector4, SMatrix, Vector4};
use thiserror::Error;

use super::{Controller, Mode};
use crate::model::{Linearization, State, Terms};

/// Why the Riccati equation gave no balancer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LqrError {
    /// A weight of Q or R is not a valid number (which one, in words).
    #[error("the LQR weights must be positive: {0}")]
    Weights(String),
    /// The weights are valid but no stabilizing solution exists (why, in words).
    #[error("the Riccati equation has no stabilizing solution: {0}")]
    NoSolution(&'static str),
}

/// The solution of the continuous algebraic Riccati equation
/// `A^T P + P A - P B R^-1 B^T P + Q = 0` and its optimal gain `K = R^-1 B^T P`.
#[derive(Debug, Clone, PartialEq)]
pub struct Riccati {
    /// The stabilizing solution `P`, symmetric and positive definite.
    pub p: Matrix4<f64>,
    /// The optimal gain `K = R^-1 B^T P`, for `tau1 = -K e`.
    pub k: [f64; 4],
    /// Eigenvalues of `A - B K`.
    pub eigenvalues: Vec<Complex<f64>>,
}

impl Riccati {
    /// `A^T P + P A - P B R^-1 B^T P + Q`, which is zero at the solution.
    pub fn residual(&self, lin: &Linearization, q: &[f64; 4], r: f64) -> Matrix4<f64> {
        let (a, b, p) = (lin.a, lin.b, self.p);
        a.transpose() * p + p * a - p * b * b.transpose() * p / r + Matrix4::from_diagonal(&Vector4::from(*q))
    }
}

/// Solves `X M + M^T X = -N` (M Hurwitz) by the Kronecker form, a 16 x 16 system.
fn solve_lyapunov(m: &Matrix4<f64>, n: &Matrix4<f64>) -> Option<Matrix4<f64>> {
    let id = Matrix4::<f64>::identity();
    let mt = m.transpose();
    let mut big = SMatrix::<f64, 16, 16>::zeros();
    // vec(M^T X) = (I kron M^T) vec X; vec(X M) = (M^T kron I) vec X (column-major vec).
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                for l in 0..4 {
                    big[(4 * j + i, 4 * l + k)] = id[(j, l)] * mt[(i, k)] + mt[(j, l)] * id[(i, k)];
                }
            }
        }
    }
    let rhs = SMatrix::<f64, 16, 1>::from_iterator(n.iter().map(|v| -v));
    let x = big.lu().solve(&rhs)?;
    let x = Matrix4::from_iterator(x.iter().copied());
    Some((x + x.transpose()) * 0.5)
}

/// The quadratic Lyapunov function `e^T P e` of the closed loop `A - B K`:
/// `(A - BK)^T P + P (A - BK) = -(Q + K^T R K)`. None if `A - B K` is not Hurwitz.
pub fn lyapunov_matrix(lin: &Linearization, k: &[f64; 4], q: &[f64; 4], r: f64) -> Option<Matrix4<f64>> {
    let key = Inputs::of(lin, q, r, Some(k));
    LYAPUNOV.with_borrow_mut(|memo| memo.get_or(key, || lyapunov_matrix_solved(lin, k, q, r)))
}

fn lyapunov_matrix_solved(lin: &Linearization, k: &[f64; 4], q: &[f64; 4], r: f64) -> Option<Matrix4<f64>> {
    let kr = RowVector4::from(*k);
    let closed = lin.a - lin.b * kr;
    if closed.complex_eigenvalues().iter().any(|l| l.re >= 0.0) {
        return None;
    }
    let n = Matrix4::from_diagonal(&Vector4::from(*q)) + kr.transpose() * kr * r;
    solve_lyapunov(&closed, &n)
}

/// The LQR for weights `Q = diag(q)` and `R = r`: the matrix sign function of the
/// Hamiltonian gives the stabilizing solution, Newton-Kleinman steps refine it.
pub fn solve_riccati(lin: &Linearization, q: &[f64; 4], r: f64) -> Result<Riccati, LqrError> {
    let key = Inputs::of(lin, q, r, None);
    RICCATI.with_borrow_mut(|memo| memo.get_or(key, || riccati_solved(lin, q, r)))
}

/// The bits of a solve's inputs: `A`, `B`, `Q`, `R` (and `K` for a Lyapunov matrix).
#[derive(Clone, Copy, PartialEq, Eq)]
struct Inputs([u64; 29]);

impl Inputs {
    fn of(lin: &Linearization, q: &[f64; 4], r: f64, k: Option<&[f64; 4]>) -> Inputs {
        let mut bits = [0u64; 29];
        let values = lin
            .a
            .iter()
            .chain(lin.b.iter())
            .chain(q)
            .chain(std::iter::once(&r))
            .chain(k.into_iter().flatten());
        for (slot, v) in bits.iter_mut().zip(values) {
            *slot = v.to_bits();
        }
        Inputs(bits)
    }
}

/// The last few solves of this thread, by their inputs: a protocol's hundreds of runs
/// (and a tune's candidates' runs) share one controller, so one solve serves them, with
/// the very bits it gave the first time.
struct Memo<T> {
    solved: Vec<(Inputs, T)>,
}

impl<T: Clone> Memo<T> {
    const KEPT: usize = 8;

    const fn new() -> Self {
        Memo { solved: Vec::new() }
    }

    fn get_or(&mut self, key: Inputs, solve: impl FnOnce() -> T) -> T {
        if let Some((_, v)) = self.solved.iter().find(|(k, _)| *k == key) {
            return v.clone();
        }
        let v = solve();
        if self.solved.len() == Self::KEPT {
            self.solved.remove(0);
        }
        self.solved.push((key, v.clone()));
        v
    }
}

thread_local! {
    static RICCATI: std::cell::RefCell<Memo<Result<Riccati, LqrError>>> = const { std::cell::RefCell::new(Memo::new()) };
    static LYAPUNOV: std::cell::RefCell<Memo<Option<Matrix4<f64>>>> = const { std::cell::RefCell::new(Memo::new()) };
}

fn riccati_solved(lin: &Linearization, q: &[f64; 4], r: f64) -> Result<Riccati, LqrError> {
    if !(r.is_finite() && r > 0.0) {
        return Err(LqrError::Weights(format!("R = {r} must be a positive number")));
    }
    if q.iter().any(|v| !(v.is_finite() && *v >= 0.0)) || q.iter().all(|v| *v == 0.0) {
        return Err(LqrError::Weights(format!(
            "Q = diag({}, {}, {}, {}) must be zero or positive, and not all zero",
            q[0], q[1], q[2], q[3]
        )));
    }
    let (a, b) = (lin.a, lin.b);
    let qm = Matrix4::from_diagonal(&Vector4::from(*q));
    let s = b * b.transpose() / r;
    let mut z = DMatrix::<f64>::zeros(8, 8);
    z.view_mut((0, 0), (4, 4)).copy_from(&a);
    z.view_mut((0, 4), (4, 4)).copy_from(&(-s));
    z.view_mut((4, 0), (4, 4)).copy_from(&(-qm));
    z.view_mut((4, 4), (4, 4)).copy_from(&(-a.transpose()));
    for _ in 0..100 {
        let inv = z.clone().try_inverse().ok_or(LqrError::NoSolution(
            "the Hamiltonian has eigenvalues on the imaginary axis",
        ))?;
        let det = z.determinant().abs();
        let c = if det > 0.0 { det.powf(-1.0 / 8.0) } else { 1.0 };
        let next = (&z * c + inv / c) * 0.5;
        let change = (&next - &z).norm();
        z = next;
        if change <= 1e-13 * z.norm() {
            break;
        }
    }
    // sign(H) = W: P solves [W12; W22 + I] P = -[W11 + I; W21] (least squares).
    let id = DMatrix::<f64>::identity(4, 4);
    let mut lhs = DMatrix::<f64>::zeros(8, 4);
    lhs.view_mut((0, 0), (4, 4)).copy_from(&z.view((0, 4), (4, 4)));
    lhs.view_mut((4, 0), (4, 4)).copy_from(&(z.view((4, 4), (4, 4)) + &id));
    let mut rhs = DMatrix::<f64>::zeros(8, 4);
    rhs.view_mut((0, 0), (4, 4))
        .copy_from(&(-(z.view((0, 0), (4, 4)) + &id)));
    rhs.view_mut((4, 0), (4, 4)).copy_from(&(-z.view((4, 0), (4, 4))));
    let p = (lhs.transpose() * &lhs)
        .lu()
        .solve(&(lhs.transpose() * rhs))
        .ok_or(LqrError::NoSolution("the stable subspace is degenerate"))?;
    let mut p = Matrix4::from_iterator(p.iter().copied());
    p = (p + p.transpose()) * 0.5;
    // Newton-Kleinman: each step solves one Lyapunov equation; it converges
    // quadratically from the stabilizing gain the sign function gave.
    for _ in 0..4 {
        let k = b.transpose() * p / r;
        let closed = a - b * k;
        let n = qm + k.transpose() * k * r;
        match solve_lyapunov(&closed, &n) {
            Some(next) => p = next,
            None => break,
        }
    }
    let k = b.transpose() * p / r;
    let closed = a - b * k;
    let eigenvalues: Vec<Complex<f64>> = closed.complex_eigenvalues().iter().copied().collect();
    if eigenvalues.iter().any(|l| l.re.is_nan() || l.re >= 0.0) {
        return Err(LqrError::NoSolution(
            "the closed loop A - BK is not stable (is (A, B) controllable?)",
        ));
    }
    Ok(Riccati {
        p,
        k: [k[0], k[1], k[2], k[3]],
        eigenvalues,
    })
}

/// A linear balancer `tau1 = -K e`, `e = (q1 - pi/2, dq1, q2, dq2)` with both angles
/// wrapped into (-pi, pi].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearBalancer {
    /// The gain `K` on `e = (q1 - pi/2, dq1, q2, dq2)`.
    pub k: [f64; 4],
}

impl LinearBalancer {
    /// The book's printed gains `K = [16.46, 3.13, 16.24, 2.07]`, with the sign that
    /// stabilizes these coordinates: `tau1 = +K_book e` (docs/physics.md, fact 1).
    pub const BOOK: LinearBalancer = LinearBalancer {
        k: [-16.46, -3.13, -16.24, -2.07],
    };

    /// Eigenvalues of `A - B K`.
    pub fn closed_loop_eigenvalues(&self, lin: &Linearization) -> Vec<Complex<f64>> {
        let closed = lin.a - lin.b * RowVector4::from(self.k);
        closed.complex_eigenvalues().iter().copied().collect()
    }
}

impl Controller for LinearBalancer {
    #[inline(always)]
    fn torque(&self, _t: f64, x: &State, _terms: &Terms) -> f64 {
        super::lanes::BalancerLaw::of(self).torque(&crate::model::States::from(*x))
    }

    fn mode(&self) -> Mode {
        Mode::Balance
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, reason = "tests fail loud")]
    use super::*;
    use crate::model::Params;

    /// A remembered solve is the solve, bit for bit, whatever was solved between;
    /// inputs that differ in one weight, or in one bit of A, get their own.
    #[test]
    fn a_remembered_solve_is_a_fresh_one() {
        let lin = Params::BOOK.linearization();
        let first = solve_riccati(&lin, &[1.0; 4], 1.0).expect("solvable");
        let other = solve_riccati(&lin, &[2.0, 1.0, 1.0, 1.0], 1.0).expect("solvable");
        assert_ne!(first.p, other.p);
        let mut nudged = lin;
        nudged.a[(1, 0)] = f64::from_bits(nudged.a[(1, 0)].to_bits() + 1);
        let moved = solve_riccati(&nudged, &[1.0; 4], 1.0).expect("solvable");
        assert_eq!(moved, riccati_solved(&nudged, &[1.0; 4], 1.0).expect("solvable"));
        // More solves than the memo keeps: the first is solved again, the same.
        for i in 0..2 * Memo::<()>::KEPT {
            solve_riccati(&lin, &[1.0 + i as f64, 1.0, 1.0, 1.0], 1.0).expect("solvable");
        }
        for again in [
            solve_riccati(&lin, &[1.0; 4], 1.0),
            riccati_solved(&lin, &[1.0; 4], 1.0),
        ] {
            assert_eq!(again.expect("solvable"), first);
        }
        let k = first.k;
        assert_eq!(
            lyapunov_matrix(&lin, &k, &[1.0; 4], 1.0),
            lyapunov_matrix_solved(&lin, &k, &[1.0; 4], 1.0)
        );
    }
}
