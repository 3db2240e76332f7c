//! Validating a scenario and building the pieces of a run from it.

use std::sync::Arc;

use nalgebra::{Matrix4, Vector4};

use super::{
    BalanceLaw, InertiaAbout, JointWord, Key, LevelMatrix, ParamsSection, Scenario, ScenarioError, SpeedWord, SwingLaw,
    TRAJECTORIES, TrackingGains,
};
use crate::control::{
    BalancerChoice, Controller, EnergySwingUp, Gains, LinearBalancer, LostRule, PflEnergy, PflSwingUp, Supervisor,
    SwingUp, SwitchRule, Trajectory, TrajectoryLaw, TvlqrWeights, lyapunov_matrix, solve_riccati,
};
use crate::model::{Model, ParamError, Params, Physical, Rotor, State};
use crate::sim::{Hardware, Joint, Motor, Pulse, Sensor, SimConfig, Simulation, SpeedSource};

/// Everything a run is built from, validated.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The simulated plant.
    pub model: Model,
    /// The controller's model of it (the supervisor's laws use it).
    pub control_params: Params,
    /// The sensors, the motor and the disturbances between them.
    pub hardware: Hardware,
    /// The supervisor: the swing-up law, the balancer and the switching rule.
    pub supervisor: Supervisor,
    /// The step, the hold and the torque limit.
    pub config: SimConfig,
    /// The initial state.
    pub initial: State,
    /// The simulated time, s.
    pub duration: f64,
}

impl Setup {
    /// A simulation of this setup, at t = 0 in the initial state.
    pub fn simulation(&self) -> Simulation {
        self.simulation_with(self.supervisor.clone())
    }

    /// A simulation of this setup driven by another controller (the supervisor left
    /// out): the same plant, sensors, motor, step and start. A law given from outside
    /// (Python) comes in here, sampled at the control instants where the setup's
    /// `sim.control_period` has them.
    pub fn simulation_with<C: Controller>(&self, controller: C) -> Simulation<C> {
        Simulation::with_hardware(
            self.model,
            self.control_params,
            self.hardware.clone(),
            controller,
            self.config,
            self.initial,
        )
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
            Key::FrictionCoulombShoulder => self.model.coulomb[0] = value,
            Key::FrictionCoulombElbow => self.model.coulomb[1] = value,
            Key::FrictionCoulombSteepness => self.model.coulomb_steepness = value,
            Key::SensorNoiseQ1 => self.hardware.sensor.noise[0] = value,
            Key::SensorNoiseQ2 => self.hardware.sensor.noise[1] = value,
            Key::SensorNoiseDq1 => self.hardware.sensor.noise[2] = value,
            Key::SensorNoiseDq2 => self.hardware.sensor.noise[3] = value,
            Key::ActuatorTorqueNoise => self.hardware.motor.torque_noise = value,
            Key::PlantSeed => self.hardware.seed = value.floor() as u32,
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
            | Key::SwingPflEnergyKpos
            | Key::SwingPflEnergyKvel
            | Key::SwingPflEnergyKen
            | Key::SwingPflEnergyKick
            | Key::SwingPflEnergyCatch
            | Key::SwingTrajectory
            | Key::TrackingGains
            | Key::TrackingSections
            | Key::TrackingQ1
            | Key::TrackingDq1
            | Key::TrackingQ2
            | Key::TrackingDq2
            | Key::TrackingR
            | Key::TrackingQfQ1
            | Key::TrackingQfDq1
            | Key::TrackingQfQ2
            | Key::TrackingQfDq2
            | Key::SwitchLyapunovLevel
            | Key::SwitchLevelMatrix
            | Key::BalanceLaw
            | Key::BalanceQ1
            | Key::BalanceDq1
            | Key::BalanceQ2
            | Key::BalanceDq2
            | Key::BalanceR
            | Key::SimDt
            | Key::SimControlPeriod
            | Key::InertiaAbout
            | Key::PlantTheta1
            | Key::PlantTheta2
            | Key::PlantTheta3
            | Key::PlantTheta4
            | Key::PlantTheta5
            | Key::PlantG
            | Key::PlantM1
            | Key::PlantM2
            | Key::PlantL1
            | Key::PlantL2
            | Key::PlantLc1
            | Key::PlantLc2
            | Key::PlantI1
            | Key::PlantI2
            | Key::PlantInertiaAbout
            | Key::PlantRotorInertia
            | Key::PlantGearRatio
            | Key::PlantScaleTheta1
            | Key::PlantScaleTheta2
            | Key::PlantScaleTheta3
            | Key::PlantScaleTheta4
            | Key::PlantScaleTheta5
            | Key::SwitchReswing
            | Key::SwitchLostQ1
            | Key::SwitchLostDq1
            | Key::SwitchLostQ2
            | Key::SwitchLostDq2
            | Key::SwitchLostLevel
            | Key::ActuatorResponse
            | Key::ActuatorTimeConstant
            | Key::SensorEncoderCounts
            | Key::SensorSpeed
            | Key::SensorSpeedCutoff
            | Key::SensorDelay
            | Key::DisturbancePulse => return false,
        }
        true
    }
}

