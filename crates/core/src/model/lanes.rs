//! The model's terms over lanes: one state, or several side by side, with the same
//! IEEE operations lane by lane (so the same bits in every lane as alone).

use std::f64::consts::{FRAC_PI_2, PI};

use super::{Params, State};
use crate::lane::{Lane, per_lane};
use crate::math;

per_lane! {
    /// The states `(q1, dq1, q2, dq2)` of the lanes.
    pub struct States {
        /// Link 1's angle from the horizontal, rad.
        q1,
        /// Link 1's speed, rad/s.
        dq1,
        /// Link 2's angle relative to link 1, rad.
        q2,
        /// Link 2's speed, rad/s.
        dq2,
    }
}

impl From<State> for States<f64> {
    #[inline(always)]
    fn from(x: State) -> Self {
        States {
            q1: x.q1,
            dq1: x.dq1,
            q2: x.q2,
            dq2: x.dq2,
        }
    }
}

impl From<States<f64>> for State {
    #[inline(always)]
    fn from(x: States<f64>) -> Self {
        State::new(x.q1, x.dq1, x.q2, x.dq2)
    }
}

impl<L: Lane> States<L> {
    /// Lane `i`'s state.
    #[inline(always)]
    pub fn state(&self, i: usize) -> State {
        self.get(i).into()
    }

    /// Lane `i` set to `x`.
    #[inline(always)]
    pub fn set_state(&mut self, i: usize, x: State) {
        self.put(i, &x.into());
    }

    /// `[sin q1, cos q1, sin q2, cos q2]` of every lane.
    #[inline(always)]
    pub fn trig(&self) -> [L; 4] {
        let (s1, c1) = math::sin_cos(self.q1);
        let (s2, c2) = math::sin_cos(self.q2);
        [s1, c1, s2, c2]
    }

    /// The lanes whose state is finite and whose speeds are at most `limit`.
    #[inline(always)]
    pub fn sound(&self, limit: f64) -> L::Mask {
        // A sum is finite only if every term is.
        let finite = (self.q1 + self.dq1 + self.q2 + self.dq2).is_finite();
        finite & self.dq1.abs().max(self.dq2.abs()).le(L::splat(limit))
    }
}

per_lane! {
    /// The five thetas (5.1) and g as the terms use them: theta2, theta3 and the
    /// products that every state's terms would otherwise form again (each the very
    /// product (5.5)-(5.18) write, so the same bits).
    pub struct Thetas {
        /// theta2.
        t2,
        /// theta3.
        t3,
        /// `theta1 theta2`.
        t1_t2,
        /// `theta1 + theta2`.
        t1_plus_t2,
        /// `2 theta3`.
        two_t3,
        /// `-(theta3^2)`.
        minus_t3_squared,
        /// `theta4 g`.
        t4_g,
        /// `theta5 g`.
        t5_g,
        /// `theta2 / 2`.
        half_t2,
        /// `E_top = (theta4 + theta5) g` (5.14).
        energy_top,
    }
}

impl Thetas<f64> {
    /// The products of `params`.
    #[inline(always)]
    pub fn of(params: &Params) -> Self {
        let [t1, t2, t3, t4, t5] = params.theta;
        let g = params.g;
        Thetas {
            t2,
            t3,
            t1_t2: t1 * t2,
            t1_plus_t2: t1 + t2,
            two_t3: 2.0 * t3,
            minus_t3_squared: -(t3 * t3),
            t4_g: t4 * g,
            t5_g: t5 * g,
            half_t2: 0.5 * t2,
            energy_top: params.energy_top(),
        }
    }
}

