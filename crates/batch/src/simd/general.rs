//! The general path in lanes: a group of cells on the real plant's RK4
//! (`Simulation::step_general`) in lockstep. The stages run element by element over
//! `[f64; N]` with the scalar step's IEEE operations in its order (no fusing where it
//! writes none), the C library's `sin_cos` and `atan` per lane; what is stateful or rare
//! runs the scalar code itself on each lane's own [`Simulation`]: the control instants
//! (sensors, supervisor, law, motor), the law at every stage under continuous control,
//! and the supervisor after each step. So every lane is bit-identical to the scalar step.

use super::CellRun;
use super::ops::{L, Thetas, Trig, X, any, is_sound, lanes};
use pendubot_core::model::State;
use pendubot_core::sim::{Pulse, Simulation, pulse_torques};

/// A stage's derivative `(dq1, ddq1, dq2, ddq2)` and the motor's torque there, as the
/// scalar step's `GeneralDerivative` (the energy balance's terms are not needed).
struct K<const N: usize> {
    dq1: L<N>,
    ddq1: L<N>,
    dq2: L<N>,
    ddq2: L<N>,
    tau: L<N>,
}

/// A group of cells on the general path in lockstep.
pub(super) struct GeneralLanes<const N: usize> {
    /// Each lane's own simulation: its controller, instruments, held torque, switch
    /// record and (under sampled control) smallest denominator. Its state and time are
    /// not kept up: the lanes carry them.
    sims: [Simulation; N],
    /// Control every this many steps (None: the law at every stage).
    period: Option<u64>,
    // The plant: thetas and g, viscous and Coulomb friction, the steepness of the latter.
    thetas: Thetas<N>,
    b1: L<N>,
    b2: L<N>,
    cf1: L<N>,
    cf2: L<N>,
    steepness: L<N>,
    /// Some lane has Coulomb friction at the shoulder, the elbow (else no `atan`).
    coulomb: [bool; 2],
    /// The rotor's additions to D11 and D12, and D22 (theta2 plus the rotor's).
    a11: L<N>,
    a12: L<N>,
    d22: L<N>,
    /// Every lane has the first lane's pulses: their torques are computed once.
    shared_pulses: bool,
    /// Per pulse of the first lane, times `(a, b)` at and outside which its torque is
    /// surely 0 (see [`reach`]).
    reach: Vec<(f64, f64)>,
    x: X<N>,
    /// The torque held since the last control instant.
    held: L<N>,
    peak_tau: L<N>,
    /// Not diverged.
    running: [bool; N],
    /// The runs of the lanes that diverged.
    diverged: [Option<CellRun>; N],
    /// `sin_cos` of the parked state's angles.
    rest_trig: [f64; 4],
}

impl<const N: usize> GeneralLanes<N> {
    /// The group of `sims`, which are on the general path, unstepped, with one period.
    pub(super) fn new(sims: [Simulation; N]) -> Self {
        let per = |f: &dyn Fn(&Simulation) -> f64| -> L<N> { lanes(|i| f(&sims[i])) };
        let added = |j: usize| per(&|s| s.model.rotor.added_inertia()[j]);
        let x = X {
            q1: per(&|s| s.state().q1),
            dq1: per(&|s| s.state().dq1),
            q2: per(&|s| s.state().q2),
            dq2: per(&|s| s.state().dq2),
        };
        let a22 = added(2);
        let (cf1, cf2) = (per(&|s| s.model.coulomb[0]), per(&|s| s.model.coulomb[1]));
        let rest = State::HANGING;
        let ((rs1, rc1), (rs2, rc2)) = (rest.q1.sin_cos(), rest.q2.sin_cos());
        Self {
            period: sims[0].control_period(),
            thetas: Thetas::new(|i| sims[i].model.params),
            b1: per(&|s| s.model.friction[0]),
            b2: per(&|s| s.model.friction[1]),
            coulomb: [cf1.iter().any(|c| *c != 0.0), cf2.iter().any(|c| *c != 0.0)],
            cf1,
            cf2,
            steepness: per(&|s| s.model.coulomb_steepness),
            a11: added(0),
            a12: added(1),
            // `params.theta[1] + a22`, as `Model::mass_matrix`.
            d22: lanes(|i| sims[i].model.params.theta[1] + a22[i]),
            shared_pulses: sims.iter().all(|s| s.hardware().pulses == sims[0].hardware().pulses),
            reach: sims[0].hardware().pulses.iter().map(reach).collect(),
            x,
            held: per(&|s| s.held_torque()),
            peak_tau: per(&|s| s.peak_tau()),
            running: [true; N],
            diverged: [None; N],
            rest_trig: [rs1, rc1, rs2, rc2],
            sims,
        }
    }

