//! The lanes themselves: one group of cells stepped in lockstep, each operation
//! element by element over `[f64; N]` (see the module above for why and how).

use std::f64::consts::FRAC_PI_2;

use super::CellRun;
use super::ops::{L, Thetas, Trig, X, any, exact_trig, is_sound, lanes, rotate};
use pendubot_core::control::{Controller, Mode, PflSwingUp, Supervisor, SwingUp};
use pendubot_core::model::{Params, State, wrap_angle};
use pendubot_core::sim::{EXACT_TRIG_EVERY, Simulation};

/// What a stage needs of [`pendubot_core::model::Terms`], per lane.
struct T<const N: usize> {
    delta: L<N>,
    inv_delta: L<N>,
    d11: L<N>,
    d12: L<N>,
    bias2: L<N>,
    bias1: L<N>,
    f: L<N>,
    potential: L<N>,
}

/// A stage's derivative, as the scalar step's `Derivative`: the accelerations kept as
/// `free + gain tau`.
struct D<const N: usize> {
    dq1: L<N>,
    dq2: L<N>,
    free1: L<N>,
    free2: L<N>,
    gain1: L<N>,
    gain2: L<N>,
    tau: L<N>,
}

impl<const N: usize> D<N> {
    #[inline(always)]
    fn ddq1(&self) -> L<N> {
        lanes(|i| self.gain1[i].mul_add(self.tau[i], self.free1[i]))
    }
    #[inline(always)]
    fn ddq2(&self) -> L<N> {
        lanes(|i| self.gain2[i].mul_add(self.tau[i], self.free2[i]))
    }
    /// `dq + h ddq`, the torque entering through one multiply-add.
    #[inline(always)]
    fn speeds_after(&self, dq1: &L<N>, dq2: &L<N>, h: f64) -> (L<N>, L<N>) {
        (
            lanes(|i| (h * self.gain1[i]).mul_add(self.tau[i], h.mul_add(self.free1[i], dq1[i]))),
            lanes(|i| (h * self.gain2[i]).mul_add(self.tau[i], h.mul_add(self.free2[i], dq2[i]))),
        )
    }
}

/// A stage state `x + h k`, its trig values from the step's own by rotation.
#[inline(always)]
fn stage<const N: usize>(x: &X<N>, trig0: &Trig<N>, k: &D<N>, h: f64) -> (X<N>, Trig<N>) {
    let d1: L<N> = lanes(|i| h * k.dq1[i]);
    let d2: L<N> = lanes(|i| h * k.dq2[i]);
    let (s1, c1) = rotate(&trig0.s1, &trig0.c1, &d1);
    let (s2, c2) = rotate(&trig0.s2, &trig0.c2, &d2);
    let (dq1, dq2) = k.speeds_after(&x.dq1, &x.dq2, h);
    let y = X {
        q1: lanes(|i| x.q1[i] + d1[i]),
        dq1,
        q2: lanes(|i| x.q2[i] + d2[i]),
        dq2,
    };
    (y, Trig { s1, c1, s2, c2 })
}

/// Below this size an angle needs no wrapping into (-pi, pi] (see `Lanes::wrapped`).
const UNWRAPPED: f64 = 3.0;

/// A group of cells in lockstep: per lane the plant, the laws, the state and what the
/// outcome records.
pub(super) struct Lanes<const N: usize> {
    // The plant in the book's form: its thetas and g, viscous friction.
    thetas: Thetas<N>,
    b1: L<N>,
    b2: L<N>,
    // The energy law (5.33), its E_top, and `kD theta2`.
    kp: L<N>,
    kd: L<N>,
    ke: L<N>,
    e_top: L<N>,
    kd_t2: L<N>,
    /// The group's swing-up law (one for every lane, see `run_group`): the energy law,
    /// Spong's PFL with its gains and target, the DFKI platform's Energy PFL, or none.
    swing_law: SwingKind,
    /// The plant's parameters, for the terms Energy PFL takes per lane.
    params: [Params; N],
    pfl_kp: L<N>,
    pfl_kd: L<N>,
    pfl_target: L<N>,
    /// The balancer's gain (zero without one).
    k: [L<N>; 4],
    /// The torque limit (infinite without one: clamping to it changes nothing), and
    /// whether any lane has one.
    limit: L<N>,
    limited: bool,
    /// The switching box's speed bounds: a state beyond either is not admitted.
    box_dq1: L<N>,
    box_dq2: L<N>,
    /// The balancer drives the lane (else the energy law), and in how many lanes.
    balance: [bool; N],
    balancing: usize,
    /// The lane has a balancer, and a rule for losing the arm.
    has_balancer: [bool; N],
    lost_rule: [bool; N],
    /// Not diverged.
    running: [bool; N],
    x: X<N>,
    trig: Trig<N>,
    held_tau: L<N>,
    peak_tau: L<N>,
    min_denominator: L<N>,
    /// The supervisors decide the switches, lane by lane, exactly as in the scalar step.
    supervisors: [Supervisor; N],
    switch_time: [Option<f64>; N],
    /// The runs of the lanes that diverged (the others are still running).
    diverged: [Option<CellRun>; N],
}

