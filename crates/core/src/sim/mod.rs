//! The simulator: fixed-step RK4 with the control evaluated at every stage (continuous
//! feedback) or held over a sampling period (zero-order hold), its events and traces.
//! No threads here: the worker that runs a simulation for the app is in `app`.

mod general;
mod hardware;
mod noise;
mod trace;

use general::lowest;
pub(crate) use hardware::Instruments;
pub use hardware::{Hardware, Joint, Motor, Pulse, Sensor, SpeedSource, pulse_torques};
pub use noise::{Channel, gaussians, pcg4d, uniform};
pub use trace::{Decimated, LEVEL_CAPACITY, Trace, TraceSet};

use thiserror::Error;

use crate::control::{Controller, Mode, Supervisor};
use crate::model::{AffineAccelerations, Model, Params, State, Terms, rotate_pair};

/// A joint speed beyond this (rad/s) counts as a runaway: no pendubot survives it, and
/// the integrator would soon lose all accuracy.
pub const RUNAWAY_SPEED: f64 = 1.0e3;

/// How the integrator applies the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Integration step, seconds.
    pub dt: f64,
    /// Zero-order hold: the torque is computed once every this many steps and held
    /// (docs/physics.md, fact 2). None: continuous feedback, evaluated at every RK stage.
    pub hold_steps: Option<u32>,
    /// Actuator saturation, N m. None: no limit.
    pub torque_limit: Option<f64>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            hold_steps: None,
            torque_limit: None,
        }
    }
}

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Divergence {
    /// The state became NaN or infinite.
    #[error("the state became non-finite at t = {t:.3} s (the controller's denominator may have crossed zero)")]
    NonFinite {
        /// When, s.
        t: f64,
    },
    /// A joint speed passed [`RUNAWAY_SPEED`].
    #[error("runaway at t = {t:.3} s: |dq| = {speed:.3e} rad/s exceeds {RUNAWAY_SPEED} rad/s")]
    Runaway {
        /// When, s.
        t: f64,
        /// The larger of `|dq1|` and `|dq2|`, rad/s.
        speed: f64,
    },
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepEvent {
    /// Nothing happened but the step.
    Continue,
    /// The controller handed over to the balancer at the end of this step (at its
    /// start, at a control instant, when it reads a sensor that is not exact).
    Switched {
        /// When, s.
        t: f64,
        /// The state then.
        state: State,
    },
    /// The balancer lost the arm and the swing-up took over again (`switch.reswing`).
    Lost {
        /// When, s.
        t: f64,
        /// The state then.
        state: State,
    },
}

/// One sample of a run, as the traces, the CSV and the UI show it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// The true state.
    pub state: State,
    /// The torque the motor applies, N m.
    pub tau: f64,
    /// `E~ = E - E_top` (5.13), J, of the controller's model.
    pub energy_error: f64,
    /// The swing-up's V (5.21).
    pub lyapunov: f64,
    /// Swinging or balancing.
    pub mode: Mode,
    /// What the controller read at its last control instant, when its sensors are not
    /// exact (None: it reads the true state).
    pub measured: Option<State>,
    /// The torque the controller asked for (before the motor's response, noise and
    /// saturation; `tau` is what the motor applies).
    pub tau_desired: f64,
    /// The disturbance torques on (shoulder, elbow) now, N m.
    pub disturbance: [f64; 2],
}

/// The book's loop: the controller knows the plant (`control_params` are the plant's),
/// the plant has the book's form, and the hardware is ideal. The simulator's ideal path
/// and the GPU's book path run exactly these.
pub fn is_book_loop(model: &Model, control_params: &Params, hardware: &Hardware) -> bool {
    *control_params == model.params && model.is_book_form() && hardware.is_ideal()
}

