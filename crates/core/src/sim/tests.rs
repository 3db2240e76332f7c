//! Tests of the simulator's two paths.

use super::*;
use crate::control::{EnergySwingUp, Gains, LinearBalancer, SwingUp, SwitchRule};
use crate::model::Params;

fn supervisor(params: Params, gains: Gains, swing: SwingUp) -> Supervisor {
    let rule = SwitchRule::BOOK;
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
    let shift = |k: [f64; 4], h: f64| State::new(x.q1 + h * k[0], x.dq1 + h * k[1], x.q2 + h * k[2], x.dq2 + h * k[3]);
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

/// The general path (plain RK4, the plant's full dynamics) and the ideal path (the
/// book's loop with its carried sines and fused operations) integrate the same
/// equations: on the book's loop they agree to round-off, continuous or held.
#[test]
fn the_general_path_agrees_with_the_ideal_path_on_the_books_loop() {
    let params = Params::BOOK;
    for (name, config) in [
        ("continuous", SimConfig::default()),
        (
            "held",
            SimConfig {
                hold_steps: Some(3),
                torque_limit: Some(2.0),
                ..SimConfig::default()
            },
        ),
    ] {
        let mut model = Model::new(params);
        model.friction = [0.003, 0.001];
        let start = State::new(0.0, 0.0, 0.0, 0.0);
        let sup = supervisor(params, Gains::BOOK_SIMULATION, SwingUp::Energy);
        let mut ideal = Simulation::new(model, sup, config, start);
        let mut general = ideal.clone();
        general.force_general_path();
        for _ in 0..10_000 {
            ideal.step().expect("ideal");
            general.step().expect("general");
        }
        let (a, b) = (ideal.state().to_array(), general.state().to_array());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-9, "{name}: {a:?} vs {b:?}");
        }
        for (x, y) in [
            (ideal.work(), general.work()),
            (ideal.dissipation(), general.dissipation()),
            (ideal.peak_tau(), general.peak_tau()),
            (ideal.min_denominator(), general.min_denominator()),
        ] {
            assert!((x - y).abs() < 1e-9, "{name}: {x} vs {y}");
        }
    }
}

#[test]
fn the_general_path_compiled_for_this_cpu_gives_the_portable_steps_bits() {
    eprintln!("the general path runs the AVX2+FMA copy: {}", avx2_fma());
    let params = Params::BOOK;
    let mut model = Model::new(
        Params::new(
            [
                params.theta[0],
                params.theta[1],
                params.theta[2],
                params.theta[3],
                1.05 * params.theta[4],
            ],
            params.g,
        )
        .expect("valid"),
    );
    model.friction = [0.001, 0.001];
    model.coulomb = [0.002, 0.001];
    model.rotor = crate::model::Rotor {
        inertia: 1e-5,
        gear_ratio: 6.0,
    };
    let hardware = Hardware {
        sensor: Sensor {
            encoder_counts: 4096,
            speed: SpeedSource::Difference,
            speed_cutoff: 50.0,
            noise: [5e-4, 5e-4, 0.01, 0.01],
            delay_periods: 2,
        },
        motor: Motor {
            response: 0.8,
            torque_noise: 0.02,
        },
        pulses: vec![Pulse {
            joint: Joint::Elbow,
            t: 2.0,
            width: 0.05,
            amplitude: 0.2,
        }],
        seed: 1,
    };
    let config = SimConfig {
        hold_steps: Some(2),
        torque_limit: Some(2.5),
        ..SimConfig::default()
    };
    let start = State::new(0.0, 0.0, 0.0, 0.0);
    let sup = supervisor(params, Gains::BOOK_SIMULATION, SwingUp::Energy);
    let sim = Simulation::with_hardware(model, params, hardware, sup, config, start);
    assert!(!sim.is_ideal());
    let (mut fast, mut portable) = (sim.clone(), sim);
    for _ in 0..5_000 {
        let (a, b) = (fast.step(), portable.step_portable());
        assert_eq!(a, b);
    }
    let bits = |s: &Simulation| {
        let mut v = s.state().to_array().map(f64::to_bits).to_vec();
        v.extend(
            [
                s.work(),
                s.dissipation(),
                s.friction_loss(),
                s.disturbance_work(),
                s.peak_tau(),
            ]
            .map(f64::to_bits),
        );
        v
    };
    assert_eq!(bits(&fast), bits(&portable));
    assert!(fast.time() > 4.9 && fast.work() != 0.0);
}