impl<const N: usize> Lanes<N> {
    pub(super) fn new(sims: &[Simulation; N]) -> Self {
        let per = |f: &dyn Fn(&Simulation) -> f64| -> L<N> { lanes(|i| f(&sims[i])) };
        let gain = |j: usize| per(&|s| s.controller.balancer.map_or(0.0, |b| b.k[j]));
        let x = X {
            q1: per(&|s| s.state().q1),
            dq1: per(&|s| s.state().dq1),
            q2: per(&|s| s.state().q2),
            dq2: per(&|s| s.state().dq2),
        };
        let balance: [bool; N] = std::array::from_fn(|i| in_balance(&sims[i].controller));
        let pfl = |f: &dyn Fn(&PflSwingUp) -> f64| {
            per(&|s| match &s.controller.swing {
                SwingUp::Pfl(p) => f(p),
                _ => 0.0,
            })
        };
        Lanes {
            swing_law: SwingKind::of(&sims[0].controller.swing),
            params: std::array::from_fn(|i| sims[i].model.params),
            pfl_kp: pfl(&|p| p.kp),
            pfl_kd: pfl(&|p| p.kd),
            pfl_target: pfl(&|p| p.q1_target),
            thetas: Thetas::new(|i| sims[i].model.params),
            kd_t2: per(&|s| s.controller.energy.gains.kd * s.model.params.theta[1]),
            b1: per(&|s| s.model.friction[0]),
            b2: per(&|s| s.model.friction[1]),
            kp: per(&|s| s.controller.energy.gains.kp),
            kd: per(&|s| s.controller.energy.gains.kd),
            ke: per(&|s| s.controller.energy.gains.ke),
            e_top: per(&|s| s.controller.energy.params.energy_top()),
            k: [gain(0), gain(1), gain(2), gain(3)],
            limit: per(&|s| s.config.torque_limit.unwrap_or(f64::INFINITY)),
            limited: sims.iter().any(|s| s.config.torque_limit.is_some()),
            box_dq1: per(&|s| s.controller.rule.bounds[1]),
            box_dq2: per(&|s| s.controller.rule.bounds[3]),
            balance,
            balancing: balance.iter().filter(|b| **b).count(),
            has_balancer: std::array::from_fn(|i| sims[i].controller.balancer.is_some()),
            lost_rule: std::array::from_fn(|i| sims[i].controller.rule.lost.is_some()),
            running: [true; N],
            x,
            trig: exact_trig(&x),
            held_tau: [0.0; N],
            peak_tau: per(&|s| s.peak_tau()),
            min_denominator: per(&|s| s.min_denominator()),
            supervisors: std::array::from_fn(|i| sims[i].controller.clone()),
            switch_time: std::array::from_fn(|i| sims[i].switched().map(|(t, _)| t)),
            diverged: [None; N],
        }
    }

    /// The runs at the end of `steps` steps.
    pub(super) fn finish(&self, steps: u64) -> [CellRun; N] {
        std::array::from_fn(|i| self.diverged[i].unwrap_or_else(|| self.run_of(i, self.x.state(i), steps, false)))
    }

    /// Lane `i`'s run as it stands after `steps` steps, at `state`.
    fn run_of(&self, i: usize, state: State, steps: u64, diverged: bool) -> CellRun {
        CellRun {
            state,
            steps,
            switch_time: self.switch_time[i],
            mode: self.supervisors[i].mode(),
            diverged,
            peak_tau: self.peak_tau[i],
            min_denominator: self.min_denominator[i],
        }
    }

