//! The real plant: the plant apart from the controller's model, friction,
//! the rotor, sensors, the motor, pulses, the seeded noise and re-engaging the
//! swing-up. Each effect changes what it should and nothing else; with every effect
//! at its neutral value the run is the ideal one, bit for bit.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::f64::consts::{FRAC_PI_2, TAU};

use pendubot_core::control::{Controller, Mode};
use pendubot_core::model::State;
use pendubot_core::scenario::Scenario;
use pendubot_core::sim::{Sample, Simulation, StepEvent};

mod common;
use common::{pendubot, stderr};

fn scenario(preset: &str, sets: &[&str]) -> Scenario {
    let mut s = Scenario::preset(preset).expect("preset");
    for a in sets {
        s.set(a).unwrap_or_else(|e| panic!("{a}: {e}"));
    }
    s
}

fn simulation(preset: &str, sets: &[&str]) -> Simulation {
    scenario(preset, sets).setup().expect("valid").simulation()
}

/// Every sample of a run of `steps` steps, the first included.
fn samples(sim: &mut Simulation, steps: u64) -> Vec<Sample> {
    let mut out = vec![sim.sample()];
    for _ in 0..steps {
        if sim.step().is_err() {
            break;
        }
        out.push(sim.sample());
    }
    out
}

fn bits(samples: &[Sample]) -> Vec<[u64; 6]> {
    samples
        .iter()
        .map(|s| [s.state.q1, s.state.dq1, s.state.q2, s.state.dq2, s.tau, s.lyapunov].map(f64::to_bits))
        .collect()
}

/// Every new key at its neutral value, explicitly.
const NEUTRAL: &[&str] = &[
    "plant.scale.theta1=1",
    "plant.scale.theta5=1.0",
    "plant.rotor_inertia=0",
    "plant.gear_ratio=6",
    "plant.seed=12345",
    "params.inertia_about=com",
    "plant.inertia_about=joint",
    "friction.coulomb_shoulder=0",
    "friction.coulomb_elbow=0",
    "friction.coulomb_steepness=20",
    "sensor.encoder_counts=0",
    "sensor.speed=measured",
    "sensor.speed_cutoff=30",
    "sensor.noise_q1=0",
    "sensor.noise_q2=0",
    "sensor.noise_dq1=0",
    "sensor.noise_dq2=0",
    "sensor.delay=0",
    "actuator.response=1",
    "actuator.time_constant=0",
    "actuator.torque_noise=0",
    "disturbance.pulse=[]",
    "switch.lost_q1=2",
];

