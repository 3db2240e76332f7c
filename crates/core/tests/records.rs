//! Records: our own simulations read back as a robot's measured runs, replayed on the
//! same plant (round-off), and identified (the plant comes back).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use pendubot_core::output::{csv_header, csv_row};
use pendubot_core::record::{
    IDENTIFIABLE, IdentifyOptions, Record, ReplayOptions, identifiable_values, identify, replay,
};
use pendubot_core::scenario::{Key, Scenario, Setup};

fn setup_of(preset: &str, sets: &[&str]) -> Setup {
    let mut s = Scenario::preset(preset).expect("preset");
    for a in sets {
        s.set(a).unwrap_or_else(|e| panic!("{a}: {e}"));
    }
    s.setup().expect("valid")
}

/// The `simulate --csv` text of `seconds` of `setup`'s run, a row every `every` steps.
fn trace(setup: &Setup, seconds: f64, every: u64) -> String {
    let hardware = !setup.hardware.is_ideal();
    let mut out = Vec::new();
    let mut sim = setup.simulation();
    out.extend(csv_header(hardware).bytes());
    out.push(b'\n');
    csv_row(&mut out, &sim.sample(), hardware).unwrap();
    sim.run_until(seconds, |sim, _| {
        if sim.steps().is_multiple_of(every) {
            csv_row(&mut out, &sim.sample(), hardware).unwrap();
        }
    })
    .unwrap();
    String::from_utf8(out).unwrap()
}

/// The friction preset's plant (rotor, viscous and Coulomb friction), its friction
/// made larger so that a swing-up of a few seconds excites each term well.
const PLANT: [&str; 5] = [
    "friction.shoulder=0.02",
    "friction.elbow=0.01",
    "friction.coulomb_shoulder=0.09",
    "friction.coulomb_elbow=0.05",
    "sim.duration=20",
];

#[test]
fn replaying_our_own_run_on_its_plant_is_exact_to_round_off() {
    for preset in ["dfki-pendubot", "dfki-pendubot-friction"] {
        let setup = setup_of(preset, &[]);
        // The controller runs every 2 ms (2 steps): a row at each control instant.
        let record = Record::parse(&trace(&setup, 6.0, 2), "own.csv").unwrap();
        let mut options = ReplayOptions::new(1.0);
        options.every = 25;
        let report = replay(&setup.model, &record, &options).unwrap();
        assert!(report.starts > 50);
        assert_eq!(report.diverged, 0);
        let last = report.horizons.last().unwrap();
        assert_eq!(last.horizon, 1.0);
        for (c, w) in last.worst.iter().enumerate() {
            assert!(*w < 1e-9, "{preset}: worst error of component {c} after 1 s: {w:e}");
        }
        // In steps shorter than the run's (three to a sample instead of two) the
        // replay keeps to the record's clock: only RK4's truncation differs (the
        // larger with the Coulomb friction's steep arctangent).
        let mut finer = options.clone();
        finer.max_dt = 0.0007;
        let fine = replay(&setup.model, &record, &finer).unwrap();
        for (c, w) in fine.horizons.last().unwrap().worst.iter().enumerate() {
            assert!(
                *w < 1e-3,
                "{preset}: in finer steps, worst error of component {c} after 1 s: {w:e}"
            );
        }
        // The same record on the other plant is far off: the test can fail.
        let other = setup_of(
            if preset == "dfki-pendubot" {
                "dfki-pendubot-friction"
            } else {
                "dfki-pendubot"
            },
            &[],
        );
        let off = replay(&other.model, &record, &options).unwrap();
        assert!(off.horizons.last().unwrap().worst[0] > 1e-3);
    }
}

#[test]
fn identify_recovers_a_noise_free_plant_within_one_percent() {
    let setup = setup_of("dfki-pendubot-friction", &PLANT);
    let record = Record::parse(&trace(&setup, 20.0, 2), "own.csv").unwrap();
    // Start the estimate from a plant that is wrong in every parameter.
    let mut base = setup.model;
    base.params.theta = base.params.theta.map(|t| t * 1.3);
    base.friction = [0.0; 2];
    base.coulomb = [0.0; 2];
    base.rotor.inertia = 0.0;
    let found = identify(std::slice::from_ref(&record), &base, &IdentifyOptions::default()).unwrap();
    let truth = setup.model;
    let want = identifiable_values(&truth);
    assert_eq!(found.estimates.len(), IDENTIFIABLE.len());
    for (e, w) in found.estimates.iter().zip(want) {
        let rel = (e.value - w).abs() / w.abs();
        eprintln!(
            "{}: {} (truth {w}, {:.2e} relative, se {:.2e})",
            e.key.name(),
            e.value,
            rel,
            e.std_error
        );
        assert!(rel < 0.01, "{}: {} against {w}", e.key.name(), e.value);
    }
}

