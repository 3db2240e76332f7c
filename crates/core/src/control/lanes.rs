//! The laws over lanes: the energy law (5.33), Spong's PFL and the linear balancer
//! written once for one state or several side by side, and the supervisor of each lane
//! around them. The scalar laws ([`super::EnergySwingUp`], [`super::PflSwingUp`],
//! [`super::LinearBalancer`]) are these at one lane, so every lane gives the bits it
//! would give alone.

use std::f64::consts::FRAC_PI_2;

use super::{Controller, EnergySwingUp, LinearBalancer, Mode, PflSwingUp, Supervisor, SwingUp};
use crate::lane::{Lane, per_lane};
use crate::model::{State, States, Terms, error_from_top};

per_lane! {
    /// The energy law (5.33) of each lane: its gains, its model's `E_top` and theta2.
    pub struct EnergyLaw {
        /// kP.
        kp,
        /// kD.
        kd,
        /// kE.
        ke,
        /// `E_top` of the law's model (5.14).
        energy_top,
        /// `kD theta2`.
        kd_t2,
        /// `theta2 / 2` of the law's model.
        half_t2,
    }
}

impl EnergyLaw<f64> {
    /// The lane form of a law.
    #[inline(always)]
    pub fn of(law: &EnergySwingUp) -> Self {
        let t2 = law.params.theta[1];
        EnergyLaw {
            kp: law.gains.kp,
            kd: law.gains.kd,
            ke: law.gains.ke,
            energy_top: law.params.energy_top(),
            kd_t2: law.gains.kd * t2,
            half_t2: 0.5 * t2,
        }
    }
}

impl<L: Lane> EnergyLaw<L> {
    /// The denominator of (5.33), `Delta kE E~ + kD theta2`, written as a quadratic form
    /// in the speeds whose coefficients come from the angles alone: in the integrator a
    /// stage's angles are known a stage before its speeds, so the speeds reach the
    /// division through four operations (not the eight of `E`, then `E~`, then the
    /// products).
    #[inline(always)]
    pub fn denominator(&self, x: &States<L>, terms: &Terms<L>) -> L {
        let k = terms.delta * self.ke;
        let half = L::splat(0.5);
        // kE Delta E~ = k (1/2 D11 dq1^2 + D12 dq1 dq2 + 1/2 theta2 dq2^2 + P - E_top)
        let constant = k.mul_add(terms.potential - self.energy_top, self.kd_t2);
        x.dq1.mul_add(
            (half * k * terms.d11).mul_add(x.dq1, (k * terms.d12) * x.dq2),
            ((k * self.half_t2) * x.dq2).mul_add(x.dq2, constant),
        )
    }

    /// The numerator of (5.33), `kD F + Delta (dq1 + kP q1~)`.
    #[inline(always)]
    pub fn numerator(&self, x: &States<L>, terms: &Terms<L>) -> L {
        self.kd.mul_add(
            terms.f,
            terms.delta * self.kp.mul_add(x.q1 - L::splat(FRAC_PI_2), x.dq1),
        )
    }

    /// The torque (5.33) and its denominator.
    #[inline(always)]
    pub fn torque_and_denominator(&self, x: &States<L>, terms: &Terms<L>) -> (L, L) {
        let d = self.denominator(x, terms);
        (-self.numerator(x, terms) / d, d)
    }
}

per_lane! {
    /// Spong's PFL of each lane (see [`PflSwingUp`]).
    pub struct PflLaw {
        /// The outer loop's stiffness.
        kp,
        /// The outer loop's damping.
        kd,
        /// The angle link 1 is driven to.
        q1_target,
        /// theta2 of the law's model.
        t2,
    }
}

impl PflLaw<f64> {
    /// The lane form of a law.
    #[inline(always)]
    pub fn of(law: &PflSwingUp) -> Self {
        PflLaw {
            kp: law.kp,
            kd: law.kd,
            q1_target: law.q1_target,
            t2: law.params.theta[1],
        }
    }
}

impl<L: Lane> PflLaw<L> {
    /// `ddq1 = v = kp (q1_target - q1) - kd dq1` through (5.17).
    #[inline(always)]
    pub fn torque(&self, x: &States<L>, terms: &Terms<L>) -> L {
        let v = self.kp * (self.q1_target - x.q1) - self.kd * x.dq1;
        (terms.delta * v - terms.f) / self.t2
    }
}

per_lane! {
    /// A linear balancer's gain per lane (zeros: none).
    pub struct BalancerLaw {
        /// On `q1 - pi/2`.
        k1,
        /// On `dq1`.
        k2,
        /// On `q2`.
        k3,
        /// On `dq2`.
        k4,
    }
}

