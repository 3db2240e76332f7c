//! The closed loop's RK4 step, written once over a lane type: one run (`f64`) or
//! several side by side (4 or 8 lanes), the same IEEE operations in the same order in
//! every lane, so a lane gives the bits its run gives alone, on every machine (the
//! elementary functions are [`crate::math`]'s, not the C library's).
//!
//! One step: the control instants (sensors, supervisor, law, motor) where the loop is
//! sampled, else the law at every RK stage; the plant's dynamics (5.17)-(5.18) with its
//! friction, rotor and pulses; the energy balance; divergence; the supervisor after the
//! step. `REAL` false compiles out what the book's ideal loop lacks (Coulomb friction,
//! the rotor, pulses, a controller's model apart from the plant, sensors and motor).
//! What is stateful or rare (a sensor's history, the motor, a supervisor's decision)
//! runs lane by lane as plain scalar code.

use super::hardware::{Hardware, Instruments, pulse_torques};
use super::noise::{Channel, gaussians_in};
use super::{Divergence, EXACT_TRIG_EVERY, RUNAWAY_SPEED, StepEvent};
use crate::control::{Law, Mode, saturate};
use crate::lane::{Lane, per_lane};
use crate::model::{Affine, Plant, State, States, Terms, Thetas, rotate};

/// What one lane of a [`ClosedLoop`] keeps apart from its values in the lanes: its
/// hardware and instruments, its step count, its records.
#[derive(Debug, Clone)]
pub struct LaneRun {
    /// The sensors, motor and pulses.
    pub hardware: Hardware,
    pub(crate) instruments: Instruments,
    /// The sensors read the exact state.
    exact: bool,
    /// The torque limit, N m.
    limit: Option<f64>,
    /// When and where the supervisor first handed over to the balancer.
    pub switched: Option<(f64, State)>,
    /// How often the balancer lost the arm and the swing-up took over again.
    pub reswings: u32,
    /// What the last step did.
    pub event: StepEvent,
    /// Why the run stopped, if it diverged.
    pub diverged: Option<Divergence>,
}

/// The closed loops of a group of lanes: per lane the plant, the controller's model,
/// the torque limit, the state and what the run records.
#[derive(Debug, Clone)]
pub struct ClosedLoop<L: Lane> {
    /// The plant.
    pub plant: Plant<L>,
    /// The controller's model, as the terms use it, where some lane's differs from its
    /// plant (None: the plant's in every lane).
    pub control: Option<Thetas<L>>,
    /// The torque limit (infinite: none), and whether any lane has one.
    pub limit: L,
    limited: bool,
    /// Some lane has Coulomb friction at the shoulder, at the elbow.
    coulomb: [bool; 2],
    /// Times at and beyond which every lane's pulses are surely 0 (see [`reach`]; without
    /// pulses `(inf, -inf)`, so that every time lies beyond).
    pulse_reach: (f64, f64),
    /// Every lane has the same pulses (they are then computed over the lanes at once).
    shared_pulses: bool,
    /// The integration step, s.
    pub dt: f64,
    /// Control instants every this many steps (None: the law at every RK stage).
    pub period: Option<u64>,
    /// Steps taken, per lane (exact in f64 below 2^53).
    steps: L,
    /// 1 where the lane runs, 0 where it stopped (diverged, or parked by its owner).
    running: L,
    /// The state.
    pub x: States<L>,
    /// `[sin q1, cos q1, sin q2, cos q2]` of the state, carried from step to step by
    /// rotation and recomputed every [`EXACT_TRIG_EVERY`] steps of the lane.
    trig: [L; 4],
    /// The torque held since the last control instant.
    pub held: L,
    /// What the run tallies.
    pub tally: Tally<L>,
    /// The lanes' own parts (read through [`ClosedLoop::lanes`]: written here only, so
    /// that `shared_pulses` stays true to them).
    pub(crate) lanes: Vec<LaneRun>,
}

