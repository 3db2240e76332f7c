//! The presets behave as physics.md says.

use pendubot::control::Mode;
use pendubot::scenario::{PRESETS, Scenario};
use pendubot::sim::Simulation;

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
    // physics.md fact 3: q2 near -5.98 (a full turn less 0.30) at entry.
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
    // physics.md fact 5: about 485 s, peak |tau| 7.84 N m.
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
    // physics.md fact 4: the sign-corrected book K's basin is too small at that entry.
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
    assert_eq!(s.gains.ke, 32.0);
    assert_eq!(s.initial.q1, 0.1);
    let err = s.set("gains.kx=1").unwrap_err().to_string();
    assert!(err.contains("unknown key 'gains.kx'"), "{err}");
    let err = s.set("gains.ke=abc").unwrap_err().to_string();
    assert!(err.contains("gains.ke=abc"), "{err}");
    let err = s.set("params.theta3=0.5").unwrap_err().to_string();
    assert!(err.contains("positive definite"), "{err}");
    // A rejected change leaves the scenario as it was.
    assert_eq!(s.params.theta3, Some(0.01));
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