#[test]
fn identify_recovers_a_noisy_plant_within_its_standard_errors() {
    let mut sets = PLANT.to_vec();
    sets.extend([
        "sensor.encoder_counts=65536",
        "sensor.noise_q1=0.0002",
        "sensor.noise_q2=0.0002",
        "plant.seed=7",
    ]);
    let setup = setup_of("dfki-pendubot-friction", &sets);
    assert!(!setup.hardware.is_ideal());
    let record = Record::parse(&trace(&setup, 20.0, 2), "own.csv").unwrap();
    let found = identify(std::slice::from_ref(&record), &setup.model, &IdentifyOptions::default()).unwrap();
    let truth = setup.model;
    let want = identifiable_values(&truth);
    for (e, w) in found.estimates.iter().zip(want) {
        eprintln!(
            "{}: {} (truth {w}, se {:.2e}, off by {:.2} se)",
            e.key.name(),
            e.value,
            e.std_error,
            (e.value - w) / e.std_error
        );
    }
    // Ten estimates each within one standard error would happen to an unbiased
    // estimator about once in fifty records: within three, 97% of records.
    for (e, w) in found.estimates.iter().zip(want) {
        assert!(e.std_error > 0.0);
        assert!(
            (e.value - w).abs() <= 3.0 * e.std_error,
            "{}: {} against {w} (standard error {})",
            e.key.name(),
            e.value,
            e.std_error
        );
    }
    // The noise shows in the residual and the standard errors: larger than without.
    let clean = setup_of("dfki-pendubot-friction", &PLANT);
    let clean = identify(
        &[Record::parse(&trace(&clean, 20.0, 2), "own.csv").unwrap()],
        &clean.model,
        &IdentifyOptions::default(),
    )
    .unwrap();
    assert!(found.residual[0] > 2.0 * clean.residual[0]);
}

#[test]
fn the_standard_errors_of_noisy_records_are_what_the_errors_are() {
    // Over eight noisy records (other noise each), the estimates' errors against the
    // truth, in their own standard errors, spread as a standard normal's: about 68%
    // within one, about 95% within two.
    let mut within = [0usize; 2];
    let mut count = 0usize;
    for seed in 1..=8 {
        let mut sets = PLANT.to_vec();
        let seed = format!("plant.seed={seed}");
        sets.extend([
            "sensor.encoder_counts=65536",
            "sensor.noise_q1=0.0002",
            "sensor.noise_q2=0.0002",
            seed.as_str(),
        ]);
        let setup = setup_of("dfki-pendubot-friction", &sets);
        let record = Record::parse(&trace(&setup, 20.0, 2), "own.csv").unwrap();
        let found = identify(std::slice::from_ref(&record), &setup.model, &IdentifyOptions::default()).unwrap();
        let truth = setup.model;
        let want = identifiable_values(&truth);
        for (e, w) in found.estimates.iter().zip(want) {
            let z = ((e.value - w) / e.std_error).abs();
            within[0] += usize::from(z <= 1.0);
            within[1] += usize::from(z <= 2.0);
            count += 1;
        }
    }
    let share = within.map(|n| n as f64 / count as f64);
    eprintln!(
        "within one standard error: {:.2}, within two: {:.2}",
        share[0], share[1]
    );
    assert!((0.5..=0.85).contains(&share[0]), "{share:?}");
    assert!(share[1] >= 0.85, "{share:?}");
}

#[test]
fn a_parameter_the_record_does_not_excite_is_refused_by_name() {
    use pendubot_core::model::State;
    use pendubot_core::record::{Format, RecordSample};
    // Link 1 swings, link 2 stays folded at q2 = 0 and never moves: nothing in this
    // run shows the elbow's Coulomb friction.
    let samples = (0..4000)
        .map(|k| {
            let t = 0.0025 * k as f64;
            RecordSample {
                t,
                state: State::new(t.sin(), t.cos(), 0.0, 0.0),
                tau_measured: (1.7 * t).sin(),
                tau_commanded: 0.0,
                tau_elbow: 0.0,
            }
        })
        .collect();
    let record = Record {
        origin: "folded.csv".to_string(),
        format: Format::Platform,
        samples,
    };
    let model = setup_of("dfki-pendubot", &[]).model;
    let options = IdentifyOptions {
        keys: vec![Key::PlantTheta4, Key::FrictionCoulombElbow, Key::PlantTheta1],
        ..IdentifyOptions::default()
    };
    let e = identify(std::slice::from_ref(&record), &model, &options)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("the records do not excite friction.coulomb_elbow: the regressor's condition number is "),
        "{e}"
    );
    assert!(e.contains("condition number"), "{e}");
}

#[test]
fn the_dfki_records_low_passed_at_4_hz_give_the_labs_inertias() {
    use pendubot_core::record::Smoother;
    let records: Vec<Record> = ["174435", "174932", "175617"]
        .map(|r| {
            let path = format!("{}/../../assets/records/dfki-a0-{r}.csv.gz", env!("CARGO_MANIFEST_DIR"));
            Record::load(std::path::Path::new(&path)).unwrap()
        })
        .to_vec();
    // The elbow's motor cancels the elbow's friction: its torque is read.
    assert!(records[0].samples.iter().any(|s| s.tau_elbow.abs() > 0.05));
    let lab = setup_of("dfki-pendubot-friction", &[]).model;
    let options = IdentifyOptions {
        smoother: Smoother::Butterworth { cutoff: 4.0 },
        torque: pendubot_core::record::TorqueSource::Commanded,
        ..IdentifyOptions::default()
    };
    let found = identify(&records, &lab, &options).unwrap();
    // The five thetas within 6% of the lab's identified model (whose own fit is
    // another method on other runs), each well determined.
    for (e, lab) in found.estimates.iter().zip(lab.params.theta) {
        assert!(
            (e.value / lab - 1.0).abs() < 0.06,
            "{}: {} against the lab's {lab}",
            e.key.name(),
            e.value
        );
        assert!(
            e.std_error < 0.05 * e.value,
            "{}: {} +- {}",
            e.key.name(),
            e.value,
            e.std_error
        );
    }
    // The fit explains the torque: the residual under 15% of it.
    assert!(
        found.residual[0] < 0.15 * found.torque_rms,
        "{:?} of {}",
        found.residual,
        found.torque_rms
    );
    // Sample by sample (the local quadratic of a few milliseconds) the balancer's
    // chatter dominates and no plant fits.
    let sample_level = identify(&records, &lab, &IdentifyOptions::default());
    assert!(sample_level.is_err(), "{sample_level:?}");
}
