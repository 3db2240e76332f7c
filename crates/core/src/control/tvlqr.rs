//! Tracking a reference trajectory: `tau1 = tau_ref(t) - K(t) (x - x_ref(t)) + k(t)`,
//! with the gains from the trajectory's file or from a time-varying LQR (TVLQR) that
//! is computed here along the trajectory.
//!
//! The TVLQR is the platform's: the discrete Riccati recursion, backward from
//! `P_N = Qf` at the trajectory's own steps `h_k = t_{k+1} - t_k`, on the Euler
//! discretization of the controller's model linearized at each sample,
//! `A_k = I + h_k A(x_k, tau_k)`, `B_k = h_k B(x_k)`:
//!
//! ```text
//! K_k = (R + B_k^T P_{k+1} B_k)^-1 B_k^T P_{k+1} A_k
//! P_k = Q + A_k^T P_{k+1} (A_k - B_k K_k)
//! ```
//!
//! with `Q` and `R` per step, `P_k` symmetrized at each step (round-off otherwise grows
//! along the unstable top). With `Q h` and `R h` per step on a path resting at the top,
//! `K_k` and `P_k` approach the continuous LQR's as `h -> 0`.
//! The last sample has no step after it and keeps a zero gain, as on the platform.
//! Reference, torque and gains are then interpolated by [`Piecewise`].

use nalgebra::{Matrix4, RowVector4, Vector4};

use super::trajectory::{Piecewise, PiecewiseError, Trajectory};
use super::{Controller, Mode};
use crate::model::{Params, State, Terms, wrap_angle};

/// The TVLQR's weights, in our state order `(q1, dq1, q2, dq2)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TvlqrWeights {
    /// `Q = diag(q)` per step.
    pub q: [f64; 4],
    /// `R` on the shoulder torque per step.
    pub r: f64,
    /// The final cost `Qf` at the trajectory's last sample.
    pub qf: Matrix4<f64>,
}

/// The TVLQR gains `K_k` and cost matrices `P_k` at every sample of `traj`, on the
/// linearization of `params` along it (see the module).
pub fn tvlqr_gains(params: &Params, traj: &Trajectory, w: &TvlqrWeights) -> (Vec<[f64; 4]>, Vec<Matrix4<f64>>) {
    let n = traj.len();
    let q = Matrix4::from_diagonal(&Vector4::from(w.q));
    let mut k = vec![[0.0; 4]; n];
    let mut p = vec![Matrix4::zeros(); n];
    let Some(last) = p.last_mut() else {
        return (k, p);
    };
    *last = w.qf;
    for i in (0..n.saturating_sub(1)).rev() {
        let h = traj.t[i + 1] - traj.t[i];
        let lin = params.linearization_at(&traj.x[i], traj.tau[i]);
        let a = Matrix4::identity() + lin.a * h;
        let b = lin.b * h;
        let next = p[i + 1];
        let pb = next * b;
        let s = w.r + (b.transpose() * pb)[0];
        let gain: RowVector4<f64> = pb.transpose() * a / s;
        // Kept symmetric: in this form round-off's antisymmetric part grows by the
        // open-loop instability at the top and swamps P within seconds.
        let pk = q + a.transpose() * next * (a - b * gain);
        p[i] = (pk + pk.transpose()) * 0.5;
        k[i] = [gain[0], gain[1], gain[2], gain[3]];
    }
    (k, p)
}

/// The reference at one time: the state and torque to track, and the gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// The state to track.
    pub x: State,
    /// The feedforward torque, N m.
    pub tau: f64,
    /// The gain `K` on `x - x_ref`.
    pub k: [f64; 4],
    /// The offset `k` added to the torque.
    pub offset: f64,
}

/// A trajectory tracker: `tau1 = tau_ref - K (x - x_ref) + k` at `min(t, end)`, so that
/// after the file ends it holds the final point.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryLaw {
    end: f64,
    /// Channels q1, dq1, q2, dq2, tau, K1..K4, offset.
    reference: Piecewise,
}

impl TrajectoryLaw {
    /// Tracks `traj` with the given gains at its samples, interpolated over `sections`
    /// cubic sections (0: linearly).
    pub fn new(
        traj: &Trajectory,
        gains: &[[f64; 4]],
        offsets: &[f64],
        sections: usize,
    ) -> Result<Self, PiecewiseError> {
        let mut channels: Vec<Vec<f64>> = vec![
            traj.x.iter().map(|x| x.q1).collect(),
            traj.x.iter().map(|x| x.dq1).collect(),
            traj.x.iter().map(|x| x.q2).collect(),
            traj.x.iter().map(|x| x.dq2).collect(),
            traj.tau.clone(),
        ];
        for j in 0..4 {
            channels.push(gains.iter().map(|k| k[j]).collect());
        }
        channels.push(offsets.to_vec());
        Ok(Self {
            end: traj.end(),
            reference: Piecewise::new(&traj.t, &channels, sections)?,
        })
    }