/// A running simulation. It owns the state; everything else reads [`Sample`]s.
///
/// `model` is the plant. The controller has its own model of it (`control_params`,
/// the plant's by default) and reads it through `hardware` (exact by default). While
/// the two agree, the plant has the book's form and the hardware is ideal, the steps
/// run the book's loop exactly as they always have ([`Self::step`]); otherwise a
/// general RK4 runs them: the plant's full mass matrix and friction, the controller
/// sampled on measurements, the motor, the pulses.
#[derive(Debug, Clone)]
pub struct Simulation<C = Supervisor> {
    /// The simulated plant.
    pub model: Model,
    /// The controller: the supervisor, or any [`Controller`].
    pub controller: C,
    /// The step, the hold and the torque limit.
    pub config: SimConfig,
    control_params: Params,
    hardware: Hardware,
    instruments: Instruments,
    /// The book's loop: the steps take the ideal path.
    ideal: bool,
    /// `integral of (dq1 d1 + dq2 d2) dt`, the work of the disturbance pulses.
    disturbance_work: f64,
    /// `integral of dq . friction dt`, the energy friction took out.
    friction_loss: f64,
    /// How often the balancer lost the arm and the swing-up took over again.
    reswings: u32,
    t: f64,
    steps: u64,
    state: State,
    held_tau: f64,
    /// `integral of dq1 tau dt`, the work the motor did (integrated with the state).
    work: f64,
    /// `integral of dq1^2 dt`, which (5.26) says V loses.
    dissipation: f64,
    peak_tau: f64,
    min_denominator: f64,
    switched: Option<(f64, State)>,
    diverged: Option<Divergence>,
    /// `[sin q1, cos q1, sin q2, cos q2]` of the current state, carried from step to
    /// step by rotation and recomputed exactly every [`EXACT_TRIG_EVERY`] steps.
    trig: Option<[f64; 4]>,
}

/// How often the carried sines and cosines are recomputed from scratch: rotation
/// adds about an ulp a step, so the carried values never drift beyond ~1e-14.
pub const EXACT_TRIG_EVERY: u64 = 64;

/// The derivative at one RK stage: the speeds, and the accelerations kept as
/// `free + gain tau` so that the stage after can take the torque in late.
#[derive(Clone, Copy)]
struct Derivative {
    dq1: f64,
    dq2: f64,
    acc: AffineAccelerations,
    tau: f64,
}

impl Derivative {
    #[inline(always)]
    fn ddq1(&self) -> f64 {
        self.acc.gain[0].mul_add(self.tau, self.acc.free[0])
    }
    #[inline(always)]
    fn ddq2(&self) -> f64 {
        self.acc.gain[1].mul_add(self.tau, self.acc.free[1])
    }
    #[inline(always)]
    fn power(&self) -> f64 {
        self.dq1 * self.tau
    }
    #[inline(always)]
    fn dissipation(&self) -> f64 {
        self.dq1 * self.dq1
    }
    /// `dq + h ddq`, summed so that the torque, the last value ready, enters through one
    /// multiply-add (the rest is ready while the controller divides).
    #[inline(always)]
    fn speeds_after(&self, dq1: f64, dq2: f64, h: f64) -> (f64, f64) {
        (
            (h * self.acc.gain[0]).mul_add(self.tau, h.mul_add(self.acc.free[0], dq1)),
            (h * self.acc.gain[1]).mul_add(self.tau, h.mul_add(self.acc.free[1], dq2)),
        )
    }
}

impl<C: Controller> Simulation<C> {
    /// The book's loop: the controller knows the plant and reads its exact state.
    pub fn new(model: Model, controller: C, config: SimConfig, initial: State) -> Self {
        Self::with_hardware(model, model.params, Hardware::IDEAL, controller, config, initial)
    }

