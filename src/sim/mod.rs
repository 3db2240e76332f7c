//! The simulator: fixed-step RK4 with the control evaluated at every stage (continuous
//! feedback) or held over a sampling period (zero-order hold), its events and traces.
//! No threads here: the worker that runs a simulation for the app is in `app`.

mod trace;

pub use trace::{Decimated, LEVEL_CAPACITY, Trace, TraceSet};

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
    pub fn new(model: Model, mut controller: C, config: SimConfig, initial: State) -> Self {
        // The switching rule is checked on the initial state too: a start it admits is
        // balanced from t = 0, not after a step of the swing-up law.
        let switched = controller.after_step(0.0, &initial).then_some((0.0, initial));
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
            switched,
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
    /// The smallest denominator of (5.33) where the energy law was evaluated: at every
    /// RK stage under continuous feedback, at every sampling instant under a hold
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
        self.torque_with(&self.model.params.terms(&self.state))
    }

    /// As [`Self::torque_now`], given the current state's terms.
    fn torque_with(&self, terms: &Terms) -> f64 {
        match self.config.hold_steps {
            Some(_) => self.held_tau,
            None => self.control(self.t, &self.state, terms).0,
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
    pub(crate) fn step_portable(&mut self) -> Result<StepEvent, Divergence> {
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
        let lowest = |m: f64, d: Option<f64>| match d {
            Some(d) if d < m => d,
            _ => m,
        };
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{EnergySwingUp, Gains, LinearBalancer, SwingUp, SwitchRule};
    use crate::model::Params;

    fn supervisor(params: Params, gains: Gains, swing: SwingUp) -> Supervisor {
        let rule = SwitchRule {
            bounds: SwitchRule::BOOK_BOX,
            lyapunov: None,
        };
        Supervisor::new(
            EnergySwingUp::new(params, gains),
            swing,
            Some(LinearBalancer::BOOK),
            rule,
        )
    }

    /// Whether this CPU runs the AVX2+FMA copy of the step.
    fn avx2_fma() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    #[test]
    fn the_step_compiled_for_this_cpu_gives_the_portable_steps_bits() {
        // Say which copy `step` runs: on a CPU without AVX2 and FMA both calls are the
        // portable copy and the comparison below proves nothing about the fast one.
        let fast_copy = avx2_fma();
        eprintln!(
            "step runs the {} copy",
            if fast_copy {
                "AVX2+FMA"
            } else {
                "portable (no AVX2+FMA on this CPU)"
            }
        );
        #[cfg(target_arch = "x86_64")]
        if std::env::var_os("PENDUBOT_REQUIRE_AVX2").is_some() {
            assert!(fast_copy, "PENDUBOT_REQUIRE_AVX2 is set but this CPU lacks AVX2 or FMA");
        }
        let params = Params::BOOK;
        let experiment = Gains {
            kp: 10.0,
            kd: 1.0,
            ke: 32.0,
        };
        let pfl = SwingUp::Pfl(crate::control::PflSwingUp::new(params, 75.0, 10.0));
        let continuous = SimConfig::default();
        let sampled = SimConfig {
            hold_steps: Some(3),
            ..continuous
        };
        let saturated = SimConfig {
            torque_limit: Some(1.5),
            ..continuous
        };
        let mut with_friction = Model::new(params);
        with_friction.friction = [0.004, 0.001];
        let plain = Model::new(params);
        let cases = [
            ("book-sim", plain, Gains::BOOK_SIMULATION, SwingUp::Energy, continuous),
            ("pfl", plain, Gains::BOOK_SIMULATION, pfl, continuous),
            ("book-experiment", plain, experiment, SwingUp::Energy, continuous),
            (
                "sampled control",
                plain,
                Gains::BOOK_SIMULATION,
                SwingUp::Energy,
                sampled,
            ),
            ("saturation", plain, Gains::BOOK_SIMULATION, SwingUp::Energy, saturated),
            (
                "friction",
                with_friction,
                Gains::BOOK_SIMULATION,
                SwingUp::Energy,
                continuous,
            ),
            (
                "all three",
                with_friction,
                Gains::BOOK_SIMULATION,
                SwingUp::Energy,
                SimConfig {
                    hold_steps: Some(4),
                    torque_limit: Some(1.5),
                    ..continuous
                },
            ),
        ];
        for (name, model, gains, swing, config) in cases {
            let start = State::new(0.0, 0.0, 0.0, 0.0);
            let sim = Simulation::new(model, supervisor(params, gains, swing), config, start);
            let (mut fast, mut portable) = (sim.clone(), sim);
            for _ in 0..30_000 {
                let (a, b) = (fast.step(), portable.step_portable());
                assert_eq!(a, b, "{name}");
                if a.is_err() {
                    break;
                }
            }
            let bits = |s: &Simulation| {
                let mut v = s.state().to_array().map(f64::to_bits).to_vec();
                v.extend([s.work(), s.dissipation(), s.peak_tau(), s.min_denominator()].map(f64::to_bits));
                v
            };
            assert_eq!(bits(&fast), bits(&portable), "{name}");
            assert!(fast.time() > 0.0, "{name}");
        }
    }

    /// One plain RK4 step under continuous feedback with the energy law: the
    /// denominators of (5.33) at the four stages.
    fn stage_denominators(law: &EnergySwingUp, model: &Model, x: State, dt: f64) -> [f64; 4] {
        let derivative = |y: State| {
            let terms = model.params.terms(&y);
            let tau = law.torque(0.0, &y, &terms);
            let a = model.accelerations(&y, &terms, tau);
            ([y.dq1, a.ddq1, y.dq2, a.ddq2], law.denominator(&y, &terms))
        };
        let shift =
            |k: [f64; 4], h: f64| State::new(x.q1 + h * k[0], x.dq1 + h * k[1], x.q2 + h * k[2], x.dq2 + h * k[3]);
        let (k1, d1) = derivative(x);
        let (k2, d2) = derivative(shift(k1, 0.5 * dt));
        let (k3, d3) = derivative(shift(k2, 0.5 * dt));
        let (_, d4) = derivative(shift(k3, dt));
        [d1, d2, d3, d4]
    }

    #[test]
    fn the_smallest_denominator_is_taken_at_every_stage() {
        let model = Model::new(Params::BOOK);
        let law = EnergySwingUp::new(model.params, Gains::BOOK_SIMULATION);
        let mut later_stage_lower = false;
        for x in [State::new(0.3, 6.0, 1.0, -9.0), State::new(0.3, -6.0, 1.0, 9.0)] {
            let mut sim = Simulation::new(model, law, SimConfig::default(), x);
            sim.step().expect("one step");
            let d = stage_denominators(&law, &model, x, sim.config.dt);
            let expected = d.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(
                (sim.min_denominator() - expected).abs() < 1e-12 * (1.0 + expected.abs()),
                "{} vs the stages' {d:?}",
                sim.min_denominator()
            );
            later_stage_lower |= expected < d[0] - 1e-9;
        }
        // In one of the two directions the denominator falls during the step, so the
        // first stage alone would report a larger value.
        assert!(later_stage_lower);
        // Under a hold the law runs at the sampling instants only.
        let x = State::new(0.3, 6.0, 1.0, -9.0);
        let config = SimConfig {
            hold_steps: Some(4),
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(model, law, config, x);
        for _ in 0..4 {
            sim.step().expect("a step");
        }
        assert_eq!(sim.min_denominator(), law.denominator(&x, &model.params.terms(&x)));
    }
}
