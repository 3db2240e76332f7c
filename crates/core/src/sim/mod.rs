//! The simulator: fixed-step RK4 with the control evaluated at every stage (continuous
//! feedback) or held over a sampling period (zero-order hold), its events and traces.
//! No threads here: the worker that runs a simulation for the app is in `app`.

mod hardware;
mod noise;
mod step;
mod trace;

pub use hardware::{Hardware, Joint, Motor, Pulse, Sensor, SpeedSource, pulse_torques};
pub use noise::{Channel, gaussians, gaussians_in, pcg4d, uniform};
pub use step::{ClosedLoop, LaneRun, RunParts, Tally, step};
pub use trace::{Decimated, LEVEL_CAPACITY, Trace, TraceSet};

use thiserror::Error;

use crate::control::{Controller, Mode, Single, Supervisor, saturate};
use crate::model::{Model, Params, State, Terms, Thetas};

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
/// the plant's by default) and reads it through `hardware` (exact by default). The
/// steps are the one closed-loop step ([`step`]) at one lane: while the two models
/// agree, the plant has the book's form and the hardware is ideal, with the effects
/// the book's loop lacks compiled out; otherwise with the plant's full mass matrix and
/// friction, the controller sampled on measurements, the motor, the pulses.
#[derive(Debug, Clone)]
pub struct Simulation<C = Supervisor> {
    /// The simulated plant.
    pub model: Model,
    /// The controller: the supervisor, or any [`Controller`].
    pub controller: C,
    /// The step, the hold and the torque limit.
    pub config: SimConfig,
    control_params: Params,
    /// The book's loop: the steps take the ideal path.
    ideal: bool,
    run: ClosedLoop<f64>,
}

/// How often the carried sines and cosines are recomputed from scratch: rotation
/// adds about an ulp a step, so the carried values never drift beyond ~1e-14.
pub const EXACT_TRIG_EVERY: u64 = 64;

impl<C: Controller> Simulation<C> {
    /// The book's loop: the controller knows the plant and reads its exact state.
    pub fn new(model: Model, controller: C, config: SimConfig, initial: State) -> Self {
        Self::with_hardware(model, model.params, Hardware::IDEAL, controller, config, initial)
    }

    /// A plant `model` that the controller knows as `control_params` and reads and
    /// drives through `hardware`.
    pub fn with_hardware(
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
        let run = ClosedLoop::new(RunParts {
            plant: model.plant(),
            control: Self::own_model(&model, &control_params),
            period: period_of(&config, &hardware),
            hardware,
            limit: config.torque_limit,
            dt: config.dt,
            initial,
            switched,
        });
        Self {
            model,
            controller,
            config,
            control_params,
            ideal,
            run,
        }
    }

    /// The controller's model where it is not the plant's.
    fn own_model(model: &Model, control_params: &Params) -> Option<Thetas> {
        (*control_params != model.params).then(|| Thetas::of(control_params))
    }

    /// Changes the plant, the controller's model of it and the hardware of a running
    /// simulation (the state, time and mode go on).
    pub fn set_plant(&mut self, model: Model, control_params: Params, hardware: Hardware) {
        self.ideal = is_book_loop(&model, &control_params, &hardware);
        let period = period_of(&self.config, &hardware);
        self.run.set_plant(
            model.plant(),
            Self::own_model(&model, &control_params),
            hardware,
            period,
        );
        self.model = model;
        self.control_params = control_params;
    }

    /// Changes the integration step from the next step on (a replay follows a
    /// record's irregular clock). The simulation's clock, steps times the step, then
    /// no longer tells the time elapsed: for a run whose states alone count.
    pub fn set_dt(&mut self, dt: f64) {
        self.config.dt = dt;
        self.run.dt = dt;
    }

    /// The one run's own parts.
    fn lane(&self) -> &LaneRun {
        // A simulation's loop has its one lane from the start.
        &self.run.lanes[0]
    }

    /// The sensors, the motor and the pulses between controller and plant.
    pub fn hardware(&self) -> &Hardware {
        &self.lane().hardware
    }