    /// A plant `model` that the controller knows as `control_params` and reads and
    /// drives through `hardware`.
    pub(crate) fn with_hardware(
        model: Model,
        control_params: Params,
        hardware: Hardware,
        mut controller: C,
        config: SimConfig,
        initial: State,
    ) -> Self {
        // The switching rule is checked on the initial state too: a start it admits is
        // balanced from t = 0, not after a step of the swing-up law. Through a sensor
        // that is not exact, the supervisor decides on the first measurement instead.
        let switched = (hardware.sensor.is_exact() && controller.after_step(0.0, &initial)).then_some((0.0, initial));
        let ideal = is_book_loop(&model, &control_params, &hardware);
        Self {
            model,
            controller,
            config,
            control_params,
            hardware,
            instruments: Instruments::new(),
            ideal,
            disturbance_work: 0.0,
            friction_loss: 0.0,
            reswings: 0,
            t: 0.0,
            steps: 0,
            state: initial,
            held_tau: 0.0,
            work: 0.0,
            dissipation: 0.0,
            peak_tau: 0.0,
            min_denominator: f64::INFINITY,
            switched,
            diverged: None,
            trig: None,
        }
    }

    /// Changes the plant, the controller's model of it and the hardware of a running
    /// simulation (the state, time and mode go on).
    pub fn set_plant(&mut self, model: Model, control_params: Params, hardware: Hardware) {
        self.ideal = is_book_loop(&model, &control_params, &hardware);
        if hardware.sensor.is_exact() {
            // The controller reads the true state from now on, not the last measurement.
            self.instruments.measured = None;
        }
        self.model = model;
        self.control_params = control_params;
        self.hardware = hardware;
    }

    /// The sensors, the motor and the pulses between controller and plant.
    pub fn hardware(&self) -> &Hardware {
        &self.hardware
    }

    /// Adds a disturbance pulse (the app's kick).
    pub fn add_pulse(&mut self, pulse: Pulse) {
        self.hardware.pulses.push(pulse);
        self.ideal = false;
    }

    /// Runs the general path even for the book's loop (tests compare the two).
    #[cfg(test)]
    pub(crate) fn force_general_path(&mut self) {
        self.ideal = false;
    }

    /// Whether the steps run the book's ideal loop.
    pub fn is_ideal(&self) -> bool {
        self.ideal
    }

    /// The simulated time, s: exactly `steps * dt`.
    pub fn time(&self) -> f64 {
        self.t
    }
    /// The steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The true state now.
    pub fn state(&self) -> State {
        self.state
    }
    /// `integral of dq1 tau1 dt`, the work the motor did, J: in the book's loop, the change
    /// of `E` (5.15).
    pub fn work(&self) -> f64 {
        self.work
    }
    /// `integral of dq1^2 dt`, what V has lost by (5.26).
    pub fn dissipation(&self) -> f64 {
        self.dissipation
    }
    /// The largest `|tau1|` applied so far, N m.
    pub fn peak_tau(&self) -> f64 {
        self.peak_tau
    }
    /// The smallest denominator of (5.33) where the energy law was evaluated: at every
    /// RK stage under continuous feedback, at every sampling instant under a hold
    /// (infinite if it never was).
    pub fn min_denominator(&self) -> f64 {
        self.min_denominator
    }
    /// When and where the supervisor first handed over to the balancer.
    pub fn switched(&self) -> Option<(f64, State)> {
        self.switched
    }
    /// Why the run stopped, if it diverged.
    pub fn diverged(&self) -> Option<&Divergence> {
        self.diverged.as_ref()
    }
    /// The work of the disturbance pulses so far, J.
    pub fn disturbance_work(&self) -> f64 {
        self.disturbance_work
    }
    /// The energy friction took out so far, J.
    pub fn friction_loss(&self) -> f64 {
        self.friction_loss
    }
    /// How often the balancer lost the arm and the swing-up took over again.
    pub fn reswings(&self) -> u32 {
        self.reswings
    }
    /// What the controller read at its last control instant (None: the true state).
    pub fn measured(&self) -> Option<State> {
        self.instruments.measured
    }