    /// Runs `steps` steps, the step compiled once for each law so that the law is
    /// chosen here, not at every stage.
    #[inline(always)]
    pub(super) fn run(&mut self, steps: u64, dt: f64, hold: Option<u32>) {
        match self.swing_law {
            SwingKind::Energy => self.run_law::<ENERGY>(steps, dt, hold),
            SwingKind::Pfl => self.run_law::<PFL>(steps, dt, hold),
            SwingKind::PflEnergy => self.run_law::<PFL_ENERGY>(steps, dt, hold),
            SwingKind::None => self.run_law::<NONE>(steps, dt, hold),
        }
    }

    #[inline(always)]
    fn run_law<const LAW: u8>(&mut self, steps: u64, dt: f64, hold: Option<u32>) {
        for step in 0..steps {
            self.step::<LAW>(step, dt, hold);
        }
    }

    /// The terms of `x` given its trig values, as `Params::terms_with_trig`.
    #[inline(always)]
    fn terms(&self, x: &X<N>, tr: &Trig<N>) -> T<N> {
        let th = &self.thetas;
        let (t2, t4_g, t5_g) = (&th.t2, &th.t4_g, &th.t5_g);
        let s12: L<N> = lanes(|i| tr.s1[i].mul_add(tr.c2[i], tr.c1[i] * tr.s2[i]));
        let delta = th.delta(tr);
        let (d11, d12, bias1, bias2) = th.inertia_and_bias(x, tr);
        let f = lanes(|i| t2[i].mul_add(bias1[i], -(d12[i] * bias2[i])));
        let potential = lanes(|i| t4_g[i].mul_add(tr.s1[i], t5_g[i] * s12[i]));
        T {
            inv_delta: lanes(|i| 1.0 / delta[i]),
            delta,
            d11,
            d12,
            bias1,
            bias2,
            f,
            potential,
        }
    }

    /// The saturated torque of the lane's law `LAW` at time `t` and state `x` (trig
    /// values `tr`, terms `tm`), and the energy law's denominator (which counts only in
    /// the lanes it drives), as `Supervisor::torque_and_denominator`.
    #[inline(always)]
    fn control<const LAW: u8>(&self, t: f64, x: &X<N>, tr: &Trig<N>, tm: &T<N>) -> (L<N>, L<N>) {
        let (kp, kd, ke, t2) = (&self.kp, &self.kd, &self.ke, &self.thetas.t2);
        // The swing-up law only where some lane swings: most groups swing or balance
        // throughout. Only the energy law has a denominator.
        let (mut den, mut swing) = ([f64::INFINITY; N], [0.0; N]);
        if self.balancing < N {
            match LAW {
                ENERGY => {
                    // EnergySwingUp::denominator and numerator.
                    den = lanes(|i| {
                        let k = tm.delta[i] * ke[i];
                        let constant = k.mul_add(tm.potential[i] - self.e_top[i], self.kd_t2[i]);
                        x.dq1[i].mul_add(
                            (0.5 * k * tm.d11[i]).mul_add(x.dq1[i], (k * tm.d12[i]) * x.dq2[i]),
                            ((0.5 * k * t2[i]) * x.dq2[i]).mul_add(x.dq2[i], constant),
                        )
                    });
                    let num: L<N> =
                        lanes(|i| kd[i].mul_add(tm.f[i], tm.delta[i] * kp[i].mul_add(x.q1[i] - FRAC_PI_2, x.dq1[i])));
                    swing = lanes(|i| -num[i] / den[i]);
                }
                PFL => {
                    // PflSwingUp::torque: ddq1 = v = kp (q1_target - q1) - kd dq1 through (5.17).
                    let (kp, kd, target) = (&self.pfl_kp, &self.pfl_kd, &self.pfl_target);
                    let v: L<N> = lanes(|i| kp[i] * (target[i] - x.q1[i]) - kd[i] * x.dq1[i]);
                    swing = lanes(|i| (tm.delta[i] * v[i] - tm.f[i]) / t2[i]);
                }
                PFL_ENERGY => {
                    // Its law decides on its own catch and kick: the scalar code, lane by
                    // lane, on the terms the scalar step hands it (the plant's).
                    for (i, tau) in swing.iter_mut().enumerate() {
                        if !self.balance[i] {
                            let xi = x.state(i);
                            let terms = self.params[i].terms_with_trig(&xi, [tr.s1[i], tr.c1[i], tr.s2[i], tr.c2[i]]);
                            *tau = self.supervisors[i].torque_and_denominator(t, &xi, &terms).0;
                        }
                    }
                }
                // No swing-up torque.
                _ => {}
            }
        }
        let mut balancer = [0.0; N];
        if self.balancing > 0 {
            // LinearBalancer::torque on the wrapped error from the top.
            let k = &self.k;
            let (e0, e2) = (self.wrapped(lanes(|i| x.q1[i] - FRAC_PI_2)), self.wrapped(x.q2));
            balancer = lanes(|i| -(k[0][i] * e0[i] + k[1][i] * x.dq1[i] + k[2][i] * e2[i] + k[3][i] * x.dq2[i]));
        }
        // Each lane's law: a select only in a group that both swings and balances.
        let tau = if self.balancing == 0 {
            swing
        } else if self.balancing == N {
            balancer
        } else {
            lanes(|i| if self.balance[i] { balancer[i] } else { swing[i] })
        };
        if !self.limited {
            // Clamping to an infinite limit changes no torque, NaN included.
            return (tau, den);
        }
        let tau = lanes(|i| {
            // f64::clamp(tau, -limit, limit), spelled out.
            let tau = if tau[i] < -self.limit[i] {
                -self.limit[i]
            } else {
                tau[i]
            };
            if tau > self.limit[i] { self.limit[i] } else { tau }
        });
        (tau, den)
    }