per_lane! {
    /// The trigonometric and inertia terms of a state, computed once and shared by the
    /// dynamics and the controllers (each RK stage evaluates them exactly once).
    pub struct Terms {
        /// sin q1.
        s1,
        /// cos q1.
        c1,
        /// sin q2.
        s2,
        /// cos q2.
        c2,
        /// sin(q1 + q2).
        s12,
        /// cos(q1 + q2).
        c12,
        /// `Delta = theta1 theta2 - theta3^2 cos^2 q2 > 0` (5.18).
        delta,
        /// `1 / Delta`, computed once: both accelerations divide by it.
        inv_delta,
        /// `D11 = theta1 + theta2 + 2 theta3 cos q2` (5.5).
        d11,
        /// `D12 = theta2 + theta3 cos q2` (5.5).
        d12,
        /// The first bias force of `-C(q, dq) dq - g(q)`: `D ddq = (tau1, 0) + bias` (5.4).
        bias1,
        /// The second bias force.
        bias2,
        /// `F` of (5.17), `theta2 bias1 - D12 bias2`: the drift of `Delta ddq1` when
        /// `tau1 = 0`.
        f,
        /// Potential energy `theta4 g sin q1 + theta5 g sin(q1 + q2)`.
        potential,
        /// Total energy `E` (5.13).
        energy,
    }
}

impl<L: Lane> Thetas<L> {
    /// The terms of `x` given `[sin q1, cos q1, sin q2, cos q2]`.
    #[inline(always)]
    pub fn terms(&self, x: &States<L>, [s1, c1, s2, c2]: [L; 4]) -> Terms<L> {
        let two = L::splat(2.0);
        let half = L::splat(0.5);
        // Products and sums fused as `a.mul_add(b, c)` = a b + c rounded once: fewer
        // operations, and the same bits on every CPU.
        let s12 = s1.mul_add(c2, c1 * s2);
        let c12 = c1.mul_add(c2, -(s1 * s2));
        let delta = (self.minus_t3_squared * c2).mul_add(c2, self.t1_t2);
        let d11 = self.two_t3.mul_add(c2, self.t1_plus_t2);
        let d12 = self.t3.mul_add(c2, self.t2);
        // -C dq - g from (5.6)-(5.7), with h = theta3 sin q2.
        let h = self.t3 * s2;
        let g2 = self.t5_g * c12;
        let bias1 = h.mul_add(x.dq2 * two.mul_add(x.dq1, x.dq2), -self.t4_g.mul_add(c1, g2));
        let bias2 = -h.mul_add(x.dq1 * x.dq1, g2);
        // Inverting D = [[D11, D12], [D12, theta2]] gives Delta ddq1 = theta2 tau1 + F.
        let f = self.t2.mul_add(bias1, -(d12 * bias2));
        // E = 1/2 dq^T D dq + theta4 g sin q1 + theta5 g sin(q1 + q2)   (5.13), the
        // kinetic part grouped so the speeds pass through few dependent operations.
        let kinetic = x
            .dq1
            .mul_add((half * d11).mul_add(x.dq1, d12 * x.dq2), self.half_t2 * (x.dq2 * x.dq2));
        let potential = self.t4_g.mul_add(s1, self.t5_g * s12);
        Terms {
            s1,
            c1,
            s2,
            c2,
            s12,
            c12,
            delta,
            inv_delta: L::splat(1.0) / delta,
            d11,
            d12,
            bias1,
            bias2,
            f,
            potential,
            energy: kinetic + potential,
        }
    }
}