impl BalancerLaw<f64> {
    /// The lane form of a balancer.
    pub fn of(b: &LinearBalancer) -> Self {
        let [k1, k2, k3, k4] = b.k;
        BalancerLaw { k1, k2, k3, k4 }
    }
}

impl<L: Lane> BalancerLaw<L> {
    /// `tau1 = -K e` on the wrapped error from the top.
    #[inline(always)]
    pub fn torque(&self, x: &States<L>) -> L {
        let [e1, e2, e3, e4] = error_from_top(x);
        -(self.k1 * e1 + self.k2 * e2 + self.k3 * e3 + self.k4 * e4)
    }
}

/// `clamp(tau, -limit, limit)` per lane, as `f64::clamp` (a NaN stays NaN).
#[inline(always)]
pub fn saturate<L: Lane>(tau: L, limit: L) -> L {
    let low = L::select(tau.lt(-limit), -limit, tau);
    L::select(low.gt(limit), limit, low)
}

/// A law as the closed loop's step runs it, over lanes `L`.
pub trait Law<L: Lane> {
    /// The torque each lane's law asks for at time `t`, state `x` (whose
    /// `[sin q1, cos q1, sin q2, cos q2]` are `trig` and terms in the law's model
    /// `terms`), before the saturation; and the denominator of (5.33) where the energy
    /// law drives the lane (infinite elsewhere).
    fn torque(&self, t: L, x: &States<L>, terms: &Terms<L>) -> (L, L);
    /// The lanes whose mode may change at state `x` (a cheap test: the others skip
    /// [`Self::decide`]).
    fn may_change(&self, _x: &States<L>) -> L::Mask {
        L::splat(0.0).eq(L::splat(0.0))
    }
    /// Lane `i`'s supervisor on state `x` at time `t`: true when its mode changed.
    fn decide(&mut self, i: usize, t: f64, x: &State) -> bool;
    /// Lane `i`'s mode.
    fn mode(&self, i: usize) -> Mode;
}

/// Any controller as the law of one lane: its own scalar code.
pub struct Single<'a, C>(pub &'a mut C);

impl<C: Controller> Law<f64> for Single<'_, C> {
    #[inline(always)]
    fn torque(&self, t: f64, x: &States<f64>, terms: &Terms<f64>) -> (f64, f64) {
        let (tau, d) = self.0.torque_and_denominator(t, &State::from(*x), terms);
        (tau, d.unwrap_or(f64::INFINITY))
    }
    #[inline(always)]
    fn decide(&mut self, _i: usize, t: f64, x: &State) -> bool {
        self.0.after_step(t, x)
    }
    #[inline(always)]
    fn mode(&self, _i: usize) -> Mode {
        self.0.mode()
    }
}

/// How a group of lanes computes its swing-up torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SwingKind {
    /// The energy law (5.33) in every lane.
    Energy,
    /// Spong's PFL in every lane.
    Pfl,
    /// No swing-up torque.
    None,
    /// Each lane's own scalar law (Energy PFL, a trajectory's, or a group of mixed
    /// laws).
    Own,
}

impl SwingKind {
    fn of(swing: &SwingUp) -> SwingKind {
        match swing {
            SwingUp::Energy => SwingKind::Energy,
            SwingUp::Pfl(_) => SwingKind::Pfl,
            SwingUp::None => SwingKind::None,
            SwingUp::PflEnergy(_) | SwingUp::Trajectory(_) => SwingKind::Own,
        }
    }
}

/// The supervisors of a group of lanes (see [`Supervisor`]), their laws in lanes.
pub struct SupervisorLaw<L: Lane> {
    /// Each lane's supervisor: its mode and rule, and its law for [`SwingKind::Own`].
    pub supervisors: Vec<Supervisor>,
    kind: SwingKind,
    energy: EnergyLaw<L>,
    pfl: PflLaw<L>,
    balancer: BalancerLaw<L>,
    /// The lanes the balancer drives (else the swing-up law), and how many.
    balance: Vec<bool>,
    balancing: usize,
    /// 1 in the lanes the balancer drives, else 0 (the mask of `balance` in lanes).
    balance_lanes: L,
    /// The switching box's speed bounds: a swinging lane beyond either cannot switch.
    box_dq1: L,
    box_dq2: L,
}

