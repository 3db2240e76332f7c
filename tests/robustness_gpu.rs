//! The robustness protocol on the GPU batch (lavapipe): every run's success as the CPU
//! judges it, for the book's law and the peer's (Energy PFL), and the command's table.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use pendubot_batch::robustness::{Engine, Protocol, RunRecord, scores};
use pendubot_batch::{GpuBatchOptions, JudgeBox, run_gpu_judged};
use pendubot_core::cancel::Stop;
use pendubot_core::scenario::Scenario;

mod common;
use common::{pendubot, software_gpu, stderr};

/// The dfki-pendubot preset's controller (kP 3, kD 0.2, kE 0.05, Riccati, reswing).
fn book_controller() -> Scenario {
    let mut s = Scenario::preset("book-sim").expect("preset");
    for set in ["gains.kp=3", "gains.kd=0.2", "gains.ke=0.05", "switch.reswing=true"] {
        s.set(set).expect("key");
    }
    s
}

/// dfki-v1 with only the named criteria.
fn v1_with(criteria: &[&str]) -> Protocol {
    let mut p = Protocol::load("dfki-v1").expect("v1");
    p.criteria.retain(|c| criteria.contains(&c.name.as_str()));
    assert_eq!(p.criteria.len(), criteria.len());
    p
}

/// The runs whose success differs, in words.
fn disagreements(engine: &Engine, cpu: &[RunRecord], gpu: &[RunRecord]) -> Vec<String> {
    assert_eq!(cpu.len(), gpu.len());
    cpu.iter()
        .zip(gpu)
        .filter(|(c, g)| c.success != g.success)
        .map(|(c, g)| {
            let criterion = &engine.protocol().criteria[c.spec.criterion];
            format!(
                "{} sweep {} level {} (value {}) rep {}: CPU {} at {:?}, GPU {} at {:?}",
                criterion.name,
                c.spec.sweep,
                c.spec.level,
                c.spec.value,
                c.spec.repetition,
                c.success,
                c.swing_up_time,
                g.success,
                g.swing_up_time
            )
        })
        .collect()
}

/// CPU and GPU agree on every run's success for one protocol run: the
/// deterministic criteria of dfki-v1 (model, torque step response, time delay) for the
/// book's law with the dfki-pendubot gains. The swing-up times agree too, to a few
/// steps, where both succeed.
#[test]
fn cpu_and_gpu_agree_on_every_run_of_the_deterministic_criteria() {
    let gpu = software_gpu();
    let protocol = v1_with(&["model", "torque_step_response", "time_delay"]);
    let engine = Engine::new(protocol, &book_controller(), 0).expect("engine");
    let cpu = engine.run_cpu(&mut |_| Ok(())).expect("cpu");
    let on_gpu = engine
        .run_gpu(&gpu, pendubot_batch::Precision::F32, &mut |_| Ok(()))
        .expect("gpu");
    let differ = disagreements(&engine, &cpu, &on_gpu);
    assert!(
        differ.is_empty(),
        "{} runs differ:\n{}",
        differ.len(),
        differ.join("\n")
    );
    assert_eq!(scores(engine.protocol(), &cpu), scores(engine.protocol(), &on_gpu));
    // The test can fail: some runs succeed and some do not.
    let successes = cpu.iter().filter(|r| r.success).count();
    assert!(successes > 0 && successes < cpu.len(), "{successes} of {}", cpu.len());
    for (c, g) in cpu.iter().zip(&on_gpu) {
        if let (Some(a), Some(b)) = (c.swing_up_time, g.swing_up_time) {
            assert!((a - b).abs() <= 0.05, "{:?}: CPU {a}, GPU {b}", c.spec);
        }
    }
}

/// The peer's law (Energy PFL, `dfki-energy-pfl`) runs on the GPU too, with its own
/// catch (no latch). Its swing-up pumps for seconds with the elbow spinning, so f32
/// round-off grows along the run (see the trajectory test below): on the deterministic
/// criteria of dfki-v1, 10 of 252 runs differ (measured on lavapipe: 29 successes on
/// the CPU, 25 on the GPU), each one a run that one side swings up late, after 4.5 s,
/// where the two trajectories have separated; every run caught earlier agrees, at the
/// same time.
#[test]
fn the_energy_pfl_peer_agrees_except_late_swing_ups() {
    let gpu = software_gpu();
    let protocol = v1_with(&["model", "torque_step_response", "time_delay"]);
    let peer = Scenario::preset("dfki-energy-pfl").expect("preset");
    let engine = Engine::new(protocol, &peer, 0).expect("engine");
    let cpu = engine.run_cpu(&mut |_| Ok(())).expect("cpu");
    let on_gpu = engine
        .run_gpu(&gpu, pendubot_batch::Precision::F32, &mut |_| Ok(()))
        .expect("gpu");
    let differ = disagreements(&engine, &cpu, &on_gpu);
    assert!(
        differ.len() <= 13,
        "{} runs differ:\n{}",
        differ.len(),
        differ.join("\n")
    );
    let late = 4.5;
    for (c, g) in cpu.iter().zip(&on_gpu) {
        let first = c
            .swing_up_time
            .into_iter()
            .chain(g.swing_up_time)
            .fold(f64::INFINITY, f64::min);
        if c.success != g.success {
            assert!(first > late, "{:?} differs, swung up at {first} s", c.spec);
        }
        if let (Some(a), Some(b)) = (c.swing_up_time, g.swing_up_time)
            && a.min(b) < late
        {
            assert!((a - b).abs() <= 0.05, "{:?}: CPU {a}, GPU {b}", c.spec);
        }
    }
    // Measured: 29 successes on the CPU, 25 on the GPU, 3 of them before 4.5 s.
    let early = cpu.iter().filter(|r| r.swing_up_time.is_some_and(|t| t < late)).count();
    assert!(early >= 2, "only {early} runs swing up before {late} s");
}