/// Why a parameter set was refused: the parameters themselves, or the form.
enum Built {
    Param(ParamError),
    Invalid(ScenarioError),
}

impl From<ParamError> for Built {
    fn from(e: ParamError) -> Self {
        Built::Param(e)
    }
}

/// The parameters of a `[params]`-like section: its thetas (the missing ones from
/// `theta`, `g`), or its whole physical description; and the drawing lengths (from
/// `lengths` where given, else the thetas' defaults). `m1` names the section's first
/// physical key in messages.
fn params_of(
    p: &ParamsSection,
    theta: &[f64; 5],
    g: f64,
    lengths: Option<[f64; 2]>,
    m1: Key,
) -> Result<(Params, [f64; 2]), Built> {
    let physical = [p.m1, p.m2, p.lc1, p.lc2, p.i1, p.i2];
    let thetas = [p.theta1, p.theta2, p.theta3, p.theta4, p.theta5];
    let g = p.g.unwrap_or(g);
    let section = m1.name().split('.').next().unwrap_or("params");
    if physical.iter().any(Option::is_some) {
        if thetas.iter().any(Option::is_some) {
            return Err(Built::Invalid(invalid(
                section,
                "give either theta1..theta5 or the physical m1, m2, l1, l2, lc1, lc2, i1, i2, not both",
            )));
        }
        let need = |name: &str, v: Option<f64>| {
            v.ok_or_else(|| {
                Built::Invalid(invalid(
                    &format!("{section}.{name}"),
                    "missing: the physical form needs all of m1, m2, l1, l2, lc1, lc2, i1, i2 (setting one of m1, m2, lc1, lc2, i1, i2 replaces the thetas)",
                ))
            })
        };
        let mut phys = Physical {
            m1: need("m1", p.m1)?,
            m2: need("m2", p.m2)?,
            l1: need("l1", p.l1)?,
            l2: need("l2", p.l2)?,
            lc1: need("lc1", p.lc1)?,
            lc2: need("lc2", p.lc2)?,
            i1: need("i1", p.i1)?,
            i2: need("i2", p.i2)?,
            g,
        };
        if p.inertia_about == InertiaAbout::Joint {
            // About the joint, I = I_com + m lc^2 (parallel axes).
            for (name, i, m, lc) in [
                ("i1", &mut phys.i1, phys.m1, phys.lc1),
                ("i2", &mut phys.i2, phys.m2, phys.lc2),
            ] {
                let com = *i - m * lc * lc;
                if com <= 0.0 {
                    return Err(Built::Invalid(invalid(
                        &format!("{section}.{name}"),
                        format!(
                            "{i} kg m^2 about the joint is less than m lc^2 = {:.6e}: no link has that inertia",
                            m * lc * lc
                        ),
                    )));
                }
                *i = com;
            }
        }
        Ok((Params::from_physical(&phys)?, [phys.l1, phys.l2]))
    } else {
        let theta = [0, 1, 2, 3, 4].map(|i| thetas[i].unwrap_or(theta[i]));
        let params = Params::new(theta, g)?;
        let mut l = lengths.unwrap_or(params.default_lengths());
        for (i, given) in [p.l1, p.l2].into_iter().enumerate() {
            if let Some(given) = given {
                l[i] = given;
            }
        }
        Ok((params, l))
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
    pub(crate) fn check_ranges(&self) -> Result<(), ScenarioError> {
        for key in Key::numeric() {
            if let Some(v) = key.number(self) {
                key.check(v).map_err(|error| ScenarioError::Value {
                    key,
                    value: super::keys::short(v),
                    error,
                })?;
            }
        }
        // Text on one line, as `--set name=...` takes it: the name and description go
        // into report lines, legends and file headers.
        for key in [Key::Name, Key::Description] {
            if let super::Value::Text(text) = key.get(self)
                && text.chars().any(char::is_control)
            {
                return Err(ScenarioError::Value {
                    key,
                    value: format!("{text:?}"),
                    error: super::KeyError::NotOneValue(key),
                });
            }
        }
        Ok(())
    }

    /// The controller's model: the validated parameters of `[params]`, from thetas or
    /// from the physical description, with the drawing lengths.
    pub fn control_model(&self) -> Result<(Params, [f64; 2]), ScenarioError> {
        self.check_ranges()?;
        let b = Params::BOOK;
        params_of(&self.params, &b.theta, b.g, None, Key::M1).map_err(|e| match e {
            Built::Param(e) => ScenarioError::Params(e),
            Built::Invalid(e) => e,
        })
    }

    /// The simulated plant: `[plant]` where it differs from the controller's model
    /// (the model's thetas where it gives none), scaled by `[plant.scale]`, with the
    /// rotor and the friction, and the lengths it is drawn with.
    pub fn model(&self) -> Result<Model, ScenarioError> {
        let (control, control_lengths) = self.control_model()?;
        let plant = self.plant.params();
        let (params, lengths) = params_of(&plant, &control.theta, control.g, Some(control_lengths), Key::PlantM1)
            .map_err(|e| match e {
                Built::Param(e) => ScenarioError::PlantParams(e),
                Built::Invalid(e) => e,
            })?;
        let sc = &self.plant.scale;
        let scale = [sc.theta1, sc.theta2, sc.theta3, sc.theta4, sc.theta5];
        let params = if scale == [1.0; 5] {
            params
        } else {
            let mut theta = params.theta;
            for (t, f) in theta.iter_mut().zip(scale) {
                *t *= f;
            }
            Params::new(theta, params.g).map_err(ScenarioError::PlantParams)?
        };
        let mut model = Model::new(params);
        model.lengths = lengths;
        model.friction = [self.friction.shoulder, self.friction.elbow];
        model.coulomb = [self.friction.coulomb_shoulder, self.friction.coulomb_elbow];
        model.coulomb_steepness = self.friction.coulomb_steepness;
        model.rotor = Rotor {
            inertia: self.plant.rotor_inertia,
            gear_ratio: self.plant.gear_ratio,
        };
        let det = model.min_mass_determinant();
        if det <= 0.0 {
            return Err(invalid(
                Key::PlantRotorInertia.name(),
                format!(
                    "the plant's mass matrix is not positive definite with this rotor (smallest determinant {det:.3e})"
                ),
            ));
        }
        Ok(model)
    }

    /// The sensors, the motor's response and noise, the pulses and the seed, checked;
    /// `period` is the control period they run at.
    pub fn hardware(&self, period: f64) -> Result<Hardware, ScenarioError> {
        self.check_ranges()?;
        let se = &self.sensor;
        let counts = se.encoder_counts;
        if counts.fract() != 0.0 {
            return Err(invalid(
                Key::SensorEncoderCounts.name(),
                format!("{counts} is not a whole number of counts per revolution"),
            ));
        }
        let delay_periods = (se.delay / period).round();
        if (delay_periods * period - se.delay).abs() > 1e-9 * period.max(se.delay) {
            return Err(invalid(
                Key::SensorDelay.name(),
                format!(
                    "{} s must be a whole number of control periods ({} s: sim.control_period, or sim.dt when that is 0)",
                    se.delay, period
                ),
            ));
        }
        let a = &self.actuator;
        let response = if a.time_constant > 0.0 {
            if a.response != 1.0 {
                return Err(invalid(
                    Key::ActuatorTimeConstant.name(),
                    "give either actuator.response or actuator.time_constant, not both",
                ));
            }
            1.0 - (-period / a.time_constant).exp()
        } else {
            a.response
        };
        let mut pulses = Vec::with_capacity(self.disturbance.pulse.len());
        for (i, p) in self.disturbance.pulse.iter().enumerate() {
            let field = |name: &str| format!("disturbance.pulse[{}].{name}", i + 1);
            if !(p.t.is_finite() && p.t.abs() <= 1e12) {
                return Err(invalid(
                    &field("t"),
                    format!("{} is not a time in [-1e12, 1e12] s", p.t),
                ));
            }
            if !(p.width.is_finite() && p.width > 0.0 && p.width <= 1e6) {
                return Err(invalid(&field("width"), format!("{} must be in (0, 1e6] s", p.width)));
            }
            if !(p.amplitude.is_finite() && p.amplitude.abs() <= 1e6) {
                return Err(invalid(
                    &field("amplitude"),
                    format!("{} must be in [-1e6, 1e6] N m", p.amplitude),
                ));
            }
            pulses.push(Pulse {
                joint: match p.joint {
                    JointWord::Shoulder => Joint::Shoulder,
                    JointWord::Elbow => Joint::Elbow,
                },
                t: p.t,
                width: p.width,
                amplitude: p.amplitude,
            });
        }
        Ok(Hardware {
            sensor: Sensor {
                encoder_counts: counts as u32,
                speed: match se.speed {
                    SpeedWord::Measured => SpeedSource::Measured,
                    SpeedWord::Difference => SpeedSource::Difference,
                },
                speed_cutoff: se.speed_cutoff,
                noise: [se.noise_q1, se.noise_q2, se.noise_dq1, se.noise_dq2],
                delay_periods: delay_periods as u32,
            },
            motor: Motor {
                response,
                torque_noise: a.torque_noise,
            },
            pulses,
            seed: self.plant.seed.floor() as u32,
        })
    }

    /// kP, kD and kE of (5.21).
    pub fn gains(&self) -> Result<Gains, ScenarioError> {
        self.check_ranges()?;
        Ok(Gains {
            kp: self.gains.kp,
            kd: self.gains.kd,
            ke: self.gains.ke,
        })
    }

    /// The initial state `[initial]`.
    pub fn initial_state(&self) -> Result<State, ScenarioError> {
        self.check_ranges()?;
        let i = &self.initial;
        Ok(State::new(i.q1, i.dq1, i.q2, i.dq2))
    }

    pub(crate) fn balancer_choice(&self) -> BalancerChoice {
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

    /// The trajectory `swing.trajectory` names: a built-in one, or a file.
    pub fn trajectory(&self) -> Result<Trajectory, ScenarioError> {
        let file = &self.swing.trajectory;
        if file.is_empty() {
            return Err(invalid(
                Key::SwingTrajectory.name(),
                format!(
                    "swing.law = \"trajectory\" needs a trajectory: a built-in one ({}) or a CSV file's path",
                    TRAJECTORIES.map(|(n, _)| n).join(", ")
                ),
            ));
        }
        let owned;
        let text = match TRAJECTORIES.iter().find(|(n, _)| n == file) {
            Some((_, text)) => *text,
            None => {
                owned = std::fs::read_to_string(file).map_err(|e| ScenarioError::TrajectoryIo {
                    file: file.clone(),
                    message: e.to_string(),
                })?;
                owned.as_str()
            }
        };
        Trajectory::from_csv(text).map_err(|error| ScenarioError::Trajectory {
            file: file.clone(),
            error,
        })
    }

    /// The trajectory law of `swing.trajectory` and `[tracking]` on the controller's
    /// model `params`.
    fn trajectory_law(&self, params: &crate::model::Params) -> Result<TrajectoryLaw, ScenarioError> {
        let traj = self.trajectory()?;
        let tr = &self.tracking;
        if tr.sections.fract() != 0.0 {
            return Err(invalid(
                Key::TrackingSections.name(),
                format!(
                    "{} must be a whole number of sections (0: linear interpolation)",
                    tr.sections
                ),
            ));
        }
        let sections = tr.sections as usize;
        let fit = |e: crate::control::PiecewiseError| {
            invalid(
                Key::TrackingSections.name(),
                format!("{e}: give fewer sections, or 0 for linear interpolation"),
            )
        };
        match tr.gains {
            TrackingGains::File => TrajectoryLaw::with_file_gains(&traj, sections)
                .ok_or_else(|| {
                    invalid(
                        Key::TrackingGains.name(),
                        format!(
                            "{} has no gain columns K11..K14,K21..K24,k1,k2; use tracking.gains = \"tvlqr\"",
                            self.swing.trajectory
                        ),
                    )
                })?
                .map_err(fit),
            TrackingGains::Tvlqr => {
                let diag = [tr.qf_q1, tr.qf_dq1, tr.qf_q2, tr.qf_dq2];
                let qf = if diag.iter().all(|v| *v == 0.0) {
                    // By default the final cost is the top balancer's cost to go.
                    match self.balancer_choice() {
                        BalancerChoice::Riccati { q, r } => solve_riccati(&params.linearization(), &q, r)?.p,
                        BalancerChoice::Book | BalancerChoice::None => {
                            return Err(invalid(
                                Key::TrackingQfQ1.name(),
                                "the final cost defaults to the balancer's Riccati solution, and balance.law is not riccati: give tracking.qf_q1..qf_dq2",
                            ));
                        }
                    }
                } else {
                    Matrix4::from_diagonal(&Vector4::from(diag))
                };
                let weights = TvlqrWeights {
                    q: [tr.q1, tr.dq1, tr.q2, tr.dq2],
                    r: tr.r,
                    qf,
                };
                TrajectoryLaw::tvlqr(params, &traj, &weights, sections).map_err(fit)
            }
        }
    }

    /// Validates everything and builds the pieces of a run.
    pub fn setup(&self) -> Result<Setup, ScenarioError> {
        let model = self.model()?;
        let (params, _) = self.control_model()?;
        let energy = EnergySwingUp::new(params, self.gains()?);
        let swing = match self.swing.law {
            SwingLaw::Energy => SwingUp::Energy,
            SwingLaw::None => SwingUp::None,
            SwingLaw::Pfl => SwingUp::Pfl(PflSwingUp::new(params, self.swing.pfl_kp, self.swing.pfl_kd)),
            SwingLaw::PflEnergy => {
                // Its LQR from the balance weights (the published Q, R in the preset).
                let b = &self.balance;
                let ric = solve_riccati(&params.linearization(), &[b.q1, b.dq1, b.q2, b.dq2], b.r)?;
                let w = &self.swing;
                SwingUp::PflEnergy(PflEnergy {
                    params,
                    k: [w.pfl_energy_kpos, w.pfl_energy_kvel, w.pfl_energy_ken],
                    lqr_k: ric.k,
                    s: ric.p,
                    level: w.pfl_energy_catch,
                    kick: w.pfl_energy_kick,
                })
            }
            SwingLaw::Trajectory => SwingUp::Trajectory(Arc::new(self.trajectory_law(&params)?)),
        };
        let lin = params.linearization();
        // Energy PFL brings its own catch: no supervisor's balancer.
        let choice = match self.swing.law {
            SwingLaw::PflEnergy => BalancerChoice::None,
            SwingLaw::Energy | SwingLaw::Pfl | SwingLaw::Trajectory | SwingLaw::None => self.balancer_choice(),
        };
        let (balancer, q, r, riccati) = match choice {
            BalancerChoice::Riccati { q, r } => {
                let ric = solve_riccati(&lin, &q, r)?;
                (Some(LinearBalancer { k: ric.k }), q, r, Some(ric.p))
            }
            BalancerChoice::Book => (Some(LinearBalancer::BOOK), [1.0; 4], 1.0, None),
            BalancerChoice::None => (None, [1.0; 4], 1.0, None),
        };
        let s = &self.switch;
        let bounds = [s.q1, s.dq1, s.q2, s.dq2];
        let level = s.lyapunov_level;
        // The level set's matrix: the balancer's Lyapunov matrix, or (as the DFKI
        // platform's y'Sy catch) its LQR's Riccati solution.
        let level_matrix = |b: &LinearBalancer, key: Key| match s.level_matrix {
            LevelMatrix::Lyapunov => lyapunov_matrix(&lin, &b.k, &q, r).ok_or_else(|| {
                invalid(
                    key.name(),
                    "the balancer does not stabilize the linearization, so it has no quadratic Lyapunov function",
                )
            }),
            LevelMatrix::Riccati => riccati.ok_or_else(|| {
                invalid(
                    Key::SwitchLevelMatrix.name(),
                    "riccati needs the Riccati balancer (balance.law = riccati): the book's K has no Riccati solution",
                )
            }),
        };
        let lyapunov = match (level > 0.0, &balancer) {
            (true, Some(b)) => Some((level_matrix(b, Key::SwitchLyapunovLevel)?, level)),
            _ => None,
        };
        let lost = if s.reswing {
            let lost_bounds = [s.lost_q1, s.lost_dq1, s.lost_q2, s.lost_dq2];
            let keys = [
                Key::SwitchLostQ1,
                Key::SwitchLostDq1,
                Key::SwitchLostQ2,
                Key::SwitchLostDq2,
            ];
            for ((key, lost), inner) in keys.iter().zip(lost_bounds).zip(bounds) {
                if lost < inner {
                    return Err(invalid(
                        key.name(),
                        format!(
                            "{lost} must be at least the switching box's {inner}, or the balancer would give up the arm it has just caught"
                        ),
                    ));
                }
            }
            let lyapunov = match (s.lost_level > 0.0, &balancer) {
                (false, _) => None,
                (true, None) => None,
                (true, Some(b)) => {
                    if s.lost_level <= level {
                        return Err(invalid(
                            Key::SwitchLostLevel.name(),
                            format!("{} must be above switch.lyapunov_level = {level}", s.lost_level),
                        ));
                    }
                    Some((level_matrix(b, Key::SwitchLostLevel)?, s.lost_level))
                }
            };
            Some(LostRule {
                bounds: lost_bounds,
                lyapunov,
            })
        } else {
            None
        };
        let rule = SwitchRule { bounds, lyapunov, lost };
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
        // Sensors and a motor sample the controller every control period, or every step.
        let hardware = self.hardware(if period > 0.0 { period } else { dt })?;
        Ok(Setup {
            model,
            control_params: params,
            hardware,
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
