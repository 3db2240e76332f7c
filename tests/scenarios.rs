//! The presets behave as docs/physics.md says.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use pendubot_core::control::Mode;
use pendubot_core::model::{Rotor, State, wrap_angle};
use pendubot_core::scenario::{Key, PRESETS, Scenario, Setup, SwingLaw};
use pendubot_core::sim::Simulation;

/// Runs until the first switch (or `limit`), returning the switch time.
fn run_to_switch(sim: &mut Simulation, limit: f64) -> Option<f64> {
    while sim.time() < limit {
        sim.step().expect("no divergence");
        if let Some((t, _)) = sim.switched() {
            return Some(t);
        }
    }
    None
}

fn assert_balanced(sim: &Simulation) {
    let e = sim.state().error_from_top();
    assert!(e.iter().all(|v| v.abs() < 1e-3), "not balanced: e = {e:?}");
    assert_eq!(sim.sample().mode, Mode::Balance);
}

#[test]
fn book_sim_switches_near_160_s_and_balances() {
    let setup = Scenario::preset("book-sim").expect("preset").setup().expect("valid");
    let mut sim = setup.simulation();
    let t = run_to_switch(&mut sim, 170.0).expect("switches before 170 s");
    assert!((150.0..170.0).contains(&t), "switched at {t}");
    // docs/physics.md, fact 3: q2 near -5.98 (a full turn less 0.30) at entry.
    let (_, x) = sim.switched().expect("switched");
    assert!((x.q2 + 5.98).abs() < 0.05, "q2 at entry {}", x.q2);
    let t_end = t + 10.0;
    sim.run_until(t_end, |_, _| {}).expect("no divergence");
    assert_balanced(&sim);
}

#[test]
fn hanging_swings_up_and_balances_within_600_s() {
    let setup = Scenario::preset("hanging").expect("preset").setup().expect("valid");
    let mut sim = setup.simulation();
    let t = run_to_switch(&mut sim, 600.0).expect("switches within 600 s");
    // docs/physics.md, fact 5: about 485 s, peak |tau| 7.84 N m.
    assert!((470.0..500.0).contains(&t), "switched at {t}");
    sim.run_until(t + 10.0, |_, _| {}).expect("no divergence");
    assert_balanced(&sim);
    assert!((sim.peak_tau() - 7.84).abs() < 0.05, "peak |tau| {}", sim.peak_tau());
    assert!(sim.state().q2.abs() > 100.0 || sim.switched().expect("switched").1.q2.abs() > 100.0);
}

#[test]
fn pfl_swings_up_and_balances() {
    let setup = Scenario::preset("pfl").expect("preset").setup().expect("valid");
    let mut sim = setup.simulation();
    let t = run_to_switch(&mut sim, setup.duration).expect("Spong's PFL reaches the box");
    sim.run_until(t + 10.0, |_, _| {}).expect("no divergence");
    assert_balanced(&sim);
}

#[test]
fn book_sim_with_the_book_k_does_not_catch_at_the_first_entry() {
    // docs/physics.md, fact 4: the sign-corrected book K's basin is too small at that entry.
    let setup = Scenario::preset("book-sim-book-k")
        .expect("preset")
        .setup()
        .expect("valid");
    let mut sim = setup.simulation();
    let t = run_to_switch(&mut sim, 170.0).expect("enters the box");
    let result = sim.run_until(t + 10.0, |_, _| {});
    let e = sim.state().error_from_top();
    assert!(
        result.is_err() || e.iter().any(|v| v.abs() > 0.1),
        "unexpectedly balanced: {e:?}"
    );
}

#[test]
fn every_preset_file_is_valid_and_named_after_itself() {
    for (name, text) in PRESETS {
        let s = Scenario::from_toml(text, name).expect("valid preset");
        assert_eq!(s.name, name);
        assert!(!s.description.is_empty());
        let file = std::fs::read_to_string(format!("assets/scenarios/{name}.toml")).expect("shipped as a file");
        assert_eq!(file, text);
    }
}