per_lane! {
    /// What a closed loop tallies over its run, per lane.
    pub struct Tally {
        /// `integral of dq1 tau dt`, the work the motor did.
        work,
        /// `integral of dq1^2 dt`, which (5.26) says V loses.
        dissipation,
        /// `integral of (dq1 d1 + dq2 d2) dt`, the work of the disturbance pulses.
        disturbance_work,
        /// `integral of dq . friction dt`, the energy friction took out.
        friction_loss,
        /// The largest `|tau1|` applied.
        peak_tau,
        /// The smallest denominator of (5.33) where the energy law ran.
        min_denominator,
    }
}

impl Tally {
    /// Nothing tallied yet (no denominator seen: infinite).
    const START: Tally = Tally {
        work: 0.0,
        dissipation: 0.0,
        disturbance_work: 0.0,
        friction_loss: 0.0,
        peak_tau: 0.0,
        min_denominator: f64::INFINITY,
    };
}

/// The parts of one run, for [`ClosedLoop::new`].
pub struct RunParts {
    /// The plant.
    pub plant: Plant,
    /// The controller's model where it differs from the plant's.
    pub control: Option<Thetas>,
    /// The sensors, motor and pulses.
    pub hardware: Hardware,
    /// The torque limit, N m.
    pub limit: Option<f64>,
    /// The step, s.
    pub dt: f64,
    /// Control instants every this many steps.
    pub period: Option<u64>,
    /// The initial state.
    pub initial: State,
    /// A switch at t = 0, decided on the initial state.
    pub switched: Option<(f64, State)>,
}

impl ClosedLoop<f64> {
    /// One run's closed loop.
    pub fn new(parts: RunParts) -> Self {
        let x = States::from(parts.initial);
        let coulomb = [parts.plant.extras.cf1 != 0.0, parts.plant.extras.cf2 != 0.0];
        ClosedLoop {
            plant: parts.plant,
            control: parts.control,
            limit: parts.limit.unwrap_or(f64::INFINITY),
            limited: parts.limit.is_some(),
            coulomb,
            pulse_reach: reach(&parts.hardware.pulses),
            shared_pulses: true,
            dt: parts.dt,
            period: parts.period,
            steps: 0.0,
            running: 1.0,
            x,
            trig: x.trig(),
            held: 0.0,
            tally: Tally::START,
            lanes: vec![LaneRun {
                exact: parts.hardware.sensor.is_exact(),
                hardware: parts.hardware,
                instruments: Instruments::new(),
                limit: parts.limit,
                switched: parts.switched,
                reswings: 0,
                event: StepEvent::Continue,
                diverged: None,
            }],
        }
    }

    /// Adds a disturbance pulse.
    pub fn add_pulse(&mut self, pulse: super::Pulse) {
        if let Some(lane) = self.lanes.first_mut() {
            lane.hardware.pulses.push(pulse);
            self.pulse_reach = reach(&lane.hardware.pulses);
        }
    }

    /// A new plant, controller's model and hardware for a running loop.
    pub fn set_plant(&mut self, plant: Plant, control: Option<Thetas>, hardware: Hardware, period: Option<u64>) {
        self.coulomb = [plant.extras.cf1 != 0.0, plant.extras.cf2 != 0.0];
        self.plant = plant;
        self.control = control;
        self.pulse_reach = reach(&hardware.pulses);
        self.period = period;
        if let Some(lane) = self.lanes.first_mut() {
            lane.exact = hardware.sensor.is_exact();
            if lane.exact {
                // The controller reads the true state from now on, not the last measurement.
                lane.instruments.measured = None;
            }
            lane.hardware = hardware;
        }
    }
}

impl<L: Lane> ClosedLoop<L> {
    /// The group of `runs`, one per lane (None unless there are [`Lane::WIDTH`], all
    /// with the same step and control period).
    pub fn gather(runs: &[&ClosedLoop<f64>]) -> Option<Self> {
        let first = *runs.first()?;
        if runs.len() != L::WIDTH || runs.iter().any(|r| r.dt != first.dt || r.period != first.period) {
            return None;
        }
        let s = L::splat;
        let mut group = ClosedLoop {
            plant: Plant::splat(&first.plant),
            control: None,
            limit: s(first.limit),
            limited: false,
            coulomb: [false; 2],
            pulse_reach: (f64::INFINITY, f64::NEG_INFINITY),
            shared_pulses: true,
            dt: first.dt,
            period: first.period,
            steps: s(0.0),
            running: s(0.0),
            x: States::splat(&first.x),
            trig: first.trig.map(s),
            held: s(0.0),
            tally: Tally::splat(&first.tally),
            lanes: Vec::with_capacity(L::WIDTH),
        };
        for (i, run) in runs.iter().enumerate() {
            group.lanes.push(run.lanes[0].clone());
            group.put(i, run);
        }
        Some(group)
    }

