//! The theory's conditions for a scenario, and the report of a finished run, in words.

use std::fmt::Write;

use nalgebra::Complex;

use crate::control::{BalancerChoice, Condition, Controller, SwingUp};
use crate::model::{Params, State, controllable};
use crate::scenario::{Scenario, Setup};
use crate::sim::{Motor, Sensor, SimConfig, Simulation, SpeedSource};

/// What the theory says about a scenario before it runs.
#[derive(Debug, Clone)]
pub struct Conditions {
    /// (5.29): no singularity of the energy law.
    pub singularity_free: Condition,
    /// (5.30)-(5.32): V(0) < kE c^2 / 2 keeps the motion away from the other equilibria.
    pub region: Condition,
    /// What (5.32) promises for this start, given every assumption behind it.
    pub region_verdict: RegionVerdict,
    /// Whether `(A, B)` of the linearization is controllable (section 5.4).
    pub controllable: bool,
    /// V(0).
    pub lyapunov0: f64,
    /// `E~(0) = E(0) - E_top`, J.
    pub energy_error0: f64,
    /// The balancing gain and the closed loop's eigenvalues (None: no balancer).
    pub balancer: Option<([f64; 4], Vec<Complex<f64>>)>,
    /// The swing-up is the energy law (5.33), which the conditions are about.
    pub energy_law: bool,
    /// A law with its own catch (Energy PFL): its LQR gain and level.
    pub own_catch: Option<([f64; 4], f64)>,
}

impl Conditions {
    /// The theory's conditions are on the controller's model (`setup.control_params`):
    /// it is what the laws were derived and tuned for; the plant may differ from it.
    pub fn of(setup: &Setup) -> Conditions {
        let params = setup.control_params;
        let lin = params.linearization();
        let energy = setup.supervisor.energy;
        let x0 = setup.initial;
        let balancer = setup
            .supervisor
            .balancer
            .map(|b| (b.k, b.closed_loop_eigenvalues(&lin)));
        let singularity_free = energy.singularity_free();
        let region = energy.region(&x0);
        let region_verdict = if region.holds() {
            let failing = failing_assumptions(setup, singularity_free);
            if failing.is_empty() {
                RegionVerdict::Guaranteed
            } else {
                RegionVerdict::NotGuaranteed(failing)
            }
        } else {
            RegionVerdict::Outside
        };
        Conditions {
            singularity_free,
            region,
            region_verdict,
            controllable: controllable(&lin),
            lyapunov0: energy.lyapunov(&x0, params.energy(&x0)),
            energy_error0: params.energy(&x0) - params.energy_top(),
            balancer,
            energy_law: setup.supervisor.swing == SwingUp::Energy,
            own_catch: match &setup.supervisor.swing {
                SwingUp::PflEnergy(p) => Some((p.lqr_k, p.level)),
                SwingUp::Energy | SwingUp::Pfl(_) | SwingUp::Trajectory(_) | SwingUp::None => None,
            },
        }
    }
}

/// An assumption behind (5.32)'s promise that fails: the proof takes dV/dt = -dq1^2
/// (5.26), which needs the law (5.33) defined (5.29), applied exactly as computed (no
/// saturation), at every instant (continuous feedback), to the exact state, on the
/// plant it was derived for (no model error, no unmodelled friction, no disturbance),
/// and a supervisor that switches once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Assumption {
    /// (5.29) is broken: the law can divide by zero.
    SingularityFree,
    /// The plant's thetas or g differ from the controller's model: the largest
    /// relative difference.
    ModelError(f64),
    /// The plant's motor has a rotor inertia (kg m^2), which the five thetas cannot hold.
    RotorInertia(f64),
    /// The torque is saturated at this many N m.
    TorqueLimit(f64),
    /// The control is held over this many seconds (zero-order hold).
    SampledControl(f64),
    /// The swing-up law is not the energy law (5.33).
    EnergyLaw,
    /// Viscous joint friction (N m s/rad) that the law does not model.
    Friction([f64; 2]),
    /// Coulomb joint friction (N m) that the law does not model.
    CoulombFriction([f64; 2]),
    /// The controller reads its sensors, not the exact state.
    Sensor(Sensor),
    /// The motor does not make the torque asked for (its response, its noise).
    Motor(Motor),
    /// This many torque pulses disturb the plant.
    Pulses(usize),
    /// The supervisor may fall back to the swing-up (`switch.reswing`).
    Reswing,
}