#[test]
fn set_changes_keys_and_rejects_unknown_ones() {
    let mut s = Scenario::preset("book-sim").expect("preset");
    s.set("gains.ke=32").expect("ke");
    s.set("initial.q1 = 0.1").expect("q1");
    s.set("balance.law=book").expect("law");
    s.set("swing.law=\"pfl\"").expect("quoted word");
    assert_eq!(s.gains.ke, 32.0);
    assert_eq!(s.initial.q1, 0.1);
    assert_eq!(s.swing.law, SwingLaw::Pfl);
    let err = s.set("gains.kx=1").unwrap_err().to_string();
    assert!(
        err.starts_with("--set gains.kx=1: unknown key 'gains.kx'; the keys are: name, description, params.theta1"),
        "{err}"
    );
    let err = s.set("gains.ke=abc").unwrap_err().to_string();
    assert_eq!(
        err,
        "--set gains.ke=abc: not a number; gains.ke is a number in (0, 1e6]"
    );
    // A rejected change leaves the scenario as it was.
    assert_eq!(s.gains.ke, 32.0);
    // A value in range is stored; the scenario as a whole is checked by setup().
    s.set("params.theta3=0.5").expect("in range");
    let err = s.setup().unwrap_err().to_string();
    assert!(err.contains("positive definite"), "{err}");
}

/// A value is one value, in its key's range, with the range and the
/// unit in the message.
#[test]
fn set_refuses_values_out_of_range_not_finite_or_not_one_value() {
    let mut s = Scenario::preset("book-sim").expect("preset");
    let before = s.clone();
    for (assignment, message) in [
        (
            "gains.ke=1e308",
            "--set gains.ke=1e308: out of range; gains.ke must be in (0, 1e6]",
        ),
        (
            "gains.kp=1e400",
            "--set gains.kp=1e400: not a finite number; gains.kp must be in (0, 1e6]",
        ),
        (
            "gains.kp=nan",
            "--set gains.kp=nan: not a finite number; gains.kp must be in (0, 1e6]",
        ),
        (
            "sim.dt=1e-10",
            "--set sim.dt=1e-10: out of range; sim.dt must be in [1e-9, 0.05] s",
        ),
        (
            "initial.q1=2000",
            "--set initial.q1=2000: out of range; initial.q1 must be in [-1e3, 1e3] rad",
        ),
        (
            "params.m1=0",
            "--set params.m1=0: out of range; params.m1 must be in [1e-6, 1e3] kg",
        ),
        (
            "gains.kp=7\n[sim]\nduration = 5",
            "--set gains.kp=7\\n[sim]\\nduration = 5: a value is one TOML value on one line",
        ),
        ("gains.kp=7, sim = 5", "--set gains.kp=7, sim = 5: not a number"),
        ("swing.law=pdl", "--set swing.law=pdl: swing.law is one of energy, pfl"),
    ] {
        let err = s.set(assignment).unwrap_err().to_string();
        assert!(err.starts_with(message), "{assignment}: {err}");
    }
    assert_eq!(s, before);
}