    /// `wrap_angle` of each lane's angle where the balancer drives it. An angle below
    /// [`UNWRAPPED`] in size is its own wrap, to the bit (`floor((a + pi) / 2 pi)` is
    /// 0, and `a - 0 = a`), so the two divisions are needed only where a balancing
    /// lane's angle is larger (a lane caught after its link 2 turned over); the lanes
    /// that swing get the angle as it is, and their balancer torque is not used.
    #[inline(always)]
    fn wrapped(&self, a: L<N>) -> L<N> {
        if any::<N>(|i| self.running[i] & self.balance[i] & (a[i].abs() >= UNWRAPPED)) {
            lanes(|i| wrap_angle(a[i]))
        } else {
            a
        }
    }

    /// The derivative at `x` with terms `tm` under torque `tau` (`Model::affine_accelerations`).
    #[inline(always)]
    fn derivative_from(&self, x: &X<N>, tm: &T<N>, tau: L<N>) -> D<N> {
        let t2 = &self.thetas.t2;
        let u1: L<N> = lanes(|i| self.b1[i] * x.dq1[i]);
        let u2: L<N> = lanes(|i| self.b2[i] * x.dq2[i]);
        D {
            dq1: x.dq1,
            dq2: x.dq2,
            free1: lanes(|i| (tm.f[i] - t2[i].mul_add(u1[i], -(tm.d12[i] * u2[i]))) * tm.inv_delta[i]),
            free2: lanes(|i| {
                tm.d11[i].mul_add(tm.bias2[i] - u2[i], -(tm.d12[i] * (tm.bias1[i] - u1[i]))) * tm.inv_delta[i]
            }),
            gain1: lanes(|i| t2[i] * tm.inv_delta[i]),
            gain2: lanes(|i| -tm.d12[i] * tm.inv_delta[i]),
            tau,
        }
    }

    /// The derivative at a stage state, and the law's denominator where it ran.
    #[inline(always)]
    fn derivative<const LAW: u8>(&self, t: f64, x: &X<N>, tr: &Trig<N>, held: Option<&L<N>>) -> (D<N>, Option<L<N>>) {
        let tm = self.terms(x, tr);
        match held {
            Some(tau) => (self.derivative_from(x, &tm, *tau), None),
            None => {
                let (tau, den) = self.control::<LAW>(t, x, tr, &tm);
                (self.derivative_from(x, &tm, tau), Some(den))
            }
        }
    }

    /// The smallest denominator so far, where the energy law drives the lane.
    #[inline(always)]
    fn lowest<const LAW: u8>(&mut self, den: Option<L<N>>) {
        // Only the energy law has a denominator, and only where it drives the lane.
        if LAW != ENERGY || self.balancing == N {
            return;
        }
        if let Some(d) = den {
            self.min_denominator = if self.balancing == 0 {
                lanes(|i| {
                    if d[i] < self.min_denominator[i] {
                        d[i]
                    } else {
                        self.min_denominator[i]
                    }
                })
            } else {
                lanes(|i| {
                    let m = self.min_denominator[i];
                    if !self.balance[i] & (d[i] < m) { d[i] } else { m }
                })
            };
        }
    }

