//! One robustness score: the dfki-v1 protocol (672 runs of at most 5000 steps) on the
//! CPU, all cores, for the controller of the `dfki-pendubot` preset (the energy law
//! with kP = 3, kD = 0.2, kE = 0.05, a Riccati catch and re-engaging). The goal is under
//! 1 s on the 2-core CI machine. Under the `any` success test a run stops at its first
//! success, so the time depends on the controller: a perfect one is faster. The same
//! scores on the GPU batch (lavapipe on that machine) beside them.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    reason = "benchmarks fail loudly"
)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pendubot_batch::robustness::{Engine, Protocol, scores};
use pendubot_core::scenario::Scenario;

/// The dfki-pendubot preset's controller on book-sim (the protocol sets the plant).
fn controller() -> Scenario {
    let mut s = Scenario::preset("book-sim").expect("preset");
    for set in ["gains.kp=3", "gains.kd=0.2", "gains.ke=0.05", "switch.reswing=true"] {
        s.set(set).expect("key");
    }
    s
}

fn score(c: &mut Criterion) {
    let scenario = controller();
    let mut group = c.benchmark_group("robustness");
    group.sample_size(10);
    for name in ["dfki-v1", "dfki-v2"] {
        let protocol = Protocol::load(name).expect("protocol");
        let runs = protocol.runs() as u64;
        let engine = Engine::new(protocol, &scenario, 0).expect("engine");
        group.throughput(Throughput::Elements(runs));
        group.bench_function(
            format!("{name} score, CPU f64, {} threads", rayon::current_num_threads()),
            |b| {
                b.iter(|| {
                    let records = engine.run_cpu(&mut |_| Ok(())).expect("runs");
                    std::hint::black_box(scores(engine.protocol(), &records))
                })
            },
        );
    }
    group.finish();
}

/// The setups alone: every run's scenario validated and built (a Riccati solve each).
fn setups(c: &mut Criterion) {
    let scenario = controller();
    let engine = Engine::new(Protocol::load("dfki-v1").expect("v1"), &scenario, 0).expect("engine");
    let specs = engine.specs();
    let mut group = c.benchmark_group("robustness setups");
    group.throughput(Throughput::Elements(specs.len() as u64));
    group.bench_function("dfki-v1, one thread", |b| {
        b.iter(|| {
            for spec in &specs {
                std::hint::black_box(engine.setup(spec).expect("setup"));
            }
        })
    });
    group.finish();
}

/// One score on the GPU batch (f32, the headless adapter: lavapipe here), setups
/// included, the adapter made once outside the timing.
fn score_gpu(c: &mut Criterion) {
    let scenario = controller();
    let gpu = pendubot_gpu::headless(None).expect("a headless adapter (lavapipe)");
    let name = pendubot_gpu::describe(&gpu.adapter.get_info());
    let mut group = c.benchmark_group("robustness");
    group.sample_size(10);
    for protocol in ["dfki-v1", "dfki-v2"] {
        let protocol = Protocol::load(protocol).expect("protocol");
        let runs = protocol.runs() as u64;
        let label = format!("{} score, GPU f32, {name}", protocol.name);
        let engine = Engine::new(protocol, &scenario, 0).expect("engine");
        group.throughput(Throughput::Elements(runs));
        group.bench_function(label, |b| {
            b.iter(|| {
                let records = engine
                    .run_gpu(&gpu, pendubot_batch::Precision::F32, &mut |_| Ok(()))
                    .expect("runs");
                std::hint::black_box(scores(engine.protocol(), &records))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, score, score_gpu, setups);
criterion_main!(benches);