    /// The lane's run as it stands after `steps` steps.
    fn run_of(&self, i: usize, state: State, steps: u64, diverged: bool) -> CellRun {
        // The simulation keeps the switch, the mode and the smallest denominator; the
        // lanes the state, the step count and the peak torque.
        CellRun {
            state,
            steps,
            diverged,
            peak_tau: self.peak_tau[i],
            ..CellRun::of(&self.sims[i])
        }
    }

    /// The runs at the end of `steps` steps.
    pub(super) fn finish(&self, steps: u64) -> [CellRun; N] {
        std::array::from_fn(|i| self.diverged[i].unwrap_or_else(|| self.run_of(i, self.x.state(i), steps, false)))
    }

    #[inline(always)]
    pub(super) fn run(&mut self, steps: u64, dt: f64) {
        for step in 0..steps {
            self.step(step, dt);
        }
    }

    /// One RK4 step of every lane, step number `step` (from 0): `step_general`.
    #[inline(always)]
    fn step(&mut self, step: u64, dt: f64) {
        // t = steps * dt, as the scalar step keeps it.
        let t = step as f64 * dt;
        let x = self.x;
        let trig_x = self.trig(&x);
        if let Some(period) = self.period
            && step.is_multiple_of(period)
        {
            self.control_instants(step / period, period, t, &trig_x);
        }
        let held = self.period.map(|_| self.held);
        let held = held.as_ref();
        let k1 = self.derivative_with(t, &x, held, &trig_x);
        let y2 = shift(&x, &k1, 0.5 * dt);
        let k2 = self.derivative(t + 0.5 * dt, &y2, held);
        let y3 = shift(&x, &k2, 0.5 * dt);
        let k3 = self.derivative(t + 0.5 * dt, &y3, held);
        let y4 = shift(&x, &k3, dt);
        let k4 = self.derivative(t + dt, &y4, held);
        self.peak_tau = lanes(|i| self.peak_tau[i].max(k1.tau[i].abs()));
        let w = dt / 6.0;
        let next = X {
            q1: advance(&x.q1, w, &k1.dq1, &k2.dq1, &k3.dq1, &k4.dq1),
            dq1: advance(&x.dq1, w, &k1.ddq1, &k2.ddq1, &k3.ddq1, &k4.ddq1),
            q2: advance(&x.q2, w, &k1.dq2, &k2.dq2, &k3.dq2, &k4.dq2),
            dq2: advance(&x.dq2, w, &k1.ddq2, &k2.ddq2, &k3.ddq2, &k4.ddq2),
        };
        self.x = next;
        // Divergence (`Simulation::check_divergence`): a non-finite state or a runaway.
        if any::<N>(|i| !is_sound(&next, i)) {
            self.diverge(&x, step + 1);
        }
        let t_next = (step + 1) as f64 * dt;
        for i in 0..N {
            if self.running[i] {
                let next = self.x.state(i);
                // The event is the app's; the switch is recorded in the simulation.
                let _event = self.sims[i].after_general_step(t_next, next);
            }
        }
    }

    /// The `k`-th control instant of every running lane, at time `t`: the scalar code
    /// (given the sines of the lanes' states, `trig_x`).
    #[inline(always)]
    fn control_instants(&mut self, k: u64, period: u64, t: f64, trig_x: &Trig<N>) {
        for i in 0..N {
            if self.running[i] {
                let x = self.x.state(i);
                let sim = &mut self.sims[i];
                // As above: a switch on the measurement is recorded in the simulation.
                let _event = sim.control_instant(k, period, t, x, Some(trig_x.of(i)));
                self.held[i] = sim.held_torque();
            }
        }
    }

