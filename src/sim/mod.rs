//! The simulator: fixed-step RK4 with the control evaluated at every stage (continuous
//! feedback) or held over a sampling period (zero-order hold), its events and traces.
//! No threads here: the worker that runs a simulation for the app is in `app`.

mod trace;

pub use trace::{Decimated, LEVEL_CAPACITY, Trace, TraceSet};

/// The entries per trace level, for tests that need to pass a ring's end.
pub const LEVEL_CAPACITY_FOR_TESTS: usize = LEVEL_CAPACITY;

use thiserror::Error;

use crate::control::{Controller, Mode, Supervisor};
use crate::model::{AffineAccelerations, Model, State, Terms, rotate_pair};

/// A joint speed beyond this (rad/s) counts as a runaway: no pendubot survives it, and
/// the integrator would soon lose all accuracy.
pub const RUNAWAY_SPEED: f64 = 1.0e3;

/// How the integrator applies the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Integration step, seconds.
    pub dt: f64,
    /// Zero-order hold: the torque is computed once every this many steps and held
    /// (physics.md, fact 2). None: continuous feedback, evaluated at every RK stage.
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
    #[error("the state became non-finite at t = {t:.3} s (the controller's denominator may have crossed zero)")]
    NonFinite { t: f64 },
    #[error("runaway at t = {t:.3} s: |dq| = {speed:.3e} rad/s exceeds {RUNAWAY_SPEED} rad/s")]
    Runaway { t: f64, speed: f64 },
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepEvent {
    Continue,
    /// The controller handed over to the balancer at the end of this step.
    Switched {
        t: f64,
        state: State,
    },
}

/// One sample of a run, as the traces, the CSV and the UI show it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub state: State,
    pub tau: f64,
    pub energy_error: f64,
    pub lyapunov: f64,
    pub mode: Mode,
}

/// A running simulation. It owns the state; everything else reads [`Sample`]s.
#[derive(Debug, Clone)]
pub struct Simulation<C = Supervisor> {
    pub model: Model,
    pub controller: C,
    pub config: SimConfig,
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
const EXACT_TRIG_EVERY: u64 = 64;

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
    pub fn new(model: Model, controller: C, config: SimConfig, initial: State) -> Self {
        Self {
            model,
            controller,
            config,
            t: 0.0,
            steps: 0,
            state: initial,
            held_tau: 0.0,
            work: 0.0,
            dissipation: 0.0,
            peak_tau: 0.0,
            min_denominator: f64::INFINITY,
            switched: None,
            diverged: None,
            trig: None,
        }
    }

    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    pub fn state(&self) -> State {
        self.state
    }
    pub fn work(&self) -> f64 {
        self.work
    }
    pub fn dissipation(&self) -> f64 {
        self.dissipation
    }
    pub fn peak_tau(&self) -> f64 {
        self.peak_tau
    }
    /// The smallest denominator of (5.33) seen while the energy law was active
    /// (infinite if it never was).
    pub fn min_denominator(&self) -> f64 {
        self.min_denominator
    }
    pub fn switched(&self) -> Option<(f64, State)> {
        self.switched
    }
    pub fn diverged(&self) -> Option<&Divergence> {
        self.diverged.as_ref()
    }

    #[inline(always)]
    fn saturate(&self, tau: f64) -> f64 {
        match self.config.torque_limit {
            Some(limit) => tau.clamp(-limit, limit),
            None => tau,
        }
    }