    /// Lane `i` takes `run` (of this group's step and period): the refill of a lane
    /// whose run has ended.
    pub fn put(&mut self, i: usize, run: &ClosedLoop<f64>) {
        self.plant.put(i, &run.plant);
        match (&mut self.control, &run.control) {
            (Some(c), own) => c.put(i, own.as_ref().unwrap_or(&run.plant.thetas)),
            (None, Some(own)) => {
                // From now on every lane takes its law's terms from its own model (the
                // plant's where they agree: the same bits).
                let mut c = self.plant.thetas;
                c.put(i, own);
                self.control = Some(c);
            }
            (None, None) => {}
        }
        self.limit.set_lane(i, run.limit);
        self.limited |= run.limited;
        self.coulomb = [self.coulomb[0] | run.coulomb[0], self.coulomb[1] | run.coulomb[1]];
        let (a, b) = run.pulse_reach;
        self.pulse_reach = (self.pulse_reach.0.min(a), self.pulse_reach.1.max(b));
        self.steps.set_lane(i, run.steps);
        self.running.set_lane(i, run.running);
        self.x.put(i, &run.x);
        for (t, r) in self.trig.iter_mut().zip(run.trig) {
            t.set_lane(i, r);
        }
        self.held.set_lane(i, run.held);
        self.tally.put(i, &run.tally);
        if let (Some(lane), Some(own)) = (self.lanes.get_mut(i), run.lanes.first()) {
            *lane = own.clone();
        }
        let first = self.lanes.first().map(|lane| &lane.hardware.pulses);
        self.shared_pulses = self.lanes.iter().all(|lane| Some(&lane.hardware.pulses) == first);
    }

    /// The lanes' own parts: hardware, records, divergence.
    pub fn lanes(&self) -> &[LaneRun] {
        &self.lanes
    }

    /// Lane `i`'s steps taken.
    #[inline(always)]
    pub fn steps(&self, i: usize) -> u64 {
        self.steps.lane(i) as u64
    }

    /// Whether lane `i` still runs.
    #[inline(always)]
    pub fn is_running(&self, i: usize) -> bool {
        self.running.lane(i) == 1.0
    }

    /// Stops lane `i` (its state stays as it is, its values unused: a lane whose queue of
    /// runs is empty).
    pub fn stop(&mut self, i: usize) {
        self.running.set_lane(i, 0.0);
    }

    /// The torque of each lane's law at `y` (`terms` of the plant; the law's own model's
    /// where it differs) and its denominator of (5.33).
    #[inline(always)]
    fn law_torque<W: Law<L>>(&self, law: &W, t: L, y: &States<L>, trig: [L; 4], terms: &Terms<L>) -> (L, L) {
        match &self.control {
            Some(c) => law.torque(t, y, &c.terms(y, trig)),
            None => law.torque(t, y, terms),
        }
    }

    /// The disturbance pulses on (shoulder, elbow) at each lane's time `t`.
    #[inline(always)]
    fn pulses(&self, t: L) -> [L; 2] {
        let (mut p1, mut p2) = (L::splat(0.0), L::splat(0.0));
        let (a, b) = self.pulse_reach;
        // Far from every pulse (at every time, without pulses) each torque is exactly 0,
        // and so is their sum.
        let far = t.le(L::splat(a)) | t.ge(L::splat(b));
        if !L::all(far) {
            if let (true, Some(first)) = (self.shared_pulses, self.lanes.first()) {
                return pulse_torques(&first.hardware.pulses, t);
            }
            for (i, lane) in self.lanes.iter().enumerate() {
                let [a, b] = pulse_torques(&lane.hardware.pulses, t.lane(i));
                p1.set_lane(i, a);
                p2.set_lane(i, b);
            }
        }
        [p1, p2]
    }