    /// Tracks `traj` with the file's own gains (None if it has none).
    pub fn with_file_gains(traj: &Trajectory, sections: usize) -> Option<Result<Self, PiecewiseError>> {
        let g = traj.gains.as_ref()?;
        let k: Vec<[f64; 4]> = g.iter().map(|g| g.k).collect();
        let offsets: Vec<f64> = g.iter().map(|g| g.offset).collect();
        Some(Self::new(traj, &k, &offsets, sections))
    }

    /// Tracks `traj` with the TVLQR of `params` and `weights` along it.
    pub fn tvlqr(
        params: &Params,
        traj: &Trajectory,
        weights: &TvlqrWeights,
        sections: usize,
    ) -> Result<Self, PiecewiseError> {
        let (k, _) = tvlqr_gains(params, traj, weights);
        Self::new(traj, &k, &vec![0.0; traj.len()], sections)
    }

    /// The trajectory's last time, s.
    pub fn end(&self) -> f64 {
        self.end
    }

    /// The reference at time `t` (the final one after the end).
    pub fn reference(&self, t: f64) -> Reference {
        let mut v = [0.0; 10];
        self.reference.at(t.min(self.end), &mut v);
        Reference {
            x: State::new(v[0], v[1], v[2], v[3]),
            tau: v[4],
            k: [v[5], v[6], v[7], v[8]],
            offset: v[9],
        }
    }
}

impl Controller for TrajectoryLaw {
    fn torque(&self, t: f64, x: &State, _terms: &Terms) -> f64 {
        let r = self.reference(t);
        // Angles wrapped: a link a full turn away is on the path.
        let e = [
            wrap_angle(x.q1 - r.x.q1),
            x.dq1 - r.x.dq1,
            wrap_angle(x.q2 - r.x.q2),
            x.dq2 - r.x.dq2,
        ];
        r.tau - (r.k[0] * e[0] + r.k[1] * e[1] + r.k[2] * e[2] + r.k[3] * e[3]) + r.offset
    }

    fn mode(&self) -> Mode {
        Mode::Swing
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::solve_riccati;

    fn at_top(n: usize, h: f64) -> Trajectory {
        Trajectory {
            t: (0..n).map(|i| i as f64 * h).collect(),
            x: vec![State::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0); n],
            tau: vec![0.0; n],
            gains: None,
        }
    }

    /// Run long enough backward on a trajectory resting at the top, the recursion
    /// reaches the steady state of the discrete Riccati equation; its gain is the
    /// continuous LQR's, and `h P` its `P`, up to the Euler step's O(h).
    #[test]
    fn on_a_constant_trajectory_at_the_top_tvlqr_reaches_the_steady_state_riccati_solution() {
        let params = Params::BOOK;
        let (q, r) = ([1.0, 1.0, 1.0, 1.0], 1.0);
        let lqr = solve_riccati(&params.linearization(), &q, r).expect("lqr");
        let h = 1e-4;
        let traj = at_top(40_000, h);
        let w = TvlqrWeights {
            q: q.map(|v| v * h),
            r: r * h,
            qf: Matrix4::zeros(),
        };
        let (k, p) = tvlqr_gains(&params, &traj, &w);
        let (k0, p0) = (k[0], p[0]);
        for (a, b) in k0.iter().zip(&lqr.k) {
            assert!((a - b).abs() < 1e-2 * b.abs().max(1.0), "K {k0:?} vs {:?}", lqr.k);
        }
        assert!(
            (p0 - lqr.p).abs().max() < 1e-2 * lqr.p.abs().max(),
            "P {p0} vs {}",
            lqr.p
        );
        // And it is a fixed point: the discrete algebraic Riccati equation holds.
        let lin = params.linearization_at(&traj.x[0], 0.0);
        let (a, b) = (Matrix4::identity() + lin.a * h, lin.b * h);
        let qm = Matrix4::from_diagonal(&Vector4::from(w.q));
        let s = w.r + (b.transpose() * p0 * b)[0];
        let dare = qm + a.transpose() * p0 * a - a.transpose() * p0 * b * b.transpose() * p0 * a / s;
        assert!(
            (dare - p0).abs().max() < 1e-9 * p0.abs().max(),
            "{}",
            (dare - p0).abs().max()
        );
        // The last sample keeps its final cost and no gain.
        assert_eq!(k[k.len() - 1], [0.0; 4]);
        assert_eq!(p[p.len() - 1], Matrix4::zeros());
    }

    #[test]
    fn the_law_tracks_the_reference_and_holds_the_final_point_after_the_end() {
        let traj = at_top(200, 0.01);
        let k = vec![[1.0, 2.0, 3.0, 4.0]; 200];
        let law = TrajectoryLaw::new(&traj, &k, &[0.5; 200], 10).expect("law");
        let top = traj.x[0];
        let terms = Params::BOOK.terms(&top);
        assert!((law.torque(0.3, &top, &terms) - 0.5).abs() < 1e-12);
        let off = State::new(top.q1 + 0.01, 0.0, 2.0 * std::f64::consts::PI, 0.0);
        let expected = 0.5 - 0.01;
        assert!((law.torque(0.3, &off, &terms) - expected).abs() < 1e-9);
        assert_eq!(law.reference(50.0), law.reference(law.end()));
    }
}