/// The same ranges hold for values read from a file.
#[test]
fn files_with_values_out_of_range_are_refused() {
    let err = Scenario::from_toml("[gains]\nke = 1e308\n", "f.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(err, "gains.ke = 1e308: out of range; gains.ke must be in (0, 1e6]");
    let err = Scenario::from_toml("[sim]\ndt = 0.1\n", "f.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(err, "sim.dt = 0.1: out of range; sim.dt must be in [1e-9, 0.05] s");
}

/// The whole scenario is checked once, after every change, so the
/// order of the changes does not matter.
#[test]
fn the_order_of_set_does_not_matter() {
    let load = |set: &[&str]| {
        pendubot::cli::ScenarioArgs {
            scenario: "book-sim".to_string(),
            set: set.iter().map(|s| s.to_string()).collect(),
        }
        .load()
        .map_err(|e| format!("{e:#}"))
    };
    let a = load(&["sim.control_period=0.0015", "sim.dt=0.0005"]).expect("period first");
    let b = load(&["sim.dt=0.0005", "sim.control_period=0.0015"]).expect("dt first");
    assert_eq!(a, b);
    assert_eq!(a.setup().expect("valid").config.hold_steps, Some(3));
    for order in [
        ["sim.control_period=0.0015", "sim.dt=0.001"],
        ["sim.dt=0.001", "sim.control_period=0.0015"],
    ] {
        let err = load(&order).unwrap_err();
        assert!(err.contains("must be a whole multiple of sim.dt"), "{order:?}: {err}");
    }
}

/// The physical parameters are keys like any other: setting one on a scenario given in
/// thetas switches `[params]` to the physical form, complete once all eight are set.
#[test]
fn physical_parameters_are_settable() {
    // docs/physics.md, "The DFKI pendubot": design A.0, model 2.0, and its thetas.
    let physical = [
        "params.m1=0.5593806151425046",
        "params.m2=0.6043459469186889",
        "params.l1=0.3",
        "params.l2=0.2",
        "params.lc1=0.3",
        "params.lc2=0.18377686083653508",
        "params.i1=0.053470810264216295",
        "params.i2=0.02392374528789766",
    ];
    let mut s = Scenario::preset("book-sim").expect("preset");
    s.set(physical[0]).expect("m1");
    let err = s.setup().unwrap_err().to_string();
    assert!(err.starts_with("params.m2: missing"), "{err}");
    for assignment in &physical[1..] {
        s.set(assignment).expect("physical key");
    }
    let theta = s.model().expect("complete").params.theta;
    // (5.1) with I1, I2 about the centres of mass; docs/physics.md's theta3..theta5.
    let (m1, m2, l1, lc1, lc2, i1, i2) = (
        0.5593806151425046,
        0.6043459469186889,
        0.3,
        0.3,
        0.18377686083653508,
        0.053470810264216295,
        0.02392374528789766,
    );
    let expected = [
        m1 * lc1 * lc1 + m2 * l1 * l1 + i1,
        m2 * lc2 * lc2 + i2,
        0.033319440295199974,
        0.3491179686183581,
        0.11106480098399991,
    ];
    for (t, e) in theta.iter().zip(expected) {
        assert!((t - e).abs() < 1e-12 * e, "{theta:?}");
    }
    assert_eq!(s.params.theta1, None);
    s.setup().expect("valid");
}

/// docs/scenarios.md's key table is the one the key table generates.
#[test]
fn the_docs_list_every_key_as_the_table_does() {
    let docs = std::fs::read_to_string("docs/scenarios.md").expect("docs/scenarios.md");
    let table = Key::markdown_table();
    assert!(
        docs.contains(&table),
        "docs/scenarios.md's key table is not the generated one; paste this:\n{table}"
    );
    for key in Key::ALL {
        assert!(table.contains(&format!("| `{key}` |")), "{key}");
    }
}

#[test]
fn physical_parameters_give_thetas_and_lengths() {
    let text = "[params]\nm1 = 1.0\nm2 = 0.5\nl1 = 0.2\nl2 = 0.3\nlc1 = 0.1\nlc2 = 0.15\ni1 = 0.004\ni2 = 0.004\n";
    let s = Scenario::from_toml(text, "test").expect("valid");
    let m = s.model().expect("model");
    assert_eq!(m.lengths, [0.2, 0.3]);
    assert!((m.params.theta[4] - 0.075).abs() < 1e-12);
    let mixed = "[params]\ntheta1 = 0.03\nm1 = 1.0\n";
    let err = Scenario::from_toml(mixed, "mixed").unwrap_err().to_string();
    assert!(err.contains("either theta1..theta5 or the physical"), "{err}");
}

#[test]
fn round_trips_through_toml() {
    let mut s = Scenario::preset("hanging").expect("preset");
    s.set("gains.kd=1.5").expect("kd");
    let back = Scenario::from_toml(&s.to_toml().expect("serializes"), "saved").expect("reads back");
    assert_eq!(back, s);
}

/// docs/physics.md, "The DFKI pendubot": design A.0, model 2.0, in the book's thetas.
const DFKI_THETA: [f64; 5] = [
    0.10786194548689829,
    0.02392374528789766,
    0.033319440295199974,
    0.3491179686183581,
    0.11106480098399991,
];

fn preset_setup(name: &str) -> Setup {
    Scenario::preset(name).expect("preset").setup().expect("valid")
}

#[test]
fn dfki_pendubot_is_physics_md_s_zeroed_set_hanging_at_6_n_m() {
    let setup = preset_setup("dfki-pendubot");
    let p = setup.control_params;
    for (i, (got, want)) in p.theta.iter().zip(DFKI_THETA).enumerate() {
        assert!(
            ((got - want) / want).abs() < 1e-9,
            "theta{}: {got}, docs/physics.md {want}",
            i + 1
        );
    }
    assert_eq!(p.g, 9.81);
    // docs/physics.md, "The DFKI pendubot": E_top = 4.51439 J, (5.29) needs
    // kD/kE > 0.97386.
    assert!((p.energy_top() - 4.51439).abs() < 1e-5, "{}", p.energy_top());
    let sf = setup.supervisor.energy.singularity_free();
    assert!((sf.rhs - 0.97386).abs() < 1e-5, "{sf:?}");
    assert!(sf.holds(), "{sf:?}");
    // No model error: the plant is the model, in the five-theta form, without friction.
    assert_eq!(setup.model.params, p);
    assert!(setup.model.is_book_form());
    assert_eq!((setup.model.friction, setup.model.coulomb), ([0.0; 2], [0.0; 2]));
    assert_eq!(setup.initial, State::HANGING);
    assert_eq!(setup.config.torque_limit, Some(6.0));
    // Sampled at 500 Hz on a 1 ms step, and re-engaging the swing-up.
    assert_eq!((setup.config.dt, setup.config.hold_steps), (0.001, Some(2)));
    assert!(setup.supervisor.rule.lost.is_some());
}

#[test]
fn dfki_pendubot_swings_up_within_its_duration_and_balances() {
    let setup = preset_setup("dfki-pendubot");
    let mut sim = setup.simulation();
    let t = run_to_switch(&mut sim, setup.duration).expect("switches within the preset's duration");
    sim.run_until(setup.duration, |_, _| {}).expect("no divergence");
    assert!(t < setup.duration - 5.0, "switched at {t}, too late to see it balance");
    assert_balanced(&sim);
    assert!(sim.peak_tau() <= 6.0, "peak |tau| {}", sim.peak_tau());
}

#[test]
fn dfki_pendubot_friction_is_the_identified_plant_under_the_zeroed_model() {
    let zeroed = preset_setup("dfki-pendubot");
    let s = preset_setup("dfki-pendubot-friction");
    // The controller is dfki-pendubot's: the same model, laws, gains, sampling.
    assert_eq!(s.control_params, zeroed.control_params);
    assert_eq!(format!("{:?}", s.supervisor), format!("{:?}", zeroed.supervisor));
    assert_eq!((s.config, s.initial), (zeroed.config, zeroed.initial));
    assert_eq!(s.hardware, zeroed.hardware);
    // The plant: the same links, plus the identified rotor and friction.
    assert_eq!(s.model.params, zeroed.model.params);
    assert_eq!(
        s.model.rotor,
        Rotor {
            inertia: 7.659297952841183e-05,
            gear_ratio: 6.0
        }
    );
    assert_eq!(s.model.friction, [0.001, 0.001]);
    assert_eq!(s.model.coulomb, [0.093, 0.078]);
    assert_eq!(s.model.coulomb_steepness, 100.0);
    assert!(!s.model.is_book_form(), "the rotor takes D out of the five-theta form");
    assert_eq!(zeroed.model.rotor.inertia, 0.0);
}

#[test]
fn the_zeroed_controller_stalls_on_the_identified_plant() {
    // docs/real-plant.md: with the plant's friction the energy law never reaches the
    // box; it stalls with link 2 hanging under an upright link 1, where
    // E~ = -2 theta5 g (5.16).
    let setup = preset_setup("dfki-pendubot-friction");
    let mut sim = setup.simulation();
    assert_eq!(run_to_switch(&mut sim, setup.duration), None);
    let x = sim.state();
    assert!((x.q1 - std::f64::consts::FRAC_PI_2).abs() < 0.05, "{x:?}");
    assert!(wrap_angle(x.q2).abs() > std::f64::consts::PI - 0.05, "{x:?}");
    let p = setup.control_params;
    let stall = -2.0 * p.theta[4] * p.g;
    let e = setup.model.energy(&x) - p.energy_top();
    assert!((e - stall).abs() < 0.02, "E - E_top = {e}, the stall's {stall}");
}

#[test]
fn the_level_set_takes_the_balancers_lyapunov_matrix_or_its_riccati_solution() {
    use pendubot_core::control::solve_riccati;
    let mut s = Scenario::preset("dfki-pendubot").expect("preset");
    s.set("switch.lyapunov_level=5").expect("level");
    let lyapunov = s
        .setup()
        .expect("valid")
        .supervisor
        .rule
        .lyapunov
        .expect("a level set")
        .0;
    s.set("switch.level_matrix=riccati").expect("word");
    let setup = s.setup().expect("valid");
    let (p, level) = setup.supervisor.rule.lyapunov.expect("a level set");
    let b = &s.balance;
    let ric = solve_riccati(&setup.control_params.linearization(), &[b.q1, b.dq1, b.q2, b.dq2], b.r).expect("riccati");
    assert_eq!((p, level), (ric.p, 5.0), "the platform's y'Sy");
    assert_ne!(p, lyapunov);
    // The book's K has no Riccati solution.
    s.set("balance.law=book").expect("law");
    let e = s.setup().unwrap_err().to_string();
    assert!(
        e.contains("switch.level_matrix") && e.contains("balance.law = riccati"),
        "{e}"
    );
    // Off by default: the level set, where there is one, is the Lyapunov matrix's.
    let book = Scenario::preset("book-sim").expect("preset");
    assert_eq!(book.switch.level_matrix, pendubot_core::scenario::LevelMatrix::Lyapunov);
}
