//! The general path of the simulator: a plain RK4 of the plant's full dynamics (its
//! own parameters, rotor and friction) with the controller sampled through the
//! sensors and the motor, and the disturbance pulses. The steps take it whenever the
//! loop is not the book's ideal one (see [`Simulation`]).

use super::{Divergence, Simulation, StepEvent, pulse_torques};
use crate::control::Controller;
use crate::model::State;

/// One stage of the general path's RK4.
struct GeneralDerivative {
    /// `(dq1, ddq1, dq2, ddq2)`.
    k: [f64; 4],
    /// The motor's torque.
    tau: f64,
    power: f64,
    dissipation: f64,
    disturbance_power: f64,
    friction_power: f64,
    denominator: Option<f64>,
}

impl<C: Controller> Simulation<C> {
    /// The derivative of the general path at a stage: the plant's full dynamics under
    /// the motor's torque (held, or the law at this stage on the true state) plus the
    /// pulses.
    #[inline(always)]
    fn general_derivative(&self, t: f64, y: &State, held: Option<f64>) -> GeneralDerivative {
        let terms = self.model.params.terms(y);
        let (tau, denominator) = match held {
            Some(tau) => (tau, None),
            None if self.control_params == self.model.params => self.control(t, y, &terms),
            None => self.control(t, y, &self.control_params.terms(y)),
        };
        let [p1, p2] = pulse_torques(&self.hardware.pulses, t);
        let friction = self.model.friction_torques(y);
        let a = self.model.accelerations_with_friction(&terms, [tau + p1, p2], friction);
        GeneralDerivative {
            k: [y.dq1, a.ddq1, y.dq2, a.ddq2],
            tau,
            power: y.dq1 * tau,
            dissipation: y.dq1 * y.dq1,
            disturbance_power: y.dq1 * p1 + y.dq2 * p2,
            friction_power: y.dq1 * friction[0] + y.dq2 * friction[1],
            denominator,
        }
    }

    /// One RK4 step of the general path (see [`Simulation`]).
    #[inline(always)]
    pub(super) fn step_general(&mut self) -> Result<StepEvent, Divergence> {
        if let Some(d) = &self.diverged {
            return Err(d.clone());
        }
        let dt = self.config.dt;
        let (t, x) = (self.t, self.state);
        let mut event = StepEvent::Continue;
        let held = self.control_period().map(|period| {
            if self.steps.is_multiple_of(period) {
                event = self.control_instant(self.steps / period, period, t, x, None);
            }
            self.held_tau
        });
        let shift = |k: &GeneralDerivative, h: f64| {
            State::new(
                x.q1 + h * k.k[0],
                x.dq1 + h * k.k[1],
                x.q2 + h * k.k[2],
                x.dq2 + h * k.k[3],
            )
        };
        let k1 = self.general_derivative(t, &x, held);
        let k2 = self.general_derivative(t + 0.5 * dt, &shift(&k1, 0.5 * dt), held);
        let k3 = self.general_derivative(t + 0.5 * dt, &shift(&k2, 0.5 * dt), held);
        let k4 = self.general_derivative(t + dt, &shift(&k3, dt), held);
        let ks = [&k1, &k2, &k3, &k4];
        for k in ks {
            self.min_denominator = lowest(self.min_denominator, k.denominator);
        }
        self.peak_tau = self.peak_tau.max(k1.tau.abs());
        let w = dt / 6.0;
        let sum = |f: fn(&GeneralDerivative) -> f64| f(&k1) + 2.0 * (f(&k2) + f(&k3)) + f(&k4);
        let next = State::new(
            x.q1 + w * sum(|k| k.k[0]),
            x.dq1 + w * sum(|k| k.k[1]),
            x.q2 + w * sum(|k| k.k[2]),
            x.dq2 + w * sum(|k| k.k[3]),
        );
        self.work += w * sum(|k| k.power);
        self.dissipation += w * sum(|k| k.dissipation);
        self.disturbance_work += w * sum(|k| k.disturbance_power);
        self.friction_loss += w * sum(|k| k.friction_power);
        self.steps += 1;
        let t_next = self.steps as f64 * dt;
        self.check_divergence(&next, t_next)?;
        self.t = t_next;
        // The ideal path's carried sines are stale now, should it take over again.
        self.trig = None;
        self.state = next;
        if let Some(changed) = self.after_general_step(t_next, next) {
            event = changed;
        }
        Ok(event)
    }