/// In f64 the GPU judges every run as the CPU does, the peer's slow swing-ups too:
/// all 672 runs of dfki-v1 for `dfki-energy-pfl` succeed or fail as on the CPU, at the
/// same step (in f32, 36 differ), so the scores are the CPU's. The goal is 99 %; on
/// lavapipe it is every run.
#[test]
fn in_f64_every_run_of_the_peer_is_judged_as_on_the_cpu() {
    let gpu = software_gpu();
    let peer = Scenario::preset("dfki-energy-pfl").expect("preset");
    let engine = Engine::new(Protocol::load("dfki-v1").expect("v1"), &peer, 0).expect("engine");
    let cpu = engine.run_cpu(&mut |_| Ok(())).expect("cpu");
    let on_gpu = engine
        .run_gpu(&gpu, pendubot_batch::Precision::F64, &mut |_| Ok(()))
        .expect("gpu");
    assert_eq!(cpu.len(), 672);
    let differ = disagreements(&engine, &cpu, &on_gpu);
    assert!(
        differ.is_empty(),
        "{} runs differ:\n{}",
        differ.len(),
        differ.join("\n")
    );
    for (c, g) in cpu.iter().zip(&on_gpu) {
        assert_eq!(c.swing_up_time, g.swing_up_time, "{:?}", c.spec);
        assert!(
            (c.peak_torque - g.peak_torque).abs() <= 1e-9 * c.peak_torque,
            "{:?}",
            c.spec
        );
    }
    assert_eq!(scores(engine.protocol(), &cpu), scores(engine.protocol(), &on_gpu));
    // Not a trivial protocol: some runs succeed, others not.
    let successes = cpu.iter().filter(|r| r.success).count();
    assert!(successes > 30 && successes < 640, "{successes} of 672");
}

/// `pendubot robustness --backend gpu` prints the leaderboard's row, as on the CPU.
#[test]
fn the_command_runs_on_the_gpu_and_prints_the_cpus_table() {
    let dir = tempfile::tempdir().expect("dir");
    let protocol = dir.path().join("delay.toml");
    let mut text = std::fs::read_to_string("assets/protocols/dfki-v1.toml").expect("v1");
    // Only the time delay criterion: a quick run.
    let at = text.find("[[criterion]]").expect("criteria");
    let delay = text.find("name = \"time_delay\"").expect("time delay");
    let start = text[..delay].rfind("[[criterion]]").expect("its table");
    text.replace_range(at..start, "");
    std::fs::write(&protocol, text).expect("write");
    let p = protocol.to_string_lossy().into_owned();
    // "gpu f64": the GPU batch in f64.
    let table = |backend: &str| {
        let (backend_name, precision) = backend.split_once(' ').unwrap_or((backend, "f32"));
        let mut args = vec![
            "robustness",
            "--scenario",
            "dfki-pendubot",
            "--protocol",
            &p,
            "--backend",
            backend_name,
        ];
        if backend_name == "gpu" {
            args.extend(["--precision", precision]);
        }
        let o = pendubot(&args);
        assert!(o.status.success(), "{backend}: {}", stderr(&o));
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        let label = match backend {
            "gpu" => "GPU f32",
            "gpu f64" => "GPU f64",
            _ => "CPU f64",
        };
        assert!(out.lines().next().is_some_and(|l| l.contains(label)), "{out}");
        out.lines().skip(1).collect::<Vec<_>>().join("\n")
    };
    let gpu = table("gpu");
    assert!(gpu.starts_with("| Time delay | Overall |"), "{gpu}");
    assert_eq!(gpu, table("cpu"));
    assert_eq!(table("gpu f64"), table("cpu"));
}

/// The peer's law on the GPU is the CPU's: the first seconds of its swing-up from
/// hanging (the kick, then the energy shaping, on the nominal plant and 20 ms late)
/// follow the CPU's trajectory to f32 round-off, which grows along the swings.
#[test]
fn the_energy_pfl_swing_up_follows_the_cpus_trajectory() {
    let gpu = software_gpu();
    let protocol = v1_with(&["model", "time_delay"]);
    let peer = Scenario::preset("dfki-energy-pfl").expect("preset");
    let engine = Engine::new(protocol, &peer, 0).expect("engine");
    let specs = engine.specs();
    for spec in [specs[0], specs[specs.len() - 11]] {
        for seconds in [0.5, 1.0, 2.0, 3.0, 4.0] {
            let mut setup = engine.setup(&spec).expect("setup");
            setup.duration = seconds;
            let judge = JudgeBox {
                tolerance: [0.0; 4],
                stop_inside: false,
            };
            let on_gpu = run_gpu_judged(
                &gpu,
                std::slice::from_ref(&setup),
                judge,
                GpuBatchOptions::default(),
                &mut |_| Ok(()),
                Stop::process(),
            )
            .expect("gpu")[0];
            let mut sim = setup.simulation();
            for _ in 0..(seconds / setup.config.dt).round() as u32 {
                sim.step().expect("step");
            }
            let a = sim.state().error_from_top();
            let b = on_gpu.last_state.error_from_top();
            let gap = a.iter().zip(&b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            // Measured: about 5e-6 at 1 s, 1e-4 at 2 s, 1e-3 at 4 s.
            let bound = if seconds <= 1.0 { 2e-5 } else { 1e-2 };
            assert!(gap < bound, "{spec:?} {seconds} s: CPU {a:?} GPU {b:?}, gap {gap:e}");
        }
    }
}