    /// The derivative at a stage (its state `y`, trig values `trig` and terms of the plant
    /// `terms`, as [`Self::stage`] gives them): under the torque held since the last
    /// control instant, else the law's here ([`Self::law_torque`], saturated); and the
    /// law's denominator of (5.33) where it ran.
    #[inline(always)]
    fn stage_derivative<W: Law<L>, const REAL: bool>(
        &self,
        law: &W,
        t: L,
        (y, trig, terms): &(States<L>, [L; 4], Terms<L>),
        held: Option<L>,
    ) -> (Derivative<L>, Option<L>) {
        let (tau, d) = match held {
            Some(tau) => (tau, None),
            None => {
                let (tau, d) = self.law_torque(law, t, y, *trig, terms);
                (if self.limited { saturate(tau, self.limit) } else { tau }, Some(d))
            }
        };
        let friction = self.plant.friction::<REAL>(y, self.coulomb);
        // The book's loop has no pulses: +0, whose subtraction leaves every value's bits.
        let [p1, p2] = if REAL { self.pulses(t) } else { [L::splat(0.0); 2] };
        let acc = self
            .plant
            .accelerations::<REAL>(terms, [friction[0] - p1, friction[1] - p2]);
        let k = Derivative {
            dq1: y.dq1,
            dq2: y.dq2,
            acc,
            tau,
            disturbance_power: y.dq1.mul_add(p1, y.dq2 * p2),
            friction_power: y.dq1.mul_add(friction[0], y.dq2 * friction[1]),
        };
        (k, d)
    }

    /// A stage state `x + h k`, with its trig values from the step's own by rotation (by
    /// nothing in the lanes that are not `running`: their values are not used, and a NaN
    /// there would take the rotation's slow path), and its terms of the plant.
    #[inline(always)]
    fn stage(
        &self,
        x: &States<L>,
        [s1, c1, s2, c2]: [L; 4],
        k: &Derivative<L>,
        h: L,
        running: Option<L::Mask>,
    ) -> (States<L>, [L; 4], Terms<L>) {
        let (d1, d2) = (h * k.dq1, h * k.dq2);
        let (s1, c1) = rotate(s1, c1, only(running, d1));
        let (s2, c2) = rotate(s2, c2, only(running, d2));
        let (dq1, dq2) = k.speeds_after(x.dq1, x.dq2, h);
        let y = States {
            q1: x.q1 + d1,
            dq1,
            q2: x.q2 + d2,
            dq2,
        };
        let trig = [s1, c1, s2, c2];
        (y, trig, self.plant.thetas.terms(&y, trig))
    }