impl std::fmt::Display for Assumption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Assumption::SingularityFree => write!(f, "(5.29) broken"),
            Assumption::ModelError(e) => {
                write!(f, "a plant up to {:.3}% off the controller's model", e * 100.0)
            }
            Assumption::RotorInertia(ir) => write!(f, "a rotor inertia of {ir:e} kg m^2 the model lacks"),
            Assumption::TorqueLimit(limit) => write!(f, "torque limit of {limit} N m"),
            // Rounded to the nanosecond: hold steps times dt, e.g. 3 x 0.001, is not exact.
            Assumption::SampledControl(period) => {
                write!(f, "sampled control every {} s", (period * 1e9).round() / 1e9)
            }
            Assumption::EnergyLaw => write!(f, "the swing law is not the energy law"),
            Assumption::Friction([b1, b2]) => write!(f, "joint friction {b1}, {b2} N m s/rad the law does not model"),
            Assumption::CoulombFriction([c1, c2]) => {
                write!(f, "Coulomb friction {c1}, {c2} N m the law does not model")
            }
            Assumption::Sensor(sensor) => write!(f, "measured state ({})", sensor_text(sensor)),
            Assumption::Motor(motor) => {
                let mut parts = Vec::new();
                if motor.response != 1.0 {
                    parts.push(format!("response k = {}", motor.response));
                }
                if motor.torque_noise != 0.0 {
                    parts.push(format!("torque noise {} N m", motor.torque_noise));
                }
                write!(f, "a motor with {}", parts.join(", "))
            }
            Assumption::Pulses(n) => write!(f, "{n} torque pulse(s)"),
            Assumption::Reswing => write!(f, "the swing-up may take over again (reswing)"),
        }
    }
}

/// What a sensor does to the state, in words.
fn sensor_text(s: &Sensor) -> String {
    let mut parts = Vec::new();
    if s.encoder_counts > 0 {
        parts.push(format!("{} counts/rev", s.encoder_counts));
    }
    if s.speed == SpeedSource::Difference {
        parts.push(if s.speed_cutoff > 0.0 {
            format!("speeds by difference, low-pass {} Hz", s.speed_cutoff)
        } else {
            "speeds by difference".to_string()
        });
    }
    if s.noise != [0.0; 4] {
        let [q1, q2, dq1, dq2] = s.noise;
        parts.push(format!("noise {q1}, {q2} rad, {dq1}, {dq2} rad/s"));
    }
    if s.delay_periods > 0 {
        parts.push(format!("delay of {} period(s)", s.delay_periods));
    }
    parts.join(", ")
}

/// The largest relative difference between the plant's thetas and g and the model's.
fn model_error(plant: &Params, model: &Params) -> f64 {
    let pairs = plant.theta.iter().zip(&model.theta).chain([(&plant.g, &model.g)]);
    pairs.map(|(p, m)| ((p - m) / m).abs()).fold(0.0, f64::max)
}

