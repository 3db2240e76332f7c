//! Validating a scenario and building the pieces of a run from it.

use super::{BalanceLaw, Key, Scenario, ScenarioError, SwingLaw};
use crate::control::{
    BalancerChoice, EnergySwingUp, Gains, LinearBalancer, PflSwingUp, Supervisor, SwingUp, SwitchRule, lyapunov_matrix,
    solve_riccati,
};
use crate::model::{Model, Params, Physical, State};
use crate::sim::{SimConfig, Simulation};

/// Everything a run is built from, validated.
#[derive(Debug, Clone)]
pub struct Setup {
    pub model: Model,
    pub supervisor: Supervisor,
    pub config: SimConfig,
    pub initial: State,
    pub duration: f64,
}

impl Setup {
    pub fn simulation(&self) -> Simulation {
        Simulation::new(self.model, self.supervisor, self.config, self.initial)
    }

    /// Sets a key that the setup holds as it is, exactly as [`Scenario::setup`] of the
    /// scenario with that value would (the value already checked against the key's
    /// range). False for a key that changes what the setup derives (the model, the
    /// balancer and its Riccati solution, the step and hold, the Lyapunov level): that
    /// needs a new `setup()`.
    pub fn patch(&mut self, key: Key, value: f64) -> bool {
        let sup = &mut self.supervisor;
        match key {
            Key::GainsKp => sup.energy.gains.kp = value,
            Key::GainsKd => sup.energy.gains.kd = value,
            Key::GainsKe => sup.energy.gains.ke = value,
            Key::InitialQ1 => self.initial.q1 = value,
            Key::InitialDq1 => self.initial.dq1 = value,
            Key::InitialQ2 => self.initial.q2 = value,
            Key::InitialDq2 => self.initial.dq2 = value,
            Key::FrictionShoulder => self.model.friction[0] = value,
            Key::FrictionElbow => self.model.friction[1] = value,
            Key::SwitchQ1 => sup.rule.bounds[0] = value,
            Key::SwitchDq1 => sup.rule.bounds[1] = value,
            Key::SwitchQ2 => sup.rule.bounds[2] = value,
            Key::SwitchDq2 => sup.rule.bounds[3] = value,
            Key::ActuatorTorqueLimit => self.config.torque_limit = (value > 0.0).then_some(value),
            Key::SimDuration => self.duration = value,
            // Unused by the energy law, as `setup()` ignores them then.
            Key::SwingPflKp => {
                if let SwingUp::Pfl(p) = &mut sup.swing {
                    p.kp = value;
                }
            }
            Key::SwingPflKd => {
                if let SwingUp::Pfl(p) = &mut sup.swing {
                    p.kd = value;
                }
            }
            Key::Name
            | Key::Description
            | Key::Theta1
            | Key::Theta2
            | Key::Theta3
            | Key::Theta4
            | Key::Theta5
            | Key::G
            | Key::M1
            | Key::M2
            | Key::L1
            | Key::L2
            | Key::Lc1
            | Key::Lc2
            | Key::I1
            | Key::I2
            | Key::SwingLaw
            | Key::SwitchLyapunovLevel
            | Key::BalanceLaw
            | Key::BalanceQ1
            | Key::BalanceDq1
            | Key::BalanceQ2
            | Key::BalanceDq2
            | Key::BalanceR
            | Key::SimDt
            | Key::SimControlPeriod => return false,
        }
        true
    }
}

fn invalid(key: &str, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        key: key.to_string(),
        message: message.into(),
    }
}

impl Scenario {
    /// Every number of the scenario within its key's range (values from a file are
    /// checked as `--set` checks them).
    pub fn check_ranges(&self) -> Result<(), ScenarioError> {
        for key in Key::numeric() {
            if let Some(v) = key.number(self) {
                key.check(v).map_err(|error| ScenarioError::Value {
                    key,
                    value: super::keys::short(v),
                    error,
                })?;
            }
        }
        Ok(())
    }

    /// The validated parameters, from thetas or from the physical description.
    pub fn model(&self) -> Result<Model, ScenarioError> {
        self.check_ranges()?;
        let p = &self.params;
        let physical = [p.m1, p.m2, p.lc1, p.lc2, p.i1, p.i2];
        let thetas = [p.theta1, p.theta2, p.theta3, p.theta4, p.theta5];
        let g = p.g.unwrap_or(Params::BOOK.g);
        let mut model = if physical.iter().any(Option::is_some) {
            if thetas.iter().any(Option::is_some) {
                return Err(invalid(
                    "params",
                    "give either theta1..theta5 or the physical m1, m2, l1, l2, lc1, lc2, i1, i2, not both",
                ));
            }
            let need = |key: Key, v: Option<f64>| {
                v.ok_or_else(|| {
                    invalid(
                        key.name(),
                        "missing: the physical form needs all of m1, m2, l1, l2, lc1, lc2, i1, i2 (setting one of m1, m2, lc1, lc2, i1, i2 replaces the thetas)",
                    )
                })
            };
            let phys = Physical {
                m1: need(Key::M1, p.m1)?,
                m2: need(Key::M2, p.m2)?,
                l1: need(Key::L1, p.l1)?,
                l2: need(Key::L2, p.l2)?,
                lc1: need(Key::Lc1, p.lc1)?,
                lc2: need(Key::Lc2, p.lc2)?,
                i1: need(Key::I1, p.i1)?,
                i2: need(Key::I2, p.i2)?,
                g,
            };
            let mut m = Model::new(Params::from_physical(&phys)?);
            m.lengths = [phys.l1, phys.l2];
            m
        } else {
            let b = Params::BOOK.theta;
            let theta = [
                p.theta1.unwrap_or(b[0]),
                p.theta2.unwrap_or(b[1]),
                p.theta3.unwrap_or(b[2]),
                p.theta4.unwrap_or(b[3]),
                p.theta5.unwrap_or(b[4]),
            ];
            let mut m = Model::new(Params::new(theta, g)?);
            for (i, l) in [p.l1, p.l2].into_iter().enumerate() {
                if let Some(l) = l {
                    m.lengths[i] = l;
                }
            }
            m
        };
        model.friction = [self.friction.shoulder, self.friction.elbow];
        Ok(model)
    }