    /// The control instants of the lanes due at this step (every `period` steps of
    /// each): measure, let the supervisor decide on what it reads, compute the law on
    /// the controller's model, drive the motor; the torque is held until the next.
    #[inline(always)]
    fn instants<W: Law<L>, const REAL: bool>(
        &mut self,
        law: &mut W,
        period: u64,
        t: L,
        x: &States<L>,
        trig0: [L; 4],
        terms0: &Terms<L>,
    ) {
        let steps: [u64; 8] = std::array::from_fn(|i| if i < L::WIDTH { self.steps(i) } else { 0 });
        let due: [bool; 8] =
            std::array::from_fn(|i| i < L::WIDTH && self.is_running(i) && steps[i].is_multiple_of(period));
        if !due.iter().any(|d| *d) {
            return;
        }
        let mut seen = *x;
        let mut measured = 0u32;
        let seeds: [u32; 8] = std::array::from_fn(|i| if i < L::WIDTH { self.lanes[i].hardware.seed } else { 0 });
        let instant = move |i: usize| (seeds[i], steps[i] / period);
        if REAL {
            let span = period as f64 * self.dt;
            let noisy = (0..L::WIDTH).any(|i| due[i] && self.lanes[i].hardware.sensor.noise != [0.0; 4]);
            // Every lane's draws at once, over the lanes: each gets the bits of its own.
            let z: [L; 4] = if noisy {
                gaussians_in(instant, Channel::Sensor)
            } else {
                [L::splat(0.0); 4]
            };
            for (i, lane) in self.lanes.iter_mut().enumerate() {
                if due[i] && !lane.exact {
                    let now = x.state(i);
                    let draws = z.map(|z| z.lane(i));
                    let m = lane.instruments.measure(&lane.hardware, span, now, draws);
                    seen.set_state(i, m);
                    measured |= 1 << i;
                    let ti = t.lane(i);
                    if law.decide(i, ti, &m) {
                        record_change(lane, law.mode(i), ti, now);
                    }
                }
            }
        }
        let (desired, d) = if measured == 0 {
            self.law_torque(law, t, x, trig0, terms0)
        } else {
            // The measured lanes' trig values computed afresh from what was read.
            let is_measured = L::from_fn(|i| f64::from(measured >> i & 1)).eq(L::splat(1.0));
            let exact = seen.trig();
            let trig = std::array::from_fn(|k| L::select(is_measured, exact[k], trig0[k]));
            let thetas = self.control.as_ref().unwrap_or(&self.plant.thetas);
            law.torque(t, &seen, &thetas.terms(&seen, trig))
        };
        let torque_noise = REAL && (0..L::WIDTH).any(|i| due[i] && self.lanes[i].hardware.motor.torque_noise != 0.0);
        let z: L = if torque_noise {
            gaussians_in(instant, Channel::Torque)[0]
        } else {
            L::splat(0.0)
        };
        for (i, lane) in self.lanes.iter_mut().enumerate().filter(|(i, _)| due[*i]) {
            let tau = if REAL {
                lane.instruments
                    .actuate(&lane.hardware, desired.lane(i), lane.limit, z.lane(i))
            } else {
                saturate(desired.lane(i), self.limit.lane(i))
            };
            self.held.set_lane(i, tau);
            if d.lane(i) < self.tally.min_denominator.lane(i) {
                self.tally.min_denominator.set_lane(i, d.lane(i));
            }
        }
    }
}

/// Times `(a, b)` at and outside which every pulse's torque is surely 0: 9 widths from
/// its centre, where [`super::Pulse::torque`]'s own `fl(fl(t - centre) / width)` is
/// checked to lie beyond the 8 widths where it stops (that quotient is monotone in `t`,
/// so it lies beyond them at every time outside too). A pulse whose check fails (a width
/// that is not a positive number) is never skipped; no pulses: nothing to skip.
fn reach(pulses: &[super::Pulse]) -> (f64, f64) {
    let everywhere = (f64::NEG_INFINITY, f64::INFINITY);
    pulses.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
        let (a, b) = (p.t - 9.0 * p.width, p.t + 9.0 * p.width);
        let s = |t: f64| (t - p.t) / p.width;
        let sure = p.width > 0.0 && s(a) < -super::Pulse::REACH && s(b) > super::Pulse::REACH;
        if sure { (lo.min(a), hi.max(b)) } else { everywhere }
    })
}

/// The derivative at one RK stage: the speeds, and the accelerations kept as
/// `free + gain tau` so that the stage after can take the torque in late.
#[derive(Clone, Copy)]
struct Derivative<L> {
    dq1: L,
    dq2: L,
    acc: Affine<L>,
    tau: L,
    disturbance_power: L,
    friction_power: L,
}

impl<L: Lane> Derivative<L> {
    /// `dq + h ddq`, summed so that the torque, the last value ready, enters through one
    /// multiply-add (the rest is ready while the controller divides).
    #[inline(always)]
    fn speeds_after(&self, dq1: L, dq2: L, h: L) -> (L, L) {
        (
            (h * self.acc.gain1).mul_add(self.tau, h.mul_add(self.acc.free1, dq1)),
            (h * self.acc.gain2).mul_add(self.tau, h.mul_add(self.acc.free2, dq2)),
        )
    }
}

/// `d` in the lanes `running` says (all where it is None), 0 elsewhere.
#[inline(always)]
fn only<L: Lane>(running: Option<L::Mask>, d: L) -> L {
    match running {
        Some(m) => L::select(m, d, L::splat(0.0)),
        None => d,
    }
}