/// The assumptions behind (5.32) that `setup` breaks, in the order of [`Assumption`].
fn failing_assumptions(setup: &Setup, singularity_free: Condition) -> Vec<Assumption> {
    let SimConfig {
        dt,
        hold_steps,
        torque_limit,
    } = setup.config;
    let plant = &setup.model;
    let hardware = &setup.hardware;
    let mut failing = Vec::new();
    if !singularity_free.holds() {
        failing.push(Assumption::SingularityFree);
    }
    if plant.params != setup.control_params {
        failing.push(Assumption::ModelError(model_error(
            &plant.params,
            &setup.control_params,
        )));
    }
    if plant.rotor.inertia != 0.0 {
        failing.push(Assumption::RotorInertia(plant.rotor.inertia));
    }
    if let Some(limit) = torque_limit {
        failing.push(Assumption::TorqueLimit(limit));
    }
    match hold_steps {
        Some(n) => failing.push(Assumption::SampledControl(f64::from(n) * dt)),
        // A sensor or a motor samples the controller at every step.
        None if hardware.is_sampled() => failing.push(Assumption::SampledControl(dt)),
        None => {}
    }
    if setup.supervisor.swing != SwingUp::Energy {
        failing.push(Assumption::EnergyLaw);
    }
    if plant.friction.iter().any(|b| *b != 0.0) {
        failing.push(Assumption::Friction(plant.friction));
    }
    if plant.coulomb.iter().any(|c| *c != 0.0) {
        failing.push(Assumption::CoulombFriction(plant.coulomb));
    }
    if !hardware.sensor.is_exact() {
        failing.push(Assumption::Sensor(hardware.sensor));
    }
    if !hardware.motor.is_ideal() {
        failing.push(Assumption::Motor(hardware.motor));
    }
    if !hardware.pulses.is_empty() {
        failing.push(Assumption::Pulses(hardware.pulses.len()));
    }
    if setup.supervisor.rule.lost.is_some() {
        failing.push(Assumption::Reswing);
    }
    failing
}

/// What (5.32) promises for a start.
#[derive(Debug, Clone, PartialEq)]
pub enum RegionVerdict {
    /// V(0) < kE c^2 / 2 and every assumption holds: |E~| < c for all time.
    Guaranteed,
    /// V(0) < kE c^2 / 2, but these assumptions fail, so nothing is promised.
    NotGuaranteed(Vec<Assumption>),
    /// V(0) >= kE c^2 / 2: outside the (conservative) region.
    Outside,
}

impl RegionVerdict {
    /// The failing assumptions, joined for a sentence (empty when there are none).
    pub(crate) fn failing_text(&self) -> String {
        match self {
            RegionVerdict::NotGuaranteed(failing) => {
                failing.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")
            }
            _ => String::new(),
        }
    }

    /// What the verdict means, in a sentence: the promise of (5.32) for this start.
    pub fn sentence(&self) -> String {
        match self {
            RegionVerdict::Guaranteed => "V(0) < kE c^2/2: the energy stays in the safe band for all time.".to_string(),
            RegionVerdict::NotGuaranteed(_) => format!(
                "V(0) < kE c^2/2 but not guaranteed: {} (5.32 assumes none of these).",
                self.failing_text()
            ),
            RegionVerdict::Outside => {
                "V(0) >= kE c^2/2: the start is outside the guaranteed region (it is conservative; the swing-up may still work)."
                    .to_string()
            }
        }
    }
}

fn fmt_state(x: &State) -> String {
    format!(
        "q1 = {:.4}, dq1 = {:.4}, q2 = {:.4} (wrapped {:.4}), dq2 = {:.4}",
        x.q1,
        x.dq1,
        x.q2,
        crate::model::wrap_angle(x.q2),
        x.dq2
    )
}