    /// One RK4 step of every lane, step number `step` (from 0): `Simulation::step_body`.
    #[inline(always)]
    fn step<const LAW: u8>(&mut self, step: u64, dt: f64, hold: Option<u32>) {
        // t = steps * dt, as the scalar step keeps it.
        let t = step as f64 * dt;
        let x = self.x;
        let trig0 = if step.is_multiple_of(EXACT_TRIG_EVERY) {
            exact_trig(&x)
        } else {
            self.trig
        };
        let terms = self.terms(&x, &trig0);
        let mut d1 = None;
        let held = match hold {
            Some(n) => {
                if step.is_multiple_of(u64::from(n)) {
                    let (tau, den) = self.control::<LAW>(t, &x, &trig0, &terms);
                    self.held_tau = tau;
                    d1 = Some(den);
                }
                Some(self.held_tau)
            }
            None => None,
        };
        let tau0 = match held {
            Some(tau) => tau,
            None => {
                let (tau, den) = self.control::<LAW>(t, &x, &trig0, &terms);
                d1 = Some(den);
                tau
            }
        };
        let k1 = self.derivative_from(&x, &terms, tau0);
        self.peak_tau = lanes(|i| self.peak_tau[i].max(tau0[i].abs()));
        let held = held.as_ref();
        // What the RK4 sum needs of each stage is taken as soon as the stage is known
        // (the same operations in the same order as the scalar step's sums), so that
        // the stages' other values need not live in registers until the end: fewer
        // spills. Plain calls, not closures: a closure too big to inline is compiled
        // apart, without the vector features of the function that runs the lanes.
        let (a1, a2) = (k1.ddq1(), k1.ddq2());
        self.lowest::<LAW>(d1);
        let (y2, trig2) = stage(&x, &trig0, &k1, 0.5 * dt);
        let (k2, d2) = self.derivative::<LAW>(t + 0.5 * dt, &y2, &trig2, held);
        self.lowest::<LAW>(d2);
        let (b1, b2) = (k2.ddq1(), k2.ddq2());
        let (y3, trig3) = stage(&x, &trig0, &k2, 0.5 * dt);
        let (k3, d3) = self.derivative::<LAW>(t + 0.5 * dt, &y3, &trig3, held);
        self.lowest::<LAW>(d3);
        let w = dt / 6.0;
        // The speeds as x + w (k1 + 2 k2 + 2 k3 + free4) + w gain4 tau4; the angles as
        // x + w (k1 + 2 (k2 + k3) + k4).
        let (c1, c2) = (k3.ddq1(), k3.ddq2());
        let s1: L<N> = lanes(|i| w.mul_add(2.0f64.mul_add(b1[i] + c1[i], a1[i]), x.dq1[i]));
        let s2: L<N> = lanes(|i| w.mul_add(2.0f64.mul_add(b2[i] + c2[i], a2[i]), x.dq2[i]));
        let m1: L<N> = lanes(|i| k2.dq1[i] + k3.dq1[i]);
        let m2: L<N> = lanes(|i| k2.dq2[i] + k3.dq2[i]);
        let (y4, trig4) = stage(&x, &trig0, &k3, dt);
        let (k4, d4) = self.derivative::<LAW>(t + dt, &y4, &trig4, held);
        self.lowest::<LAW>(d4);
        let (dq1, dq2) = k4.speeds_after(&s1, &s2, w);
        let v1: L<N> = lanes(|i| 2.0f64.mul_add(m1[i], k1.dq1[i] + k4.dq1[i]));
        let v2: L<N> = lanes(|i| 2.0f64.mul_add(m2[i], k1.dq2[i] + k4.dq2[i]));
        let next = X {
            q1: lanes(|i| w.mul_add(v1[i], x.q1[i])),
            dq1,
            q2: lanes(|i| w.mul_add(v2[i], x.q2[i])),
            dq2,
        };
        let t_next = (step + 1) as f64 * dt;
        let (s1, c1) = rotate(&trig0.s1, &trig0.c1, &lanes(|i| next.q1[i] - x.q1[i]));
        let (s2, c2) = rotate(&trig0.s2, &trig0.c2, &lanes(|i| next.q2[i] - x.q2[i]));
        self.x = next;
        self.trig = Trig { s1, c1, s2, c2 };
        // Divergence (`Simulation::check_divergence`): a non-finite state or a runaway.
        if any::<N>(|i| !is_sound(&next, i)) {
            self.diverge(&x, step + 1);
        }
        self.after_step::<LAW>(t_next);
    }