    /// Adds a disturbance pulse (the app's kick).
    pub fn add_pulse(&mut self, pulse: Pulse) {
        self.run.add_pulse(pulse);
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

    /// The one-lane closed loop the steps advance (the CPU lanes gather several).
    pub fn closed_loop(&self) -> &ClosedLoop<f64> {
        &self.run
    }

    /// The simulated time, s: exactly `steps * dt`.
    pub fn time(&self) -> f64 {
        self.steps() as f64 * self.config.dt
    }
    /// The steps taken.
    pub fn steps(&self) -> u64 {
        self.run.steps(0)
    }
    /// The true state now.
    pub fn state(&self) -> State {
        self.run.x.into()
    }
    /// `integral of dq1 tau1 dt`, the work the motor did, J: in the book's loop, the change
    /// of `E` (5.15).
    pub fn work(&self) -> f64 {
        self.run.tally.work
    }
    /// `integral of dq1^2 dt`, what V has lost by (5.26).
    pub fn dissipation(&self) -> f64 {
        self.run.tally.dissipation
    }
    /// The largest `|tau1|` applied so far, N m.
    pub fn peak_tau(&self) -> f64 {
        self.run.tally.peak_tau
    }
    /// The smallest denominator of (5.33) where the energy law was evaluated: at every
    /// RK stage under continuous feedback, at every sampling instant under a hold
    /// (infinite if it never was).
    pub fn min_denominator(&self) -> f64 {
        self.run.tally.min_denominator
    }
    /// When and where the supervisor first handed over to the balancer.
    pub fn switched(&self) -> Option<(f64, State)> {
        self.lane().switched
    }
    /// Why the run stopped, if it diverged.
    pub fn diverged(&self) -> Option<&Divergence> {
        self.lane().diverged.as_ref()
    }
    /// The work of the disturbance pulses so far, J.
    pub fn disturbance_work(&self) -> f64 {
        self.run.tally.disturbance_work
    }
    /// The energy friction took out so far, J.
    pub fn friction_loss(&self) -> f64 {
        self.run.tally.friction_loss
    }
    /// How often the balancer lost the arm and the swing-up took over again.
    pub fn reswings(&self) -> u32 {
        self.lane().reswings
    }
    /// What the controller read at its last control instant (None: the true state).
    pub fn measured(&self) -> Option<State> {
        self.lane().instruments.measured
    }

    /// The torque applied now: the held value under sampled control, else the law
    /// evaluated at the current state.
    pub fn torque_now(&self) -> f64 {
        self.torque_with(&self.control_params.terms(&self.state()))
    }

    /// As [`Self::torque_now`], given the current state's terms in the controller's
    /// model.
    fn torque_with(&self, terms: &Terms) -> f64 {
        if self.is_sampled() {
            self.run.held
        } else {
            let tau = self
                .controller
                .torque_and_denominator(self.time(), &self.state(), terms)
                .0;
            match self.config.torque_limit {
                Some(limit) => saturate(tau, limit),
                None => tau,
            }
        }
    }

    /// The torque is computed at control instants and held in between.
    fn is_sampled(&self) -> bool {
        self.run.period.is_some()
    }

    /// Whether the controller is sampled and every how many steps (None: the law runs
    /// at every stage).
    pub fn control_period(&self) -> Option<u64> {
        self.run.period
    }

    /// The current sample (the worker takes one every step: the terms once). Energy
    /// and V are the controller's, of its own model, at the true state.
    pub fn sample(&self) -> Sample {
        let state = self.state();
        let terms = self.control_params.terms(&state);
        let tau = self.torque_with(&terms);
        let t = self.time();
        Sample {
            t,
            state,
            tau,
            tau_desired: if self.hardware().is_sampled() {
                self.lane().instruments.desired
            } else {
                tau
            },
            energy_error: terms.energy - self.control_params.energy_top(),
            lyapunov: self.controller.lyapunov(&state, &terms),
            mode: self.controller.mode(),
            measured: self.lane().instruments.measured,
            disturbance: pulse_torques(&self.hardware().pulses, t),
        }
    }

    /// One RK4 step of `dt`. After a divergence the simulation stays where it stopped
    /// and returns the divergence again.
    ///
    /// On x86-64 CPUs with AVX2 and FMA the step runs as code compiled for them: the
    /// same IEEE operations in the same order (Rust never fuses or reorders them on its
    /// own; the fused multiply-adds are written out as `mul_add`, rounded once
    /// wherever they run), so the result is bit-identical to the step compiled for the
    /// baseline CPU, where each `mul_add` is a call into the C library's `fma`.
    #[inline]
    pub fn step(&mut self) -> Result<StepEvent, Divergence> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features this is compiled for.
            return unsafe { self.step_avx2() };
        }
        self.step_portable()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_avx2(&mut self) -> Result<StepEvent, Divergence> {
        self.step_body()
    }

    /// [`Self::step`] compiled for the baseline CPU of the target.
    pub(crate) fn step_portable(&mut self) -> Result<StepEvent, Divergence> {
        self.step_body()
    }

    #[inline(always)]
    fn step_body(&mut self) -> Result<StepEvent, Divergence> {
        if let Some(d) = self.diverged() {
            return Err(d.clone());
        }
        self.run.lanes[0].event = StepEvent::Continue;
        let mut law = Single(&mut self.controller);
        if self.ideal {
            step::<f64, _, false>(&mut self.run, &mut law);
        } else {
            step::<f64, _, true>(&mut self.run, &mut law);
        }
        match self.diverged() {
            Some(d) => Err(d.clone()),
            None => Ok(self.lane().event),
        }
    }

    /// The number of steps from now to time `t_end` (rounded to the nearest step).
    pub fn steps_until(&self, t_end: f64) -> u64 {
        let target = (t_end / self.config.dt).round();
        if target <= self.steps() as f64 {
            0
        } else {
            target as u64 - self.steps()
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

/// Control instants every how many steps: under a hold, or wherever the sensors or the
/// motor are not ideal (every step at least); None: the law at every RK stage.
fn period_of(config: &SimConfig, hardware: &Hardware) -> Option<u64> {
    (config.hold_steps.is_some() || hardware.is_sampled()).then(|| u64::from(config.hold_steps.unwrap_or(1)))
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
