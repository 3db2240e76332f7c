//! What both kinds of lanes (the ideal loop's and the general path's) are made of:
//! one `f64` per lane in plain arrays, worked on element by element (see the module
//! above), the states and sines of a group, and the checks and rotations they share.

use pendubot_core::model::{Params, ROTATE_SERIES_BOUND, State};
use pendubot_core::sim::RUNAWAY_SPEED;

/// One value per lane.
pub(super) type L<const N: usize> = [f64; N];

/// `f(i)` for every lane: the element-wise loops LLVM turns into vector instructions.
#[inline(always)]
pub(super) fn lanes<const N: usize>(mut f: impl FnMut(usize) -> f64) -> L<N> {
    let mut out = [0.0; N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = f(i);
    }
    out
}

/// The states of the lanes, `(q1, dq1, q2, dq2)`.
#[derive(Clone, Copy)]
pub(super) struct X<const N: usize> {
    pub(super) q1: L<N>,
    pub(super) dq1: L<N>,
    pub(super) q2: L<N>,
    pub(super) dq2: L<N>,
}

impl<const N: usize> X<N> {
    /// Lane `i`'s state.
    #[inline(always)]
    pub(super) fn state(&self, i: usize) -> State {
        State::new(self.q1[i], self.dq1[i], self.q2[i], self.dq2[i])
    }
}

/// `[sin q1, cos q1, sin q2, cos q2]` per lane.
#[derive(Clone, Copy)]
pub(super) struct Trig<const N: usize> {
    pub(super) s1: L<N>,
    pub(super) c1: L<N>,
    pub(super) s2: L<N>,
    pub(super) c2: L<N>,
}

impl<const N: usize> Trig<N> {
    /// Lane `i`'s, as `Params::terms_with_trig` takes them.
    #[inline(always)]
    pub(super) fn of(&self, i: usize) -> [f64; 4] {
        [self.s1[i], self.c1[i], self.s2[i], self.c2[i]]
    }
}

/// `(sin(a + d), cos(a + d))` from `(sin a, cos a)` per lane, as `model::rotate`: the
/// series in every lane, then `sin_cos` in the rare lanes whose `d` is too large.
#[inline(always)]
pub(super) fn rotate<const N: usize>(s: &L<N>, c: &L<N>, d: &L<N>) -> (L<N>, L<N>) {
    let d2: L<N> = lanes(|i| d[i] * d[i]);
    let sd: L<N> = lanes(|i| d[i] - (d[i] * d2[i]) * ((1.0 / 6.0) - d2[i] * (1.0 / 120.0)));
    let cd: L<N> = lanes(|i| 1.0 - d2[i] * (0.5 - d2[i] * ((1.0 / 24.0) - d2[i] * (1.0 / 720.0))));
    let mut sn = lanes(|i| s[i] * cd[i] + c[i] * sd[i]);
    let mut cn = lanes(|i| c[i] * cd[i] - s[i] * sd[i]);
    if any::<N>(|i| !in_series(d[i])) {
        for i in 0..N {
            if !in_series(d[i]) {
                let (sd, cd) = d[i].sin_cos();
                sn[i] = s[i] * cd + c[i] * sd;
                cn[i] = c[i] * cd - s[i] * sd;
            }
        }
    }
    (sn, cn)
}

/// The rotation by `d` takes the series (false for a NaN, as in `model::rotate`).
#[inline(always)]
fn in_series(d: f64) -> bool {
    d.abs() < ROTATE_SERIES_BOUND
}

/// Whether `f` holds in any lane (an OR of every lane, no early exit: it vectorizes).
#[inline(always)]
pub(super) fn any<const N: usize>(f: impl Fn(usize) -> bool) -> bool {
    let mut m = 0u64;
    for i in 0..N {
        m |= u64::from(f(i));
    }
    m != 0
}

/// A finite state with no runaway speed (`Simulation::check_divergence`).
#[inline(always)]
pub(super) fn is_sound<const N: usize>(x: &X<N>, i: usize) -> bool {
    // A sum is finite only if every term is.
    let finite = (x.q1[i] + x.dq1[i] + x.q2[i] + x.dq2[i]).is_finite();
    finite & (x.dq1[i].abs().max(x.dq2[i].abs()) <= RUNAWAY_SPEED)
}

/// `sin_cos` of both angles, lane by lane (the C library's, as the scalar step).
#[inline(always)]
pub(super) fn exact_trig<const N: usize>(x: &X<N>) -> Trig<N> {
    let mut tr = Trig {
        s1: [0.0; N],
        c1: [0.0; N],
        s2: [0.0; N],
        c2: [0.0; N],
    };
    for i in 0..N {
        (tr.s1[i], tr.c1[i]) = x.q1[i].sin_cos();
        (tr.s2[i], tr.c2[i]) = x.q2[i].sin_cos();
    }
    tr
}