    /// Whether the controller is sampled (see [`Self::control_instant`]) and every how
    /// many steps (the general path's period; None: the law runs at every stage).
    pub fn control_period(&self) -> Option<u64> {
        self.is_sampled()
            .then(|| u64::from(self.config.hold_steps.unwrap_or(1)))
    }

    /// The `k`-th control instant of the general path, every `period` steps, at time
    /// `t` and true state `x`: measure, let the supervisor decide on what it reads,
    /// compute the law on the controller's model, drive the motor (the torque then
    /// held is [`Self::held_torque`]). The CPU lanes call it per lane, so that the
    /// stateful parts run the very code of the scalar step; they pass `trig_x`, `[sin
    /// q1, cos q1, sin q2, cos q2]` of `x` (which they need for the first stage anyway),
    /// taken where the law reads `x` itself: the same bits as the terms' own `sin_cos`.
    #[inline(always)]
    pub fn control_instant(&mut self, k: u64, period: u64, t: f64, x: State, trig_x: Option<[f64; 4]>) -> StepEvent {
        let mut event = StepEvent::Continue;
        let seen = if self.hardware.sensor.is_exact() {
            x
        } else {
            let m = self
                .instruments
                .measure(&self.hardware, k, period as f64 * self.config.dt, x);
            if self.controller.after_step(t, &m) {
                event = self.mode_changed(t, x);
            }
            m
        };
        let terms = match trig_x {
            Some(trig) if self.hardware.sensor.is_exact() => self.control_params.terms_with_trig(&seen, trig),
            _ => self.control_params.terms(&seen),
        };
        let (desired, d) = self.controller.torque_and_denominator(t, &seen, &terms);
        self.min_denominator = lowest(self.min_denominator, d);
        self.held_tau = self
            .instruments
            .actuate(&self.hardware, k, desired, self.config.torque_limit);
        event
    }

    /// The torque held since the last control instant.
    pub fn held_torque(&self) -> f64 {
        self.held_tau
    }

    /// The law's saturated torque at a stage of the general path under continuous
    /// control, on the controller's own model, its denominator of (5.33) taken into the
    /// smallest so far (the stages in order, as `step_general` takes them); `trig` is
    /// `[sin q1, cos q1, sin q2, cos q2]` of `y` (the same bits as the terms' own
    /// `sin_cos`).
    #[inline(always)]
    pub fn continuous_control(&mut self, t: f64, y: &State, trig: [f64; 4]) -> f64 {
        let (tau, denominator) = self.control(t, y, &self.control_params.terms_with_trig(y, trig));
        self.min_denominator = lowest(self.min_denominator, denominator);
        tau
    }

    /// After a step of the general path to `next` at `t_next`: with exact sensors the
    /// supervisor decides on the true state (the event of its change, if it made one).
    #[inline(always)]
    pub fn after_general_step(&mut self, t_next: f64, next: State) -> Option<StepEvent> {
        (self.hardware.sensor.is_exact() && self.controller.after_step(t_next, &next))
            .then(|| self.mode_changed(t_next, next))
    }
}

/// The smaller of a running minimum and a denominator, where there is one (a NaN never
/// replaces a number).
#[inline(always)]
pub(super) fn lowest(m: f64, d: Option<f64>) -> f64 {
    match d {
        Some(d) if d < m => d,
        _ => m,
    }
}