    /// The torque the controller asks for at this time and state, saturated.
    #[inline(always)]
    fn control(&self, t: f64, x: &State, terms: &Terms) -> f64 {
        self.saturate(self.controller.torque(t, x, terms))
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

    /// The derivative at a stage state, whose trig values are `trig`.
    #[inline(always)]
    fn derivative(&self, t: f64, x: &State, trig: [f64; 4], held: Option<f64>) -> Derivative {
        let terms = self.model.params.terms_with_trig(x, trig);
        let tau = held.unwrap_or_else(|| self.control(t, x, &terms));
        self.derivative_from(x, &terms, tau)
    }

    /// The torque applied now: the held value under sampled control, else the law
    /// evaluated at the current state.
    pub fn torque_now(&self) -> f64 {
        self.torque_with(&self.model.params.terms(&self.state))
    }

    /// As [`Self::torque_now`], given the current state's terms.
    fn torque_with(&self, terms: &Terms) -> f64 {
        match self.config.hold_steps {
            Some(_) => self.held_tau,
            None => self.control(self.t, &self.state, terms),
        }
    }

    /// The current sample (the worker takes one every step: the terms once).
    pub fn sample(&self) -> Sample {
        let terms = self.model.params.terms(&self.state);
        Sample {
            t: self.t,
            state: self.state,
            tau: self.torque_with(&terms),
            energy_error: terms.energy - self.model.params.energy_top(),
            lyapunov: self.controller.lyapunov(&self.state, &terms),
            mode: self.controller.mode(),
        }
    }

    /// One RK4 step of `dt`. After a divergence the simulation stays where it stopped
    /// and returns the divergence again.
    ///
    /// On x86-64 CPUs with AVX2 and FMA the step runs as code compiled for them: the
    /// same IEEE operations in the same order (Rust never fuses or reorders them on its
    /// own; the fused multiply-adds are written out as `mul_add`, rounded once
    /// wherever they run), so the result is bit-identical to [`Self::step_portable`].
    /// The three-operand encoding cut a step's instructions by a fifth (counted with
    /// callgrind) and the fused ones by a few percent more; on baseline SSE2 each
    /// `mul_add` is a call into the C library.
    #[inline]
    pub fn step(&mut self) -> Result<StepEvent, Divergence> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features `step_avx2` is compiled for.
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
    pub fn step_portable(&mut self) -> Result<StepEvent, Divergence> {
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
        if let Some(denominator) = self.controller.denominator(&x, &terms) {
            self.min_denominator = self.min_denominator.min(denominator);
        }
        let held = match self.config.hold_steps {
            Some(n) => {
                if self.steps.is_multiple_of(u64::from(n)) {
                    self.held_tau = self.control(t, &x, &terms);
                }
                Some(self.held_tau)
            }
            None => None,
        };
        // The first stage reuses the terms just computed.
        let tau0 = held.unwrap_or_else(|| self.control(t, &x, &terms));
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
        let k2 = self.derivative(t + 0.5 * dt, &y2, trig2, held);
        let (y3, trig3) = stage(&x, trig0, &k2, 0.5 * dt);
        let k3 = self.derivative(t + 0.5 * dt, &y3, trig3, held);
        let (y4, trig4) = stage(&x, trig0, &k3, dt);
        let k4 = self.derivative(t + dt, &y4, trig4, held);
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

        if !next.is_finite() {
            let d = Divergence::NonFinite { t: t_next };
            self.diverged = Some(d.clone());
            return Err(d);
        }
        let speed = next.dq1.abs().max(next.dq2.abs());
        if speed > RUNAWAY_SPEED {
            let d = Divergence::Runaway { t: t_next, speed };
            self.diverged = Some(d.clone());
            return Err(d);
        }
        self.t = t_next;
        let ([s1, s2], [c1, c2]) = rotate_pair(
            [trig0[0], trig0[2]],
            [trig0[1], trig0[3]],
            [next.q1 - x.q1, next.q2 - x.q2],
        );
        self.trig = Some([s1, c1, s2, c2]);
        self.state = next;
        if self.controller.after_step(t_next, &next) {
            self.switched.get_or_insert((t_next, next));
            return Ok(StepEvent::Switched { t: t_next, state: next });
        }
        Ok(StepEvent::Continue)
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

impl Simulation<Supervisor> {
    /// Starts again from `initial` at t = 0, keeping the model, controller and config.
    pub fn reset(&mut self, initial: State) {
        self.controller.reset();
        *self = Simulation::new(self.model, self.controller, self.config, initial);
    }
}