fn fmt_eigs(e: &[Complex<f64>]) -> String {
    e.iter()
        .map(|l| {
            if l.im.abs() < 1e-9 {
                format!("{:.3}", l.re)
            } else {
                format!("{:.3}{:+.3}i", l.re, l.im)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The report `pendubot simulate` prints.
pub fn report(scenario: &Scenario, setup: &Setup, sim: &Simulation) -> String {
    Report { scenario, setup, sim }.to_string()
}

/// The report as text (each line's error, none into a `String`, goes back to the caller).
struct Report<'a> {
    scenario: &'a Scenario,
    setup: &'a Setup,
    sim: &'a Simulation,
}

impl std::fmt::Display for Report<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write_report(f, self.scenario, self.setup, self.sim)
    }
}

fn write_report(s: &mut impl Write, scenario: &Scenario, setup: &Setup, sim: &Simulation) -> std::fmt::Result {
    let c = Conditions::of(setup);
    // The controller's model; the plant is `setup.model`.
    let p = setup.control_params;
    let plant = &setup.model;
    let name = if scenario.name.is_empty() {
        "(unnamed)"
    } else {
        &scenario.name
    };
    writeln!(s, "scenario        {name}")?;
    if !scenario.description.is_empty() {
        writeln!(s, "                {}", scenario.description)?;
    }
    let t = p.theta;
    writeln!(
        s,
        "parameters      theta = ({}, {}, {}, {}, {}), g = {}",
        t[0], t[1], t[2], t[3], t[4], p.g
    )?;
    // The plant, where it is not the model the controller has.
    if plant.params != p {
        let t = plant.params.theta;
        writeln!(
            s,
            "plant           theta = ({}, {}, {}, {}, {}), g = {} (the controller's model is the line above)",
            t[0], t[1], t[2], t[3], t[4], plant.params.g
        )?;
    }
    if plant.rotor.inertia != 0.0 {
        writeln!(
            s,
            "plant rotor     Ir = {:e} kg m^2, gear ratio {}",
            plant.rotor.inertia, plant.rotor.gear_ratio
        )?;
    }
    if plant.friction != [0.0; 2] || plant.coulomb != [0.0; 2] {
        writeln!(
            s,
            "plant friction  viscous {}, {} N m s/rad; Coulomb {}, {} N m (k = {} s/rad)",
            plant.friction[0], plant.friction[1], plant.coulomb[0], plant.coulomb[1], plant.coulomb_steepness
        )?;
    }
    let g = setup.supervisor.energy.gains;
    let law = match &setup.supervisor.swing {
        SwingUp::Energy => format!("energy (5.33), kP = {}, kD = {}, kE = {}", g.kp, g.kd, g.ke),
        SwingUp::Pfl(pfl) => format!(
            "Spong's PFL, kp = {}, kd = {} (V uses kP = {}, kD = {}, kE = {})",
            pfl.kp, pfl.kd, g.kp, g.kd, g.ke
        ),
        SwingUp::PflEnergy(pe) => format!(
            "Energy PFL (DFKI), k = ({}, {}, {}), its LQR K = ({:.4}, {:.4}, {:.4}, {:.4}) where y'Sy <= {}",
            pe.k[0], pe.k[1], pe.k[2], pe.lqr_k[0], pe.lqr_k[1], pe.lqr_k[2], pe.lqr_k[3], pe.level
        ),
        SwingUp::None => format!(
            "none: no torque while swinging, the passive pendubot (V uses kP = {}, kD = {}, kE = {})",
            g.kp, g.kd, g.ke
        ),
        SwingUp::Trajectory(law) => {
            let tr = &scenario.tracking;
            let gains = match tr.gains {
                crate::scenario::TrackingGains::File => "the file's gains".to_string(),
                crate::scenario::TrackingGains::Tvlqr => {
                    let qf = [tr.qf_q1, tr.qf_dq1, tr.qf_q2, tr.qf_dq2];
                    let qf = if qf.iter().all(|v| *v == 0.0) {
                        "the balancer's Riccati P".to_string()
                    } else {
                        format!("diag({}, {}, {}, {})", qf[0], qf[1], qf[2], qf[3])
                    };
                    format!(
                        "TVLQR, Q = diag({}, {}, {}, {}), R = {}, Qf = {qf}",
                        tr.q1, tr.dq1, tr.q2, tr.dq2, tr.r
                    )
                }
            };
            format!(
                "trajectory {}, {} s, tracked with {gains}; its final point after {} s",
                scenario.swing.trajectory,
                law.end(),
                law.end()
            )
        }
    };
    writeln!(s, "swing-up        {law}")?;
    match (&c.balancer, scenario.balancer_choice()) {
        (Some((k, eig)), choice) => {
            let what = match choice {
                BalancerChoice::Riccati { q, r } => {
                    format!("Riccati LQR, Q = diag({}, {}, {}, {}), R = {r}", q[0], q[1], q[2], q[3])
                }
                _ => "the book's gains, sign-corrected".to_string(),
            };
            writeln!(s, "balancer        {what}")?;
            writeln!(
                s,
                "                tau = -K e, K = [{:.4}, {:.4}, {:.4}, {:.4}]; eigenvalues of A - BK: {}",
                k[0],
                k[1],
                k[2],
                k[3],
                fmt_eigs(eig)
            )?;
        }
        (None, _) if !c.energy_law => {
            writeln!(s, "balancer        its own: the law's LQR catch (see swing-up)")?;
        }
        (None, _) => {
            writeln!(s, "balancer        none: the swing-up runs for the whole duration")?;
        }
    }
    writeln!(s, "conditions")?;
    if !c.energy_law {
        writeln!(
            s,
            "  (the swing-up is not the energy law: (5.29) and (5.32) below are about (5.33) and its V, which the report still shows)"
        )?;
    }
    let sf = c.singularity_free;
    writeln!(
        s,
        "  (5.29) no singularity      {}: kD/kE = {:.4} {} 2 (theta4 + theta5) g theta1 = {:.4}",
        if sf.holds() { "holds" } else { "FAILS" },
        sf.lhs,
        if sf.holds() { ">" } else { "<=" },
        sf.rhs
    )?;
    let r = c.region;
    let (verdict, note) = match &c.region_verdict {
        RegionVerdict::Guaranteed => ("guaranteed", String::new()),
        RegionVerdict::NotGuaranteed(_) => ("not guaranteed", format!(", but {}", c.region_verdict.failing_text())),
        RegionVerdict::Outside => (
            "fails",
            " (the region is conservative: the swing-up may still succeed)".to_string(),
        ),
    };
    writeln!(
        s,
        "  (5.32) V(0) < kE c^2 / 2   {verdict}: V(0) = {:.4} {} {:.4}{note}",
        r.rhs,
        if r.holds() { "<" } else { ">=" },
        r.lhs,
    )?;
    writeln!(
        s,
        "  (A, B) controllable        {}",
        if c.controllable { "yes" } else { "NO" }
    )?;
    writeln!(s, "V(0)            {:.6}", c.lyapunov0)?;
    writeln!(s, "E(0) - E_top    {:.6}", c.energy_error0)?;
    match sim.switched() {
        Some((t, x)) => {
            writeln!(s, "switched        at t = {t:.3} s, {}", fmt_state(&x))?;
        }
        None => {
            writeln!(s, "switched        never")?;
        }
    }
    if let Some(d) = sim.diverged() {
        writeln!(s, "DIVERGED        {d}")?;
    }
    let x = sim.state();
    // V is the controller's function (its model); E is the plant's energy.
    let terms = p.terms(&x);
    writeln!(
        s,
        "final           t = {:.3} s, mode {}, {}",
        sim.time(),
        sim.controller.mode().as_str(),
        fmt_state(&x)
    )?;
    let energy = if plant.is_book_form() && plant.params == p {
        terms.energy
    } else {
        plant.energy(&x)
    };
    writeln!(s, "final E - E_top {:.6e}", energy - plant.params.energy_top())?;
    writeln!(s, "final V         {:.6e}", sim.controller.lyapunov(&x, &terms))?;
    if setup.supervisor.rule.lost.is_some() {
        writeln!(
            s,
            "reswings        {} (times the balancer lost the arm and the swing-up took over)",
            sim.reswings()
        )?;
    }
    if !setup.hardware.pulses.is_empty() {
        writeln!(s, "pulse work      {:.6} J", sim.disturbance_work())?;
    }
    if plant.friction != [0.0; 2] || plant.coulomb != [0.0; 2] {
        writeln!(s, "friction loss   {:.6} J", sim.friction_loss())?;
    }
    writeln!(s, "peak |tau|      {:.4} N m", sim.peak_tau())?;
    if sim.min_denominator().is_finite() {
        let note = if sim.min_denominator() > 0.0 {
            "it stayed positive"
        } else {
            "it crossed zero: the law was singular, as (5.29) warns"
        };
        writeln!(
            s,
            "min denominator {:.6} (the smallest seen, of (5.33); {note})",
            sim.min_denominator()
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn conditions(preset: &str, set: &[&str]) -> Conditions {
        let mut scenario = Scenario::preset(preset).expect("preset");
        for assignment in set {
            scenario.set(assignment).expect("valid --set");
        }
        Conditions::of(&scenario.setup().expect("valid scenario"))
    }

    #[test]
    fn the_book_experiment_start_inside_the_region_is_not_guaranteed() {
        // On the ideal plant it runs away at 3 s in swing mode although
        // V(0) < kE c^2 / 2, for (5.29) is broken.
        let ideal = [
            "sensor.encoder_counts=0",
            "sensor.speed=measured",
            "actuator.torque_limit=0",
            "sim.control_period=0",
        ];
        let start = ["initial.q1=1.6411", "initial.q2=-2.8962"];
        let both: Vec<&str> = start.iter().chain(&ideal).copied().collect();
        let c = conditions("book-experiment", &both);
        assert!(c.region.holds(), "{:?}", c.region);
        assert_eq!(
            c.region_verdict,
            RegionVerdict::NotGuaranteed(vec![Assumption::SingularityFree])
        );
        let words = c.region_verdict.sentence();
        assert!(words.contains("not guaranteed: (5.29) broken"), "{words}");
        // The preset's guessed real plant breaks more of them.
        let c = conditions("book-experiment", &start);
        let RegionVerdict::NotGuaranteed(failing) = &c.region_verdict else {
            panic!("{:?}", c.region_verdict);
        };
        assert_eq!(
            failing[..3],
            [
                Assumption::SingularityFree,
                Assumption::TorqueLimit(5.0),
                Assumption::SampledControl(0.002)
            ]
        );
        assert!(matches!(failing[3..], [Assumption::Sensor(_)]), "{failing:?}");
        let words = c.region_verdict.failing_text();
        assert!(
            words.ends_with("measured state (5000 counts/rev, speeds by difference)"),
            "{words}"
        );
    }

    #[test]
    fn a_book_sim_start_inside_the_region_with_continuous_feedback_is_guaranteed() {
        let c = conditions("book-sim", &["initial.q1=1.4707963267948966", "initial.q2=1.0"]);
        assert!(c.region.holds(), "{:?}", c.region);
        assert_eq!(c.region_verdict, RegionVerdict::Guaranteed);
        assert!(c.region_verdict.sentence().contains("for all time"));
    }

    #[test]
    fn every_failing_assumption_is_named() {
        let inside = ["initial.q1=1.4707963267948966", "initial.q2=1.0"];
        let with = |extra: &[&str]| {
            let all: Vec<&str> = inside.iter().chain(extra).copied().collect();
            conditions("book-sim", &all).region_verdict
        };
        assert_eq!(
            with(&["actuator.torque_limit=2", "sim.control_period=0.005"]),
            RegionVerdict::NotGuaranteed(vec![Assumption::TorqueLimit(2.0), Assumption::SampledControl(0.005)])
        );
        let words = with(&["actuator.torque_limit=2", "sim.control_period=0.005"]).sentence();
        assert!(
            words.contains("torque limit of 2 N m, sampled control every 0.005 s"),
            "{words}"
        );
        assert_eq!(
            with(&["swing.law=pfl"]),
            RegionVerdict::NotGuaranteed(vec![Assumption::EnergyLaw])
        );
        assert_eq!(
            with(&["friction.shoulder=0.01"]),
            RegionVerdict::NotGuaranteed(vec![Assumption::Friction([0.01, 0.0])])
        );
        assert_eq!(
            with(&["friction.coulomb_elbow=0.05"]),
            RegionVerdict::NotGuaranteed(vec![Assumption::CoulombFriction([0.0, 0.05])])
        );
        // Pulses leave the control continuous; a sensor or a motor samples it every step.
        assert_eq!(
            with(&["disturbance.pulse=[{ joint = \"elbow\", t = 1, width = 0.05, amplitude = 2 }]"]),
            RegionVerdict::NotGuaranteed(vec![Assumption::Pulses(1)])
        );
        let RegionVerdict::NotGuaranteed(failing) = with(&["sensor.encoder_counts=4096", "sensor.delay=0.002"]) else {
            panic!("an encoder breaks (5.32)'s assumptions");
        };
        assert_eq!(failing[0], Assumption::SampledControl(0.001));
        assert_eq!(
            failing[1].to_string(),
            "measured state (4096 counts/rev, delay of 2 period(s))"
        );
        let RegionVerdict::NotGuaranteed(failing) = with(&["actuator.response=0.5", "actuator.torque_noise=0.1"])
        else {
            panic!("a motor that lags breaks (5.32)'s assumptions");
        };
        assert_eq!(failing[0], Assumption::SampledControl(0.001));
        assert_eq!(
            failing[1].to_string(),
            "a motor with response k = 0.5, torque noise 0.1 N m"
        );
        assert_eq!(
            with(&["switch.reswing=true"]),
            RegionVerdict::NotGuaranteed(vec![Assumption::Reswing])
        );
        // A heavier link 2 in the plant: a model error of 10 %.
        let RegionVerdict::NotGuaranteed(failing) = with(&["plant.scale.theta5=1.1"]) else {
            panic!("a model error breaks (5.32)'s assumptions");
        };
        assert!(
            matches!(failing[..], [Assumption::ModelError(e)] if (e - 0.1).abs() < 1e-12),
            "{failing:?}"
        );
        // Outside the region stays outside, whatever else holds.
        assert_eq!(conditions("book-sim", &[]).region_verdict, RegionVerdict::Outside);
    }

    #[test]
    fn the_identified_dfki_plant_breaks_what_its_controller_does_not_model() {
        let near_top = ["initial.q1=1.5707963267948966", "initial.q2=0.1"];
        let c = conditions("dfki-pendubot-friction", &near_top);
        assert!(c.region.holds(), "{:?}", c.region);
        assert_eq!(
            c.region_verdict,
            RegionVerdict::NotGuaranteed(vec![
                Assumption::RotorInertia(7.659297952841183e-05),
                Assumption::TorqueLimit(6.0),
                Assumption::SampledControl(0.002),
                Assumption::Friction([0.001, 0.001]),
                Assumption::CoulombFriction([0.093, 0.078]),
                Assumption::Reswing,
            ])
        );
    }

    #[test]
    fn the_conditions_are_those_of_the_controllers_model_not_the_plants() {
        let model = conditions("book-sim", &[]);
        for plant in [
            "plant.scale.theta5=1.5",
            "plant.theta1=0.05",
            "plant.rotor_inertia=1e-4",
        ] {
            let c = conditions("book-sim", &[plant]);
            assert_eq!(c.singularity_free, model.singularity_free, "{plant}");
            assert_eq!(c.region, model.region, "{plant}");
            assert_eq!(
                (c.lyapunov0, c.energy_error0),
                (model.lyapunov0, model.energy_error0),
                "{plant}"
            );
            assert_eq!(c.balancer, model.balancer, "{plant}");
        }
    }
}