    /// The derivative at stage state `y`, time `t`, under the held torques or (None)
    /// the law: `general_derivative`.
    #[inline(always)]
    fn derivative(&mut self, t: f64, y: &X<N>, held: Option<&L<N>>) -> K<N> {
        let trig = self.trig(y);
        self.derivative_with(t, y, held, &trig)
    }

    /// `sin_cos` of the angles of `y`, lane by lane (a parked lane's is its rest's: it
    /// is not observed).
    #[inline(always)]
    fn trig(&self, y: &X<N>) -> Trig<N> {
        let mut tr = Trig {
            s1: [0.0; N],
            c1: [0.0; N],
            s2: [0.0; N],
            c2: [0.0; N],
        };
        for i in 0..N {
            [tr.s1[i], tr.c1[i], tr.s2[i], tr.c2[i]] = if self.running[i] {
                let ((a, b), (c, d)) = (y.q1[i].sin_cos(), y.q2[i].sin_cos());
                [a, b, c, d]
            } else {
                self.rest_trig
            };
        }
        tr
    }

    /// [`Self::derivative`] given the sines of `y`.
    #[inline(always)]
    fn derivative_with(&mut self, t: f64, y: &X<N>, held: Option<&L<N>>, trig: &Trig<N>) -> K<N> {
        let tau = match held {
            Some(held) => *held,
            None => {
                let mut tau = [0.0; N];
                for (i, tau) in tau.iter_mut().enumerate() {
                    if self.running[i] {
                        let yi = y.state(i);
                        *tau = self.sims[i].continuous_control(t, &yi, trig.of(i));
                    }
                }
                tau
            }
        };
        let (p1, p2) = self.pulses(t);
        // `Params::terms_with_trig`, the parts the general path uses.
        let (d11, d12, bias1, bias2) = self.thetas.inertia_and_bias(y, trig);
        // `Model::friction_torques`: viscous plus Coulomb, `atan` only where it is on.
        let f1 = self.friction(&self.b1, &self.cf1, &y.dq1, self.coulomb[0]);
        let f2 = self.friction(&self.b2, &self.cf2, &y.dq2, self.coulomb[1]);
        // `Model::mass_matrix` and `accelerations_with_friction`, torques (tau + p1, p2).
        let m11: L<N> = lanes(|i| d11[i] + self.a11[i]);
        let m12: L<N> = lanes(|i| d12[i] + self.a12[i]);
        let d22 = &self.d22;
        let det: L<N> = lanes(|i| m11[i] * d22[i] - m12[i] * m12[i]);
        let u1: L<N> = lanes(|i| (tau[i] + p1[i]) + bias1[i] - f1[i]);
        let u2: L<N> = lanes(|i| p2[i] + bias2[i] - f2[i]);
        let inv: L<N> = lanes(|i| 1.0 / det[i]);
        K {
            dq1: y.dq1,
            ddq1: lanes(|i| (d22[i] * u1[i] - m12[i] * u2[i]) * inv[i]),
            dq2: y.dq2,
            ddq2: lanes(|i| (m11[i] * u2[i] - m12[i] * u1[i]) * inv[i]),
            tau,
        }
    }

    /// `b dq + cf atan(k dq)` per lane, the Coulomb part 0 where `cf` is (no `atan`).
    #[inline(always)]
    fn friction(&self, b: &L<N>, cf: &L<N>, dq: &L<N>, coulomb: bool) -> L<N> {
        let mut c = [0.0; N];
        if coulomb {
            for i in 0..N {
                if cf[i] != 0.0 {
                    c[i] = cf[i] * (self.steepness[i] * dq[i]).atan();
                }
            }
        }
        lanes(|i| b[i] * dq[i] + c[i])
    }

    /// The pulses' torques on (shoulder, elbow) at `t`, per lane.
    #[inline(always)]
    fn pulses(&self, t: f64) -> (L<N>, L<N>) {
        if self.shared_pulses {
            // Far from every pulse the sum is 0 + 0 + ..., exactly 0 (no division).
            if self.reach.iter().all(|&(a, b)| t <= a || t >= b) {
                return ([0.0; N], [0.0; N]);
            }
            let [p1, p2] = pulse_torques(&self.sims[0].hardware().pulses, t);
            ([p1; N], [p2; N])
        } else {
            let p: [[f64; 2]; N] = std::array::from_fn(|i| pulse_torques(&self.sims[i].hardware().pulses, t));
            (lanes(|i| p[i][0]), lanes(|i| p[i][1]))
        }
    }