#[test]
fn every_effect_at_its_neutral_value_is_the_ideal_plant_bit_for_bit() {
    for preset in ["book-sim", "pfl", "hanging"] {
        let ideal = samples(&mut simulation(preset, &[]), 20_000);
        let mut neutral_sim = simulation(preset, NEUTRAL);
        assert!(
            neutral_sim.is_ideal(),
            "{preset}: the neutral values leave the ideal loop"
        );
        let neutral = samples(&mut neutral_sim, 20_000);
        assert_eq!(bits(&ideal), bits(&neutral), "{preset}");
    }
    // Through the command line too: the same CSV bytes, with no hardware columns.
    let dir = tempfile::tempdir().expect("temp dir");
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    let run = |path: &std::path::Path, sets: &[&str]| {
        let mut args = vec!["simulate", "--duration", "5", "--csv", path.to_str().expect("utf-8")];
        for s in sets {
            args.extend(["--set", s]);
        }
        let o = pendubot(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(path).expect("csv")
    };
    let (ideal, neutral) = (run(&a, &[]), run(&b, NEUTRAL));
    assert!(ideal.starts_with(b"t,q1,dq1,q2,dq2,tau,E_minus_Etop,V,mode\n"));
    assert_eq!(ideal, neutral);
}

#[test]
fn the_same_seed_gives_the_same_bytes_and_another_seed_others() {
    let dir = tempfile::tempdir().expect("temp dir");
    let noisy = [
        "sensor.noise_dq1=0.05",
        "sensor.noise_q2=0.002",
        "actuator.torque_noise=0.02",
        "sim.control_period=0.002",
    ];
    let run = |name: &str, seed: &str| {
        let path = dir.path().join(name);
        let mut args = vec!["simulate", "--duration", "3", "--csv", path.to_str().expect("utf-8")];
        for s in noisy {
            args.extend(["--set", s]);
        }
        let seed = format!("plant.seed={seed}");
        args.extend(["--set", &seed]);
        let o = pendubot(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(&path).expect("csv")
    };
    let (a, b, c) = (run("a.csv", "7"), run("b.csv", "7"), run("c.csv", "8"));
    assert_eq!(a, b);
    assert_ne!(a, c);
    let text = String::from_utf8(a).expect("utf-8");
    let header = text.lines().next().expect("header");
    assert_eq!(
        header,
        "t,q1,dq1,q2,dq2,tau,E_minus_Etop,V,mode,q1_measured,dq1_measured,q2_measured,dq2_measured,tau_desired,tau_pulse1,tau_pulse2"
    );
}

#[test]
fn a_scaled_plant_changes_the_plant_and_not_the_controllers_model() {
    let setup = scenario("book-sim", &["plant.scale.theta5=1.1"])
        .setup()
        .expect("valid");
    assert_eq!(setup.control_params.theta[4], 0.073);
    assert!((setup.model.params.theta[4] - 0.073 * 1.1).abs() < 1e-15);
    assert_eq!(setup.supervisor.energy.params, setup.control_params);
    let mut sim = setup.simulation();
    assert!(!sim.is_ideal());
    let ideal = samples(&mut simulation("book-sim", &[]), 5000);
    let scaled = samples(&mut sim, 5000);
    assert_ne!(bits(&ideal)[5000], bits(&scaled)[5000]);
    // The controller still reads the exact state.
    assert!(scaled.iter().all(|s| s.measured.is_none()));
}

#[test]
fn encoders_quantize_what_the_controller_reads_and_nothing_else() {
    let counts = 2048.0;
    let step = TAU / counts;
    let mut sim = simulation("book-sim", &["sensor.encoder_counts=2048", "sim.control_period=0.005"]);
    let run = samples(&mut sim, 4000);
    let mut seen = 0;
    for s in &run {
        if let Some(m) = s.measured {
            for q in [m.q1, m.q2] {
                let n = q / step;
                assert!((n - n.round()).abs() < 1e-9, "{q} is not a whole count of {step}");
            }
            // Exact speeds, quantized angles.
            seen += 1;
        }
    }
    assert!(seen > 3900);
}

#[test]
fn the_delay_shows_the_controller_the_state_of_whole_periods_ago() {
    // Control every 5 steps, a delay of 3 periods: at instant k the controller reads
    // the true state of instant k - 3.
    let mut sim = simulation("book-sim", &["sim.control_period=0.005", "sensor.delay=0.015"]);
    let mut instants: Vec<State> = Vec::new();
    let mut read: Vec<State> = Vec::new();
    for step in 0..2000u64 {
        if step % 5 == 0 {
            instants.push(sim.state());
        }
        sim.step().expect("no divergence");
        if step % 5 == 0 {
            read.push(sim.measured().expect("a measurement"));
        }
    }
    for (k, m) in read.iter().enumerate() {
        let expected = instants[k.saturating_sub(3)];
        assert_eq!(*m, expected, "instant {k}");
    }
}

#[test]
fn the_motor_lags_by_its_response_per_control_step() {
    let k = 0.3;
    let mut sim = simulation(
        "book-sim",
        &[
            "actuator.response=0.3",
            "sim.control_period=0.002",
            "actuator.torque_limit=1.2",
        ],
    );
    let mut prev = 0.0;
    for step in 0..3000u64 {
        sim.step().expect("no divergence");
        let s = sim.sample();
        if step % 2 == 0 {
            let expected = (prev + k * (s.tau_desired - prev)).clamp(-1.2, 1.2);
            assert_eq!(s.tau, expected, "step {step}");
            prev = s.tau;
        } else {
            assert_eq!(s.tau, prev, "held between instants");
        }
    }
    // The time constant form gives k = 1 - exp(-period / tau).
    let by_tau = scenario("book-sim", &["actuator.time_constant=0.01", "sim.control_period=0.002"])
        .setup()
        .expect("valid");
    assert!((by_tau.hardware.motor.response - (1.0 - (-0.2f64).exp())).abs() < 1e-15);
}

#[test]
fn the_noise_has_the_standard_deviations_asked_for() {
    let mut sim = simulation(
        "book-sim",
        &["sensor.noise_dq1=0.2", "actuator.torque_noise=0.05", "plant.seed=3"],
    );
    let (mut n, mut dq_sq, mut tau_sq) = (0.0, 0.0, 0.0);
    for _ in 0..20_000 {
        let before = sim.state();
        sim.step().expect("no divergence");
        let s = sim.sample();
        let m = s.measured.expect("a measurement");
        // Every step is an instant: the measurement is of the state before the step.
        assert_eq!((m.q1, m.q2, m.dq2), (before.q1, before.q2, before.dq2));
        dq_sq += (m.dq1 - before.dq1).powi(2);
        tau_sq += (s.tau - s.tau_desired).powi(2);
        n += 1.0;
    }
    let (sd_dq, sd_tau) = ((dq_sq / n).sqrt(), (tau_sq / n).sqrt());
    // 20000 draws: the standard deviation's relative standard error is 0.5 %.
    assert!((sd_dq / 0.2 - 1.0).abs() < 0.03, "{sd_dq}");
    assert!((sd_tau / 0.05 - 1.0).abs() < 0.03, "{sd_tau}");
}

#[test]
fn the_energy_balance_holds_on_the_true_state_with_friction_rotor_and_pulses() {
    // E(t) - E(0) = integral of dq1 tau1 + the pulses' work - the friction's losses,
    // for the plant's own energy (its rotor included), under a mismatched model,
    // a sampled, saturated controller and pulses on both joints.
    let mut sim = simulation(
        "hanging",
        &[
            "plant.scale.theta2=1.05",
            "plant.rotor_inertia=7.659297952841183e-05",
            "plant.gear_ratio=6",
            "friction.shoulder=0.002",
            "friction.elbow=0.001",
            "friction.coulomb_shoulder=0.01",
            "friction.coulomb_elbow=0.005",
            "actuator.torque_limit=3",
            "sim.control_period=0.002",
            "disturbance.pulse=[{joint=\"shoulder\", t=1, width=0.05, amplitude=0.5}, {joint=\"elbow\", t=2, width=0.1, amplitude=-0.3}]",
        ],
    );
    let e0 = sim.model.energy(&sim.state());
    for _ in 0..10_000 {
        sim.step().expect("no divergence");
    }
    let e1 = sim.model.energy(&sim.state());
    let balance = sim.work() + sim.disturbance_work() - sim.friction_loss();
    assert!(sim.disturbance_work().abs() > 1e-3, "the pulses did work");
    assert!(sim.friction_loss() > 1e-3, "friction took energy");
    assert!(
        ((e1 - e0) - balance).abs() < 1e-7,
        "dE = {} but the integrals give {balance}",
        e1 - e0
    );
}

#[test]
fn the_rotor_plant_is_the_dfki_platforms_equations() {
    // docs/physics.md, "The DFKI pendubot": in the platform's coordinates (q1 from
    // hanging down), M11 = I1 + I2 + m2 l1^2 + 2 m2 l1 r2 cos q2 + gr^2 Ir + Ir,
    // M12 = I2 + m2 l1 r2 cos q2 - gr Ir, M22 = I2 + gr^2 Ir; friction
    // b dq + cf atan(100 dq). Computed here on its own, from the physical parameters
    // (inertias about the joints).
    let (m1, m2, l1, r1, r2) = (0.5593806151425046, 0.6043459469186889, 0.3, 0.3, 0.18377686083653508);
    let (i1, i2, g) = (0.053470810264216295, 0.02392374528789766, 9.81);
    let (ir, gr, b, cf) = (7.659297952841183e-05, 6.0, [0.001, 0.001], [0.093, 0.078]);
    let sets = [
        "params.inertia_about=joint".to_string(),
        format!("params.m1={m1}"),
        format!("params.m2={m2}"),
        format!("params.l1={l1}"),
        "params.l2=0.2".to_string(),
        format!("params.lc1={r1}"),
        format!("params.lc2={r2}"),
        format!("params.i1={i1}"),
        format!("params.i2={i2}"),
        format!("plant.rotor_inertia={ir}"),
        format!("plant.gear_ratio={gr}"),
        format!("friction.shoulder={}", b[0]),
        format!("friction.elbow={}", b[1]),
        format!("friction.coulomb_shoulder={}", cf[0]),
        format!("friction.coulomb_elbow={}", cf[1]),
    ];
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let model = scenario("book-sim", &sets).model().expect("valid");
    for x in [State::new(0.3, 1.2, -0.7, 2.5), State::new(-2.0, -4.0, 2.9, 0.1)] {
        let (q1, q2) = (x.q1 + FRAC_PI_2, x.q2);
        let c2 = q2.cos();
        let m11 = i1 + i2 + m2 * l1 * l1 + 2.0 * m2 * l1 * r2 * c2 + gr * gr * ir + ir;
        let m12 = i2 + m2 * l1 * r2 * c2 - gr * ir;
        let m22 = i2 + gr * gr * ir;
        // Coriolis and gravity of the two-link arm, in their coordinates (gravity pulls
        // toward q1 = 0).
        let h = m2 * l1 * r2 * q2.sin();
        let c = [-2.0 * h * x.dq1 * x.dq2 - h * x.dq2 * x.dq2, h * x.dq1 * x.dq1];
        let grav = [
            -(m1 * r1 + m2 * l1) * g * q1.sin() - m2 * g * r2 * (q1 + q2).sin(),
            -m2 * g * r2 * (q1 + q2).sin(),
        ];
        let tau = [0.4, -0.2];
        let fr = |i: usize, dq: f64| b[i] * dq + cf[i] * (100.0 * dq).atan();
        let u = [
            tau[0] - c[0] + grav[0] - fr(0, x.dq1),
            tau[1] - c[1] + grav[1] - fr(1, x.dq2),
        ];
        let det = m11 * m22 - m12 * m12;
        let expected = [(m22 * u[0] - m12 * u[1]) / det, (m11 * u[1] - m12 * u[0]) / det];
        let a = model.accelerations_general(&x, &model.params.terms(&x), tau);
        for (got, want) in [a.ddq1, a.ddq2].into_iter().zip(expected) {
            assert!((got - want).abs() < 1e-9 * (1.0 + want.abs()), "{got} vs {want}");
        }
    }
}

#[test]
fn re_engaging_swings_up_again_after_a_kick_and_catches_the_arm() {
    // Balanced at the top from t = 0; a pulse on the elbow at t = 1 s throws link 2
    // out of the lost box (|q2| > 0.5 or |dq2| > 3).
    let kick = "disturbance.pulse=[{joint=\"elbow\", t=1, width=0.05, amplitude=0.3}]";
    let top = [
        "initial.q1=1.5707963267948966",
        kick,
        "actuator.torque_limit=8",
        "switch.lost_q2=0.5",
        "switch.lost_dq2=3",
    ];
    let run = |reswing: bool| {
        let mut sets = top.to_vec();
        if reswing {
            sets.push("switch.reswing=true");
        }
        let mut sim = simulation("book-sim", &sets);
        assert_eq!(sim.switched().map(|(t, _)| t), Some(0.0));
        let mut events = Vec::new();
        let ran = sim.run_until(600.0, |_, event| match event {
            StepEvent::Lost { t, .. } => events.push(("lost", t)),
            StepEvent::Switched { t, .. } => events.push(("caught", t)),
            StepEvent::Continue => {}
        });
        (sim, events, ran.is_ok())
    };
    // Off (the book): the supervisor never leaves the balancer, which loses the arm
    // and runs away.
    let (book, events, finished) = run(false);
    assert!(events.is_empty(), "{events:?}");
    assert_eq!(book.reswings(), 0);
    assert!(!finished && book.diverged().is_some());
    assert_eq!(book.controller.mode(), Mode::Balance);
    let (sim, events, finished) = run(true);
    assert!(finished, "{:?}", sim.diverged());
    let [("lost", lost), ("caught", caught)] = events[..] else {
        panic!("expected one loss, then one catch: {events:?}");
    };
    // The pulse rises before its centre: lost within a few of its widths of it.
    assert!((lost - 1.0).abs() < 0.2, "lost at {lost}");
    assert!(caught > lost + 1.0, "caught again at {caught}");
    assert_eq!(sim.reswings(), 1);
    // The first switch stays the one recorded.
    assert_eq!(sim.switched().map(|(t, _)| t), Some(0.0));
    assert_eq!(sim.controller.mode(), Mode::Balance);
    let e = sim.state().error_from_top();
    assert!(e.iter().all(|v| v.abs() < 0.05), "{e:?}");
}

#[test]
fn bad_real_plant_values_are_refused_with_what_to_do() {
    let cases: [(&[&str], &str); 6] = [
        (
            &["sensor.delay=0.0015"],
            "sensor.delay: 0.0015 s must be a whole number of control periods (0.001 s: sim.control_period, or sim.dt when that is 0)",
        ),
        (
            &["sensor.encoder_counts=100.5"],
            "sensor.encoder_counts: 100.5 is not a whole number of counts per revolution",
        ),
        (
            &["actuator.response=0.5", "actuator.time_constant=0.01"],
            "actuator.time_constant: give either actuator.response or actuator.time_constant, not both",
        ),
        (
            &["switch.reswing=true", "switch.lost_q2=0.1"],
            "switch.lost_q2: 0.1 must be at least the switching box's 0.3",
        ),
        (&["plant.scale.theta3=20"], "invalid plant: plant.theta1 * theta2"),
        (
            &["actuator.response=3"],
            "out of range; actuator.response must be in (0, 2]",
        ),
    ];
    for (sets, message) in cases {
        let mut args = vec!["simulate", "--duration", "1"];
        for s in sets {
            args.extend(["--set", s]);
        }
        let o = pendubot(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{sets:?}: {err}");
        assert!(err.contains(message), "{sets:?}: expected '{message}' in: {err}");
    }
}

#[test]
fn the_dfki_energy_pfl_peer_swings_the_dfki_pendubot_up_within_the_protocols_10_s() {
    // The protocol's success test: some state within (0.1, 0.1, 0.5, 0.5) of the top
    // in (q1, q2, dq1, dq2), angles wrapped.
    let mut sim = simulation("dfki-energy-pfl", &[]);
    let mut reached = None;
    sim.run_until(10.0, |sim, _| {
        let e = sim.state().error_from_top();
        if reached.is_none() && e[0].abs() < 0.1 && e[2].abs() < 0.1 && e[1].abs() < 0.5 && e[3].abs() < 0.5 {
            reached = Some(sim.time());
        }
    })
    .expect("no divergence");
    let t = reached.expect("reaches the top within 10 s");
    assert!(t > 1.0 && t < 10.0, "{t}");
    // It never exceeds its 3 N m, and its own LQR has the arm at the end.
    assert!(sim.peak_tau() <= 3.0);
    assert_eq!(sim.controller.mode(), Mode::Balance);
}

#[test]
fn a_noisy_map_is_the_same_bytes_for_a_seed_on_either_backend_and_another_seed_changes_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let map = |name: &str, backend: &str, seed: &str| {
        let path = dir.path().join(name);
        let seed = format!("plant.seed={seed}");
        let o = pendubot(&[
            "basin",
            "--backend",
            backend,
            "--x",
            "initial.q1:1.3:1.8",
            "--y",
            "initial.q2:-0.4:0.4",
            "--grid",
            "8",
            "--duration",
            "3",
            "--set",
            "sensor.noise_dq1=0.3",
            "--set",
            "actuator.torque_noise=0.3",
            "--set",
            "sim.control_period=0.002",
            "--set",
            &seed,
            "--csv",
            path.to_str().expect("utf-8"),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(&path).expect("csv")
    };
    for backend in ["cpu", "gpu"] {
        let (a, b, c) = (
            map("a.csv", backend, "4"),
            map("b.csv", backend, "4"),
            map("c.csv", backend, "5"),
        );
        assert_eq!(a, b, "{backend}");
        assert_ne!(a, c, "{backend}: another seed, the same map");
    }
}