    #[inline(always)]
    fn saturate(&self, tau: f64) -> f64 {
        match self.config.torque_limit {
            Some(limit) => tau.clamp(-limit, limit),
            None => tau,
        }
    }

    /// The torque the controller asks for at this time and state, saturated, and the
    /// denominator of (5.33) where the energy law gave it.
    #[inline(always)]
    fn control(&self, t: f64, x: &State, terms: &Terms) -> (f64, Option<f64>) {
        let (tau, denominator) = self.controller.torque_and_denominator(t, x, terms);
        (self.saturate(tau), denominator)
    }

    /// The derivative at a state whose terms are known, under torque `tau`.
    #[inline(always)]
    fn derivative_from(&self, x: &State, terms: &Terms, tau: f64) -> Derivative {
        Derivative {
            dq1: x.dq1,
            dq2: x.dq2,
            acc: self.model.affine_accelerations(x, terms),
            tau,
        }
    }

    /// The derivative at a stage state, whose trig values are `trig`, and the
    /// denominator of (5.33) if the law was evaluated there.
    #[inline(always)]
    fn derivative(&self, t: f64, x: &State, trig: [f64; 4], held: Option<f64>) -> (Derivative, Option<f64>) {
        let terms = self.model.params.terms_with_trig(x, trig);
        let (tau, denominator) = match held {
            Some(tau) => (tau, None),
            None => self.control(t, x, &terms),
        };
        (self.derivative_from(x, &terms, tau), denominator)
    }

    /// The torque applied now: the held value under sampled control, else the law
    /// evaluated at the current state.
    pub fn torque_now(&self) -> f64 {
        self.torque_with(&self.control_params.terms(&self.state))
    }

    /// As [`Self::torque_now`], given the current state's terms in the controller's
    /// model.
    fn torque_with(&self, terms: &Terms) -> f64 {
        if self.is_sampled() {
            self.held_tau
        } else {
            self.control(self.t, &self.state, terms).0
        }
    }

    /// The torque is computed at control instants and held in between.
    fn is_sampled(&self) -> bool {
        self.config.hold_steps.is_some() || self.hardware.is_sampled()
    }

    /// The current sample (the worker takes one every step: the terms once). Energy
    /// and V are the controller's, of its own model, at the true state.
    pub fn sample(&self) -> Sample {
        let terms = self.control_params.terms(&self.state);
        let tau = self.torque_with(&terms);
        Sample {
            t: self.t,
            state: self.state,
            tau,
            tau_desired: if self.hardware.is_sampled() {
                self.instruments.desired
            } else {
                tau
            },
            energy_error: terms.energy - self.control_params.energy_top(),
            lyapunov: self.controller.lyapunov(&self.state, &terms),
            mode: self.controller.mode(),
            measured: self.instruments.measured,
            disturbance: pulse_torques(&self.hardware.pulses, self.t),
        }
    }

    /// A change of the controller's mode at time `t`, state `x`: the first switch is
    /// recorded, a fall-back counted.
    fn mode_changed(&mut self, t: f64, x: State) -> StepEvent {
        if self.controller.mode() == Mode::Balance {
            self.switched.get_or_insert((t, x));
            StepEvent::Switched { t, state: x }
        } else {
            self.reswings += 1;
            StepEvent::Lost { t, state: x }
        }
    }