/// The plant's five thetas and g per lane as the stages use them: theta2, theta3, and
/// the products of them that every stage would otherwise form again (each the very
/// product the scalar step forms, so the same bits).
pub(super) struct Thetas<const N: usize> {
    pub(super) t2: L<N>,
    pub(super) t3: L<N>,
    /// `theta1 theta2`, `theta1 + theta2`, `2 theta3`, `-(theta3^2)`, `theta4 g`,
    /// `theta5 g`.
    t1_t2: L<N>,
    t1_plus_t2: L<N>,
    two_t3: L<N>,
    minus_t3_squared: L<N>,
    pub(super) t4_g: L<N>,
    pub(super) t5_g: L<N>,
}

impl<const N: usize> Thetas<N> {
    pub(super) fn new(params: impl Fn(usize) -> Params) -> Self {
        let of = |f: &dyn Fn([f64; 5], f64) -> f64| -> L<N> {
            lanes(|i| {
                let p = params(i);
                f(p.theta, p.g)
            })
        };
        Thetas {
            t2: of(&|t, _| t[1]),
            t3: of(&|t, _| t[2]),
            t1_t2: of(&|t, _| t[0] * t[1]),
            t1_plus_t2: of(&|t, _| t[0] + t[1]),
            two_t3: of(&|t, _| 2.0 * t[2]),
            minus_t3_squared: of(&|t, _| -(t[2] * t[2])),
            t4_g: of(&|t, g| t[3] * g),
            t5_g: of(&|t, g| t[4] * g),
        }
    }

    /// `Delta` (5.18) given the sines, as `Params::terms_with_trig`.
    #[inline(always)]
    pub(super) fn delta(&self, tr: &Trig<N>) -> L<N> {
        lanes(|i| (self.minus_t3_squared[i] * tr.c2[i]).mul_add(tr.c2[i], self.t1_t2[i]))
    }

    /// `(D11, D12, bias1, bias2)` at `x` given its sines: the inertia terms (5.5) and
    /// the bias forces `-C dq - g` (5.6)-(5.7), as `Params::terms_with_trig`.
    #[inline(always)]
    pub(super) fn inertia_and_bias(&self, x: &X<N>, tr: &Trig<N>) -> (L<N>, L<N>, L<N>, L<N>) {
        let (t2, t3) = (&self.t2, &self.t3);
        let c12: L<N> = lanes(|i| tr.c1[i].mul_add(tr.c2[i], -(tr.s1[i] * tr.s2[i])));
        let d11 = lanes(|i| self.two_t3[i].mul_add(tr.c2[i], self.t1_plus_t2[i]));
        let d12 = lanes(|i| t3[i].mul_add(tr.c2[i], t2[i]));
        let h: L<N> = lanes(|i| t3[i] * tr.s2[i]);
        let g2: L<N> = lanes(|i| self.t5_g[i] * c12[i]);
        let bias1 = lanes(|i| {
            h[i].mul_add(
                x.dq2[i] * 2.0f64.mul_add(x.dq1[i], x.dq2[i]),
                -self.t4_g[i].mul_add(tr.c1[i], g2[i]),
            )
        });
        let bias2 = lanes(|i| -h[i].mul_add(x.dq1[i] * x.dq1[i], g2[i]));
        (d11, d12, bias1, bias2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_core::model::rotate_pair;

    #[test]
    fn lane_rotation_gives_the_bits_of_the_scalar_one() {
        // Steps on both sides of the series' bound (2^-6), and a NaN.
        let d = [1e-9, -3.7e-4, 2.5e-3, -0.0099, 0.015625, -0.0157, 0.4, f64::NAN];
        let a: [f64; 8] = std::array::from_fn(|i| -3.0 + 0.83 * i as f64);
        let (s, c): (Vec<f64>, Vec<f64>) = a.iter().map(|a| a.sin_cos()).unzip();
        let (s, c): ([f64; 8], [f64; 8]) = (s.try_into().expect("8"), c.try_into().expect("8"));
        let (sn, cn) = rotate(&s, &c, &d);
        for i in 0..8 {
            // rotate_pair with the same angle twice: its lanes are model::rotate's.
            let (ps, pc) = rotate_pair([s[i]; 2], [c[i]; 2], [d[i]; 2]);
            assert_eq!(
                [sn[i], cn[i]].map(f64::to_bits),
                [ps[0], pc[0]].map(f64::to_bits),
                "lane {i}"
            );
        }
    }

    #[test]
    fn any_lane() {
        assert!(!any::<4>(|_| false));
        for k in 0..4 {
            assert!(any::<4>(|i| i == k));
        }
    }
}