impl<L: Lane> SupervisorLaw<L> {
    /// The group of `supervisors`, one per lane (None unless there are [`Lane::WIDTH`]).
    pub fn new(supervisors: Vec<Supervisor>) -> Option<Self> {
        let first = supervisors.first()?.clone();
        if supervisors.len() != L::WIDTH {
            return None;
        }
        let k = SwingKind::of(&first.swing);
        let kind = if supervisors.iter().all(|s| SwingKind::of(&s.swing) == k) {
            k
        } else {
            SwingKind::Own
        };
        let mut law = SupervisorLaw {
            supervisors: supervisors.clone(),
            kind,
            energy: EnergyLaw::splat(&EnergyLaw::of(&first.energy)),
            pfl: PflLaw::splat(&PflLaw {
                kp: 0.0,
                kd: 0.0,
                q1_target: 0.0,
                t2: 1.0,
            }),
            balancer: BalancerLaw::splat(&BalancerLaw {
                k1: 0.0,
                k2: 0.0,
                k3: 0.0,
                k4: 0.0,
            }),
            balance: vec![false; L::WIDTH],
            balancing: 0,
            balance_lanes: L::splat(0.0),
            box_dq1: L::splat(0.0),
            box_dq2: L::splat(0.0),
        };
        for (i, s) in supervisors.into_iter().enumerate() {
            law.put(i, s);
        }
        Some(law)
    }

    /// Lane `i` given supervisor `s` (its law must be of the group's kind, or the
    /// group's kind [`SwingKind::Own`]).
    pub fn put(&mut self, i: usize, s: Supervisor) {
        self.energy.put(i, &EnergyLaw::of(&s.energy));
        if let SwingUp::Pfl(p) = &s.swing {
            self.pfl.put(i, &PflLaw::of(p));
        }
        let none = LinearBalancer { k: [0.0; 4] };
        self.balancer
            .put(i, &BalancerLaw::of(s.balancer.as_ref().unwrap_or(&none)));
        self.box_dq1.set_lane(i, s.rule.bounds[1]);
        self.box_dq2.set_lane(i, s.rule.bounds[3]);
        self.supervisors[i] = s;
        self.set_balance(i);
    }

    /// Whether lane `i` can take supervisor `s` without leaving the group's kind.
    pub fn fits(&self, s: &Supervisor) -> bool {
        self.kind == SwingKind::Own || SwingKind::of(&s.swing) == self.kind
    }

    fn set_balance(&mut self, i: usize) {
        let s = &self.supervisors[i];
        let balance = s.mode() == Mode::Balance && s.balancer.is_some();
        if self.balance[i] != balance {
            self.balance[i] = balance;
            self.balance_lanes.set_lane(i, f64::from(u8::from(balance)));
            self.balancing = if balance {
                self.balancing + 1
            } else {
                self.balancing - 1
            };
        }
    }
}

impl<L: Lane> Law<L> for SupervisorLaw<L> {
    #[inline(always)]
    fn torque(&self, t: L, x: &States<L>, terms: &Terms<L>) -> (L, L) {
        let infinite = L::splat(f64::INFINITY);
        let (mut swing, mut den) = (L::splat(0.0), infinite);
        // The swing-up law only where some lane swings: most groups swing or balance
        // throughout. Only the energy law has a denominator.
        if self.balancing < L::WIDTH {
            match self.kind {
                SwingKind::Energy => (swing, den) = self.energy.torque_and_denominator(x, terms),
                SwingKind::Pfl => swing = self.pfl.torque(x, terms),
                SwingKind::None => {}
                SwingKind::Own => {
                    for i in 0..L::WIDTH {
                        if !self.balance[i] {
                            let s = &self.supervisors[i];
                            let (tau, d) = s.torque_and_denominator(t.lane(i), &x.state(i), &terms.get(i));
                            swing.set_lane(i, tau);
                            den.set_lane(i, d.unwrap_or(f64::INFINITY));
                        }
                    }
                }
            }
        }
        if self.balancing == 0 {
            return (swing, den);
        }
        let balancer = self.balancer.torque(x);
        if self.balancing == L::WIDTH {
            return (balancer, infinite);
        }
        let balance = self.balance_lanes.eq(L::splat(1.0));
        (L::select(balance, balancer, swing), L::select(balance, infinite, den))
    }

    #[inline(always)]
    fn may_change(&self, x: &States<L>) -> L::Mask {
        // A swinging lane whose speeds lie outside the box cannot be admitted
        // (`SwitchRule::inside_box` looks at them first); Energy PFL decides its mode on
        // its own catch at every step, and a balancing lane may be lost.
        let inside = x.dq1.abs().le(self.box_dq1) & x.dq2.abs().le(self.box_dq2);
        if self.kind == SwingKind::Own || self.balancing > 0 {
            return inside | !inside;
        }
        inside
    }

    #[inline(always)]
    fn decide(&mut self, i: usize, t: f64, x: &State) -> bool {
        let changed = self.supervisors[i].after_step(t, x);
        if changed {
            self.set_balance(i);
        }
        changed
    }

    fn mode(&self, i: usize) -> Mode {
        self.supervisors[i].mode()
    }
}