    /// One RK4 step of `dt`. After a divergence the simulation stays where it stopped
    /// and returns the divergence again.
    ///
    /// On x86-64 CPUs with AVX2 and FMA the step runs as code compiled for them: the
    /// same IEEE operations in the same order (Rust never fuses or reorders them on its
    /// own; the fused multiply-adds are written out as `mul_add`, rounded once
    /// wherever they run), so the result is bit-identical to the step compiled for the baseline CPU.
    /// The three-operand encoding cut a step's instructions by a fifth (counted with
    /// callgrind) and the fused ones by a few percent more; on baseline SSE2 each
    /// `mul_add` is a call into the C library.
    ///
    /// The general path runs compiled for AVX2 and FMA too, for the same reason, and
    /// because without FMA each of its `mul_add`s is a call (the C library's `fma`).
    #[inline]
    pub fn step(&mut self) -> Result<StepEvent, Divergence> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features these are compiled for.
            return unsafe {
                if self.ideal {
                    self.step_avx2()
                } else {
                    self.step_general_avx2()
                }
            };
        }
        self.step_portable()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_avx2(&mut self) -> Result<StepEvent, Divergence> {
        self.step_body()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_general_avx2(&mut self) -> Result<StepEvent, Divergence> {
        self.step_general()
    }

    /// [`Self::step`] compiled for the baseline CPU of the target (either path).
    pub(crate) fn step_portable(&mut self) -> Result<StepEvent, Divergence> {
        if !self.ideal {
            return self.step_general();
        }
        self.step_body()
    }

    #[inline(always)]
    fn step_body(&mut self) -> Result<StepEvent, Divergence> {
        if let Some(d) = &self.diverged {
            return Err(d.clone());
        }
        let dt = self.config.dt;
        let (t, x) = (self.t, self.state);
        let trig0 = match self.trig {
            Some(trig) if !self.steps.is_multiple_of(EXACT_TRIG_EVERY) => trig,
            _ => {
                let (s1, c1) = x.q1.sin_cos();
                let (s2, c2) = x.q2.sin_cos();
                [s1, c1, s2, c2]
            }
        };
        let terms = self.model.params.terms_with_trig(&x, trig0);
        // The law is evaluated here under continuous feedback, or at a sampling instant
        // under a hold; `d1` is its denominator of (5.33), where it has one.
        let mut d1 = None;
        let held = match self.config.hold_steps {
            Some(n) => {
                if self.steps.is_multiple_of(u64::from(n)) {
                    (self.held_tau, d1) = self.control(t, &x, &terms);
                }
                Some(self.held_tau)
            }
            None => None,
        };
        // The first stage reuses the terms just computed.
        let tau0 = match held {
            Some(tau) => tau,
            None => {
                let (tau, d) = self.control(t, &x, &terms);
                d1 = d;
                tau
            }
        };
        let k1 = self.derivative_from(&x, &terms, tau0);
        self.peak_tau = self.peak_tau.max(tau0.abs());
        // A stage state x + h k, with its trig values from the step's own by rotation.
        #[inline(always)]
        fn stage(x: &State, [s1, c1, s2, c2]: [f64; 4], k: &Derivative, h: f64) -> (State, [f64; 4]) {
            let (d1, d2) = (h * k.dq1, h * k.dq2);
            let ([s1, s2], [c1, c2]) = rotate_pair([s1, s2], [c1, c2], [d1, d2]);
            let (dq1, dq2) = k.speeds_after(x.dq1, x.dq2, h);
            let y = State::new(x.q1 + d1, dq1, x.q2 + d2, dq2);
            (y, [s1, c1, s2, c2])
        }
        let (y2, trig2) = stage(&x, trig0, &k1, 0.5 * dt);
        let (k2, d2) = self.derivative(t + 0.5 * dt, &y2, trig2, held);
        let (y3, trig3) = stage(&x, trig0, &k2, 0.5 * dt);
        let (k3, d3) = self.derivative(t + 0.5 * dt, &y3, trig3, held);
        let (y4, trig4) = stage(&x, trig0, &k3, dt);
        let (k4, d4) = self.derivative(t + dt, &y4, trig4, held);
        // The smallest denominator over every stage where the law ran, not only the first
        // (a compare and select each: no branch, and a NaN never replaces a number).
        self.min_denominator = lowest(lowest(lowest(lowest(self.min_denominator, d1), d2), d3), d4);
        let w = dt / 6.0;
        let sum = |f: fn(&Derivative) -> f64| 2.0f64.mul_add(f(&k2) + f(&k3), f(&k1) + f(&k4));
        // The speeds as x + w (k1 + 2 k2 + 2 k3 + free4) + w gain4 tau4: the last torque
        // enters through one multiply-add, as in the stages.
        let sum3 = |f: fn(&Derivative) -> f64| 2.0f64.mul_add(f(&k2) + f(&k3), f(&k1));
        let (dq1, dq2) = k4.speeds_after(
            w.mul_add(sum3(Derivative::ddq1), x.dq1),
            w.mul_add(sum3(Derivative::ddq2), x.dq2),
            w,
        );
        let next = State::new(
            w.mul_add(sum(|k| k.dq1), x.q1),
            dq1,
            w.mul_add(sum(|k| k.dq2), x.q2),
            dq2,
        );
        self.work = w.mul_add(sum(Derivative::power), self.work);
        self.dissipation = w.mul_add(sum(Derivative::dissipation), self.dissipation);
        self.steps += 1;
        // t = steps * dt, not a running sum, so times stay exact multiples of dt.
        let t_next = self.steps as f64 * dt;
        self.check_divergence(&next, t_next)?;
        self.t = t_next;
        let ([s1, s2], [c1, c2]) = rotate_pair(
            [trig0[0], trig0[2]],
            [trig0[1], trig0[3]],
            [next.q1 - x.q1, next.q2 - x.q2],
        );
        self.trig = Some([s1, c1, s2, c2]);
        self.state = next;
        if self.controller.after_step(t_next, &next) {
            return Ok(self.mode_changed(t_next, next));
        }
        Ok(StepEvent::Continue)
    }

    /// Stops the run for good at a non-finite state or a runaway speed (both paths).
    #[inline(always)]
    fn check_divergence(&mut self, next: &State, t_next: f64) -> Result<(), Divergence> {
        let d = if !next.is_finite() {
            Divergence::NonFinite { t: t_next }
        } else {
            let speed = next.dq1.abs().max(next.dq2.abs());
            if speed <= RUNAWAY_SPEED {
                return Ok(());
            }
            Divergence::Runaway { t: t_next, speed }
        };
        self.diverged = Some(d.clone());
        Err(d)
    }

    /// The number of steps from now to time `t_end` (rounded to the nearest step).
    pub fn steps_until(&self, t_end: f64) -> u64 {
        let target = (t_end / self.config.dt).round();
        if target <= self.steps as f64 {
            0
        } else {
            target as u64 - self.steps
        }
    }

    /// Runs to `t_end`, calling `on_step` with each step's event.
    pub fn run_until(&mut self, t_end: f64, mut on_step: impl FnMut(&Self, StepEvent)) -> Result<(), Divergence> {
        for _ in 0..self.steps_until(t_end) {
            let event = self.step()?;
            on_step(self, event);
        }
        Ok(())
    }
}

/// Steps between two polls of the stop flag (well under a millisecond of work).
const POLL_STEPS: u64 = 20_000;

impl Simulation {
    /// Runs to `t_end` as [`Simulation::run_until`] does, polling the stop flag
    /// ([`crate::cancel::check`]) between chunks of steps (well under a millisecond of
    /// work each) and telling `progress` of the steps taken; a divergence ends the run where it happened.
    pub fn run_polling(
        &mut self,
        t_end: f64,
        progress: &mut dyn FnMut(u64),
        mut on_step: impl FnMut(&Simulation),
    ) -> Result<(), crate::cancel::Interrupted> {
        let dt = self.config.dt;
        let last = self.steps() + self.steps_until(t_end);
        while self.steps() < last && self.diverged().is_none() {
            crate::cancel::check()?;
            let before = self.steps();
            let next = (before + POLL_STEPS).min(last);
            // `steps_until` rounds (next * dt) / dt back to `next` exactly.
            let diverged = self.run_until(next as f64 * dt, |sim, _| on_step(sim)).is_err();
            progress(self.steps() - before);
            if diverged || self.steps() == before {
                break;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