    pub fn gains(&self) -> Result<Gains, ScenarioError> {
        self.check_ranges()?;
        Ok(Gains {
            kp: self.gains.kp,
            kd: self.gains.kd,
            ke: self.gains.ke,
        })
    }

    pub fn initial_state(&self) -> Result<State, ScenarioError> {
        self.check_ranges()?;
        let i = &self.initial;
        Ok(State::new(i.q1, i.dq1, i.q2, i.dq2))
    }

    pub fn balancer_choice(&self) -> BalancerChoice {
        let b = &self.balance;
        match b.law {
            BalanceLaw::Riccati => BalancerChoice::Riccati {
                q: [b.q1, b.dq1, b.q2, b.dq2],
                r: b.r,
            },
            BalanceLaw::Book => BalancerChoice::Book,
            BalanceLaw::None => BalancerChoice::None,
        }
    }

    /// Validates everything and builds the pieces of a run.
    pub fn setup(&self) -> Result<Setup, ScenarioError> {
        let model = self.model()?;
        let params = model.params;
        let energy = EnergySwingUp::new(params, self.gains()?);
        let swing = match self.swing.law {
            SwingLaw::Energy => SwingUp::Energy,
            SwingLaw::Pfl => SwingUp::Pfl(PflSwingUp::new(params, self.swing.pfl_kp, self.swing.pfl_kd)),
        };
        let lin = params.linearization();
        let (balancer, q, r) = match self.balancer_choice() {
            BalancerChoice::Riccati { q, r } => {
                let ric = solve_riccati(&lin, &q, r)?;
                (Some(LinearBalancer { k: ric.k }), q, r)
            }
            BalancerChoice::Book => (Some(LinearBalancer::BOOK), [1.0; 4], 1.0),
            BalancerChoice::None => (None, [1.0; 4], 1.0),
        };
        let s = &self.switch;
        let bounds = [s.q1, s.dq1, s.q2, s.dq2];
        let level = s.lyapunov_level;
        let lyapunov = match (level > 0.0, &balancer) {
            (true, Some(b)) => Some((
                lyapunov_matrix(&lin, &b.k, &q, r).ok_or_else(|| {
                    invalid(
                        Key::SwitchLyapunovLevel.name(),
                        "the balancer does not stabilize the linearization, so it has no quadratic Lyapunov function",
                    )
                })?,
                level,
            )),
            _ => None,
        };
        let rule = SwitchRule { bounds, lyapunov };
        let dt = self.sim.dt;
        let period = self.sim.control_period;
        let hold_steps = if period > 0.0 {
            let n = (period / dt).round();
            if n < 1.0 || ((n * dt - period).abs() > 1e-9 * period.max(dt)) {
                return Err(invalid(
                    Key::SimControlPeriod.name(),
                    format!("{period} s must be a whole multiple of sim.dt = {dt} s (or 0 for continuous feedback)"),
                ));
            }
            Some(n as u32)
        } else {
            None
        };
        let limit = self.actuator.torque_limit;
        let config = SimConfig {
            dt,
            hold_steps,
            torque_limit: (limit > 0.0).then_some(limit),
        };
        Ok(Setup {
            model,
            supervisor: Supervisor::new(energy, swing, balancer, rule),
            config,
            initial: self.initial_state()?,
            duration: self.sim.duration,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Patching a setup gives what `setup()` of the changed scenario gives.
    #[test]
    fn a_patched_setup_is_the_setup_of_the_changed_scenario() {
        for preset in ["book-sim", "pfl"] {
            let base = Scenario::preset(preset).expect("preset");
            let setup = base.setup().expect("valid");
            for key in Key::numeric() {
                let Some(range) = key.range() else { continue };
                let v = if range.contains(0.37) { 0.37 } else { range.max };
                let mut patched = setup.clone();
                if !patched.patch(key, v) {
                    continue;
                }
                let mut changed = base.clone();
                changed.set_number(key, v).expect("in range");
                let direct = changed.setup().expect("valid");
                assert_eq!(format!("{patched:?}"), format!("{direct:?}"), "{preset}: {key}");
            }
        }
    }
}