/// `m` lowered to `d` where `d` is smaller (a NaN never replaces a number).
#[inline(always)]
fn lowest<L: Lane>(m: L, d: Option<L>) -> L {
    match d {
        Some(d) => L::select(d.lt(m), d, m),
        None => m,
    }
}

/// A change of lane's mode at time `t`, state `x`: the first switch is recorded, a
/// fall-back counted.
#[inline]
fn record_change(lane: &mut LaneRun, mode: Mode, t: f64, x: State) {
    lane.event = if mode == Mode::Balance {
        lane.switched.get_or_insert((t, x));
        StepEvent::Switched { t, state: x }
    } else {
        lane.reswings += 1;
        StepEvent::Lost { t, state: x }
    };
}

/// One RK4 step of `dt` of every running lane of `cl`, under `law`. A lane whose new
/// state is not finite or runs away keeps the state before the step and stops
/// running, with its divergence recorded.
#[inline(always)]
pub fn step<L: Lane, W: Law<L>, const REAL: bool>(cl: &mut ClosedLoop<L>, law: &mut W) {
    let dt = cl.dt;
    let x = cl.x;
    // t = steps * dt, not a running sum, so times stay exact multiples of dt.
    let t = cl.steps * L::splat(dt);
    let running = cl.running.eq(L::splat(1.0));
    let all = L::all(running);
    // Only the running lanes' values are used: the others are kept out of the slow paths.
    let partly = (!all).then_some(running);
    // steps mod EXACT_TRIG_EVERY (a power of two: the scaling and the floor are exact).
    let every = EXACT_TRIG_EVERY as f64;
    let fresh = running & (cl.steps - L::splat(every) * (cl.steps * L::splat(1.0 / every)).floor()).eq(L::splat(0.0));
    let trig0 = if L::any(fresh) {
        let exact = x.trig();
        std::array::from_fn(|k| L::select(fresh, exact[k], cl.trig[k]))
    } else {
        cl.trig
    };
    let terms0 = cl.plant.thetas.terms(&x, trig0);
    let held = cl.period.map(|period| {
        cl.instants::<W, REAL>(law, period, t, &x, trig0, &terms0);
        cl.held
    });
    // The first stage reuses the step's terms; the others compute their own.
    let (k1, d1) = cl.stage_derivative::<W, REAL>(law, t, &(x, trig0, terms0), held);
    let (half, full) = (L::splat(0.5 * dt), L::splat(dt));
    let (t_half, t_full) = (t + half, t + full);
    let (k2, d2) = cl.stage_derivative::<W, REAL>(law, t_half, &cl.stage(&x, trig0, &k1, half, partly), held);
    let (k3, d3) = cl.stage_derivative::<W, REAL>(law, t_half, &cl.stage(&x, trig0, &k2, half, partly), held);
    let (k4, d4) = cl.stage_derivative::<W, REAL>(law, t_full, &cl.stage(&x, trig0, &k3, full, partly), held);
    let (w, two) = (L::splat(dt / 6.0), L::splat(2.0));
    // k1 + 2 (k2 + k3) + k4 of one component: written out, not through a function
    // pointer, so that it compiles inline with the lanes' instructions.
    macro_rules! rk_sum {
        ($k:ident => $e:expr) => {{
            let f = |$k: &Derivative<L>| $e;
            two.mul_add(f(&k2) + f(&k3), f(&k1) + f(&k4))
        }};
    }
    // The speeds as x + w (k1 + 2 k2 + 2 k3 + free4) + w gain4 tau4: the last torque
    // enters through one multiply-add, as in the stages.
    let ddq1 = |k: &Derivative<L>| k.acc.ddq1(k.tau);
    let ddq2 = |k: &Derivative<L>| k.acc.ddq2(k.tau);
    let sum3_1 = two.mul_add(ddq1(&k2) + ddq1(&k3), ddq1(&k1));
    let sum3_2 = two.mul_add(ddq2(&k2) + ddq2(&k3), ddq2(&k1));
    let (dq1, dq2) = k4.speeds_after(w.mul_add(sum3_1, x.dq1), w.mul_add(sum3_2, x.dq2), w);
    let next = States {
        q1: w.mul_add(rk_sum!(k => k.dq1), x.q1),
        dq1,
        q2: w.mul_add(rk_sum!(k => k.dq2), x.q2),
        dq2,
    };
    let keep = |new: L, old: L| if all { new } else { L::select(running, new, old) };
    // The smallest denominator over every stage where the law ran, not only the first.
    let tally = &mut cl.tally;
    let m = lowest(lowest(lowest(lowest(tally.min_denominator, d1), d2), d3), d4);
    tally.min_denominator = keep(m, tally.min_denominator);
    tally.peak_tau = keep(tally.peak_tau.max(k1.tau.abs()), tally.peak_tau);
    // An integral's RK4 update, in the running lanes.
    let integrate = |sum: L, k_sum: L| keep(w.mul_add(k_sum, sum), sum);
    tally.work = integrate(tally.work, rk_sum!(k => k.dq1 * k.tau));
    tally.dissipation = integrate(tally.dissipation, rk_sum!(k => k.dq1 * k.dq1));
    if REAL {
        tally.disturbance_work = integrate(tally.disturbance_work, rk_sum!(k => k.disturbance_power));
        tally.friction_loss = integrate(tally.friction_loss, rk_sum!(k => k.friction_power));
    }
    let sound = next.sound(RUNAWAY_SPEED);
    let ok = running & sound;
    let ok_partly = (!L::all(ok)).then_some(ok);
    cl.steps = cl.steps + cl.running;
    if !L::all(sound | !running) {
        diverge(cl, &next, running & !sound);
    }
    let (s1, c1) = rotate(trig0[0], trig0[1], only(ok_partly, next.q1 - x.q1));
    let (s2, c2) = rotate(trig0[2], trig0[3], only(ok_partly, next.q2 - x.q2));
    let trig = [s1, c1, s2, c2];
    if ok_partly.is_none() {
        cl.x = next;
        cl.trig = trig;
    } else {
        cl.x = States::select(ok, &next, &x);
        cl.trig = std::array::from_fn(|k| L::select(ok, trig[k], trig0[k]));
    }
    // With exact sensors the supervisor decides on the true state after every step.
    let may = ok & law.may_change(&next);
    for (i, lane) in cl.lanes.iter_mut().enumerate() {
        if L::mask_lane(may, i) && lane.exact {
            let (ti, xi) = (cl.steps.lane(i) * dt, next.state(i));
            if law.decide(i, ti, &xi) {
                record_change(lane, law.mode(i), ti, xi);
            }
        }
    }
}