    /// Records the lanes whose new state diverged, with the state before the step, and
    /// gives them a cheap state to run from: hanging at rest under no torque, it stays
    /// there and needs no `sin_cos` (a fall from the top would swing fast enough for
    /// the stages' rotations to take it).
    #[cold]
    fn diverge(&mut self, before: &X<N>, steps: u64) {
        for i in 0..N {
            if is_sound(&self.x, i) {
                continue;
            }
            if self.diverged[i].is_none() {
                self.diverged[i] = Some(self.run_of(i, before.state(i), steps, true));
            }
            let rest = State::HANGING;
            (self.x.q1[i], self.x.dq1[i], self.x.q2[i], self.x.dq2[i]) = (rest.q1, rest.dq1, rest.q2, rest.dq2);
            (self.trig.s1[i], self.trig.c1[i]) = rest.q1.sin_cos();
            (self.trig.s2[i], self.trig.c2[i]) = rest.q2.sin_cos();
            self.running[i] = false;
            self.set_balance(i, true);
            for k in &mut self.k {
                k[i] = 0.0;
            }
            self.held_tau[i] = 0.0;
        }
    }

    /// The supervisors' switching rule on the new states, lane by lane. A swinging lane
    /// whose speeds lie outside the box cannot be admitted (`SwitchRule::inside_box`
    /// looks at them first), nor can a balancing lane without a lost rule fall back:
    /// those skip the call.
    #[inline(always)]
    fn after_step<const LAW: u8>(&mut self, t: f64) {
        let mut may_change = [false; N];
        for (i, may) in may_change.iter_mut().enumerate() {
            // A running lane's state is finite (no NaN to compare).
            let inside = (self.x.dq1[i].abs() <= self.box_dq1[i]) & (self.x.dq2[i].abs() <= self.box_dq2[i]);
            // Energy PFL decides its mode on its own catch at every step.
            *may = self.running[i]
                & if LAW == PFL_ENERGY {
                    true
                } else if self.balance[i] {
                    self.lost_rule[i]
                } else {
                    self.has_balancer[i] & inside
                };
        }
        if !any::<N>(|i| may_change[i]) {
            return;
        }
        for (i, may) in may_change.into_iter().enumerate() {
            if may {
                let x = self.x.state(i);
                let sup = &mut self.supervisors[i];
                if sup.after_step(t, &x) {
                    if sup.mode() == Mode::Balance {
                        self.switch_time[i].get_or_insert(t);
                    }
                    let balance = in_balance(sup);
                    self.set_balance(i, balance);
                }
            }
        }
    }

    fn set_balance(&mut self, i: usize, balance: bool) {
        if self.balance[i] != balance {
            self.balance[i] = balance;
            self.balancing = if balance {
                self.balancing + 1
            } else {
                self.balancing - 1
            };
        }
    }
}

/// A group's swing-up law, as the lanes run it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub(super) enum SwingKind {
    Energy,
    Pfl,
    PflEnergy,
    None,
}

impl SwingKind {
    pub(super) fn of(swing: &SwingUp) -> SwingKind {
        match swing {
            SwingUp::Energy => SwingKind::Energy,
            SwingUp::Pfl(_) => SwingKind::Pfl,
            SwingUp::PflEnergy(_) => SwingKind::PflEnergy,
            // Never in lanes (`lanes_can_run` refuses it): any kind will do here.
            SwingUp::Trajectory(_) | SwingUp::None => SwingKind::None,
        }
    }
}

// The laws as the step's const parameter (`Lanes::run`), from the enum so the two
// cannot drift apart.
const ENERGY: u8 = SwingKind::Energy as u8;
const PFL: u8 = SwingKind::Pfl as u8;
const PFL_ENERGY: u8 = SwingKind::PflEnergy as u8;
const NONE: u8 = SwingKind::None as u8;

/// The balancer drives the arm (`Supervisor::torque_and_denominator`).
fn in_balance(sup: &Supervisor) -> bool {
    sup.mode() == Mode::Balance && sup.balancer.is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_angle_below_the_bound_is_its_own_wrap() {
        let below = f64::from_bits(UNWRAPPED.to_bits() - 1);
        let mut angles = vec![0.0, -0.0, 1e-300, -1e-300, below, -below, 1.0, -2.5];
        angles.extend(
            (0..2000)
                .map(|k| -UNWRAPPED + 0.003 * k as f64)
                .filter(|a| a.abs() < UNWRAPPED),
        );
        for a in angles {
            assert_eq!(wrap_angle(a).to_bits(), a.to_bits(), "{a}");
        }
        // At the bound and beyond the wrap does change angles (so the bound matters).
        assert_ne!(wrap_angle(3.2), 3.2);
    }
}