/// `(sin(a + d), cos(a + d))` from `(sin a, cos a)` and a small step `d`, by the
/// addition formulas: the RK stages move each angle by `h dq`, far less than a radian,
/// and a short series for `d` costs much less than a full `sin_cos`. Below
/// [`ROTATE_SERIES_BOUND`] `sin d` and `cos d` come from their Taylor series; elsewhere
/// (and for a NaN) from [`math::sin_cos`].
#[inline(always)]
pub fn rotate<L: Lane>(sin_a: L, cos_a: L, d: L) -> (L, L) {
    let c = L::splat;
    let d2 = d * d;
    // sin d = d + d^3 (-1/3! + d^2 (1/5! + d^2 (-1/7! + d^2 / 9!))), Horner in d^2.
    let ps = c(1.0 / 362_880.0)
        .mul_add(d2, c(-1.0 / 5040.0))
        .mul_add(d2, c(1.0 / 120.0))
        .mul_add(d2, c(-1.0 / 6.0));
    let mut sd = (d * d2).mul_add(ps, d);
    // cos d = 1 + d^2 (-1/2! + d^2 (1/4! + d^2 (-1/6! + d^2 (1/8! - d^2 / 10!)))).
    let pc = c(-1.0 / 3_628_800.0)
        .mul_add(d2, c(1.0 / 40_320.0))
        .mul_add(d2, c(-1.0 / 720.0))
        .mul_add(d2, c(1.0 / 24.0))
        .mul_add(d2, c(-0.5));
    let mut cd = d2.mul_add(pc, c(1.0));
    let series = d.abs().lt(c(ROTATE_SERIES_BOUND));
    if !L::all(series) {
        let (s, co) = math::sin_cos(d);
        sd = L::select(series, sd, s);
        cd = L::select(series, cd, co);
    }
    (sin_a * cd + cos_a * sd, cos_a * cd - sin_a * sd)
}

/// Below this step `d` the series of [`rotate`] for `sin d` (to d^9) and `cos d` (to
/// d^10) is exact to a tenth of an ulp: the first omitted terms, d^11 / 11! and
/// d^12 / 12!, are below 1.2e-17 at d = 1/8 (a joint at 125 rad/s over a 1 ms step).
pub const ROTATE_SERIES_BOUND: f64 = 0.125;

/// Below this size an angle is its own wrap into (-pi, pi], to the bit
/// (`floor((a + pi) / 2 pi)` is 0, and `a - 0 = a`).
const UNWRAPPED: f64 = 3.0;

/// Each lane's angle wrapped into (-pi, pi]; the divisions only where some lane's angle
/// is beyond [`UNWRAPPED`].
#[inline(always)]
pub fn wrap<L: Lane>(a: L) -> L {
    let small = a.abs().lt(L::splat(UNWRAPPED));
    if L::all(small) {
        return a;
    }
    let tau = L::splat(2.0 * PI);
    let w = a - tau * ((a + L::splat(PI)) / tau).floor();
    // floor puts exactly -pi at -pi; the interval is closed at +pi.
    let w = L::select(w.le(L::splat(-PI)), w + tau, w);
    L::select(small, a, w)
}

/// The wrapped error from the top, `(q1 - pi/2, dq1, q2, dq2)`, of every lane.
#[inline(always)]
pub fn error_from_top<L: Lane>(x: &States<L>) -> [L; 4] {
    [wrap(x.q1 - L::splat(FRAC_PI_2)), x.dq1, wrap(x.q2), x.dq2]
}

per_lane! {
    /// What a plant has beyond its five thetas, per lane: viscous and Coulomb friction
    /// and the motor's rotor (zeros: none).
    pub struct Extras {
        /// Viscous friction at the shoulder, N m s / rad.
        b1,
        /// Viscous friction at the elbow, N m s / rad.
        b2,
        /// Coulomb friction `cf atan(k dq)` at the shoulder, N m.
        cf1,
        /// Coulomb friction at the elbow, N m.
        cf2,
        /// The Coulomb friction's steepness `k`, s/rad.
        steepness,
        /// The rotor's addition to D11.
        a11,
        /// The rotor's addition to D12.
        a12,
        /// The rotor's addition to D22.
        a22,
    }
}

per_lane! {
    /// The accelerations of the lanes as affine functions of the shoulder torque:
    /// `ddq = free + gain tau1` ((5.17)-(5.18) are linear in `tau1`).
    pub struct Affine {
        /// `ddq1` under zero torque.
        free1,
        /// `ddq2` under zero torque.
        free2,
        /// `d ddq1 / d tau1`.
        gain1,
        /// `d ddq2 / d tau1`.
        gain2,
    }
}