/// Stops the lanes `bad` for good, their divergence recorded (the state before the step
/// stays).
#[cold]
fn diverge<L: Lane>(cl: &mut ClosedLoop<L>, next: &States<L>, bad: L::Mask) {
    for (i, lane) in cl.lanes.iter_mut().enumerate().filter(|(i, _)| L::mask_lane(bad, *i)) {
        let t = cl.steps.lane(i) * cl.dt;
        let y = next.state(i);
        lane.diverged = Some(if !y.is_finite() {
            Divergence::NonFinite { t }
        } else {
            Divergence::Runaway {
                t,
                speed: y.dq1.abs().max(y.dq2.abs()),
            }
        });
        cl.running.set_lane(i, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::reach;
    use crate::sim::{Joint, Pulse};

    #[test]
    fn a_pulse_is_zero_at_and_beyond_its_reach() {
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
            let (a, b) = reach(&[p]);
            assert!(a.is_finite() && b.is_finite() && a < t && t < b, "{p:?}: {a} {b}");
            for s in [a, a - width, a - 1.0, b, b + width, b + 1.0] {
                assert_eq!(p.torque(s).to_bits(), 0.0f64.to_bits(), "{p:?} at {s}");
            }
            assert!(p.torque(t + 7.0 * width) > 0.0, "{p:?}");
        }
        // No width to go by: never skipped; no pulses: nothing to compute.
        for width in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let p = Pulse {
                joint: Joint::Shoulder,
                t: 1.0,
                width,
                amplitude: 1.0,
            };
            assert_eq!(reach(&[p]), (f64::NEG_INFINITY, f64::INFINITY), "{width}");
        }
        assert_eq!(reach(&[]), (f64::INFINITY, f64::NEG_INFINITY));
    }
}