    /// Records the lanes whose new state diverged, with the state before the step, and
    /// parks them hanging at rest under no torque, unobserved until the group ends.
    #[cold]
    fn diverge(&mut self, before: &X<N>, steps: u64) {
        for i in 0..N {
            if is_sound(&self.x, i) {
                continue;
            }
            if self.diverged[i].is_none() {
                let state = before.state(i);
                self.diverged[i] = Some(self.run_of(i, state, steps, true));
            }
            let rest = State::HANGING;
            (self.x.q1[i], self.x.dq1[i], self.x.q2[i], self.x.dq2[i]) = (rest.q1, rest.dq1, rest.q2, rest.dq2);
            self.running[i] = false;
            self.held[i] = 0.0;
        }
    }
}

/// Times `(a, b)` at and beyond which `pulse.torque(t)` is surely 0: there
/// `fl(t - centre)` is beyond 16 widths (rounding is monotone, and `a`, `b` are checked
/// so), so `s = fl(fl(t - centre) / width)` is beyond 16 > `Pulse::REACH` (8) in size.
/// A pulse whose check fails (a width that is not a positive number) is never skipped.
fn reach(p: &Pulse) -> (f64, f64) {
    let (c, w) = (p.t, p.width);
    let (a, b) = (c - 32.0 * w, c + 32.0 * w);
    if w > 0.0 && (a - c) < -16.0 * w && (b - c) > 16.0 * w {
        (a, b)
    } else {
        (f64::NEG_INFINITY, f64::INFINITY)
    }
}

/// A stage state `x + h k`.
#[inline(always)]
fn shift<const N: usize>(x: &X<N>, k: &K<N>, h: f64) -> X<N> {
    X {
        q1: lanes(|i| x.q1[i] + h * k.dq1[i]),
        dq1: lanes(|i| x.dq1[i] + h * k.ddq1[i]),
        q2: lanes(|i| x.q2[i] + h * k.dq2[i]),
        dq2: lanes(|i| x.dq2[i] + h * k.ddq2[i]),
    }
}

/// `x + w (k1 + 2 (k2 + k3) + k4)`, summed as `step_general` sums it (no fusing).
#[inline(always)]
fn advance<const N: usize>(x: &L<N>, w: f64, k1: &L<N>, k2: &L<N>, k3: &L<N>, k4: &L<N>) -> L<N> {
    lanes(|i| x[i] + w * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_core::sim::Joint;

    #[test]
    fn a_pulse_is_zero_at_and_beyond_its_reach_and_not_within() {
        for (t, width) in [
            (2.0, 0.05),
            (3.0, 0.02),
            (0.1, 1e-3),
            (1e3, 1e-9),
            (7.3, 2.5),
            (0.0, 1e-300),
        ] {
            let p = Pulse {
                joint: Joint::Elbow,
                t,
                width,
                amplitude: 1.0,
            };
            let (a, b) = reach(&p);
            assert!(a.is_finite() && b.is_finite() && a < t && t < b, "{p:?}: {a} {b}");
            let before = |x: f64| f64::from_bits(x.to_bits() - 1);
            for s in [a, a - width, a - 1.0, b, b + width, b + 1.0] {
                assert_eq!(p.torque(s).to_bits(), 0.0f64.to_bits(), "{p:?} at {s}");
            }
            // Just inside the reach it need not be zero, and near the centre it is not.
            assert!(p.torque(before(b)) >= 0.0 && p.torque(t + 7.0 * width) > 0.0, "{p:?}");
        }
        // No width to go by: never skipped.
        for width in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::MAX] {
            let p = Pulse {
                joint: Joint::Shoulder,
                t: 1.0,
                width,
                amplitude: 1.0,
            };
            assert_eq!(reach(&p), (f64::NEG_INFINITY, f64::INFINITY), "{width}");
        }
    }
}