impl<L: Lane> Affine<L> {
    /// `ddq1` under `tau1`.
    #[inline(always)]
    pub fn ddq1(&self, tau1: L) -> L {
        self.gain1.mul_add(tau1, self.free1)
    }
    /// `ddq2` under `tau1`.
    #[inline(always)]
    pub fn ddq2(&self, tau1: L) -> L {
        self.gain2.mul_add(tau1, self.free2)
    }
}

/// A plant per lane: its five thetas and g, and its extras.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant<L = f64> {
    /// The five thetas and g, as the terms use them.
    pub thetas: Thetas<L>,
    /// Friction and rotor.
    pub extras: Extras<L>,
}

impl<L: Lane> Plant<L> {
    /// Every lane the given one's.
    pub fn splat(one: &Plant<f64>) -> Self {
        Plant {
            thetas: Thetas::splat(&one.thetas),
            extras: Extras::splat(&one.extras),
        }
    }

    /// Lane `i` set to the given one's.
    pub fn put(&mut self, i: usize, one: &Plant<f64>) {
        self.thetas.put(i, &one.thetas);
        self.extras.put(i, &one.extras);
    }

    /// The friction torques that oppose the joints' motion: `b dq`, and with `REAL`
    /// also `cf atan(k dq)` (computed only when `coulomb` says some lane has it, and
    /// added as 0 elsewhere, so that a lane's bits do not depend on its neighbours).
    #[inline(always)]
    pub fn friction<const REAL: bool>(&self, x: &States<L>, coulomb: [bool; 2]) -> [L; 2] {
        let e = &self.extras;
        let viscous = [e.b1 * x.dq1, e.b2 * x.dq2];
        if !REAL {
            return viscous;
        }
        [
            viscous[0] + coulomb_part(coulomb[0], e.cf1, e.steepness, x.dq1),
            viscous[1] + coulomb_part(coulomb[1], e.cf2, e.steepness, x.dq2),
        ]
    }

    /// The accelerations at a state whose terms are `t`, as affine functions of the
    /// shoulder torque, under the torques `u` that oppose the joints (friction less any
    /// disturbance): `D ddq = (tau1, 0) + bias - u`. In the book's form (`REAL` false)
    /// `D` is (5.5) and `D^-1 = [[theta2, -D12], [-D12, D11]] / Delta`, whose first row
    /// without `u` is F (5.17); with `REAL` the rotor adds to `D` (zero additions give
    /// the same bits as none: `det` is `Delta` plus terms that vanish).
    #[inline(always)]
    pub fn accelerations<const REAL: bool>(&self, t: &Terms<L>, [u1, u2]: [L; 2]) -> Affine<L> {
        let t2 = self.thetas.t2;
        let (m11, m12, m22, inv, f) = if REAL {
            let e = &self.extras;
            let (m11, m12, m22) = (t.d11 + e.a11, t.d12 + e.a12, t2 + e.a22);
            // det = (D11 + a11)(theta2 + a22) - (D12 + a12)^2.
            let det = t.delta + t.d11 * e.a22 + e.a11 * m22 - e.a12 * (L::splat(2.0) * t.d12 + e.a12);
            (
                m11,
                m12,
                m22,
                L::splat(1.0) / det,
                m22.mul_add(t.bias1, -(m12 * t.bias2)),
            )
        } else {
            (t.d11, t.d12, t2, t.inv_delta, t.f)
        };
        Affine {
            free1: (f - m22.mul_add(u1, -(m12 * u2))) * inv,
            free2: m11.mul_add(t.bias2 - u2, -(m12 * (t.bias1 - u1))) * inv,
            gain1: m22 * inv,
            gain2: -m12 * inv,
        }
    }
}

/// A joint's smooth Coulomb friction `cf atan(k dq)`, zero where `cf` is (or `on` is
/// false). A function, not a closure, so that it is inlined and compiled with the
/// caller's instructions.
#[inline(always)]
fn coulomb_part<L: Lane>(on: bool, cf: L, steepness: L, dq: L) -> L {
    let zero = L::splat(0.0);
    if on {
        L::select(cf.eq(zero), zero, cf * math::atan(steepness * dq))
    } else {
        zero
    }
}
