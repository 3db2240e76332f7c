//! Closed-loop RK4 steps per second on one core (issue: at least 10 million).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    reason = "benchmarks fail loudly"
)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pendubot_core::scenario::Scenario;

#[path = "common/real_plant.rs"]
mod real_plant;
use real_plant::real_plant;

const STEPS: u64 = 100_000;

fn closed_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("closed-loop RK4");
    group.throughput(Throughput::Elements(STEPS));
    for name in ["book-sim", "pfl"] {
        let setup = Scenario::preset(name).expect("preset").setup().expect("valid");
        group.bench_function(format!("{name}, {STEPS} steps at 1 ms"), |b| {
            b.iter(|| {
                let mut sim = setup.simulation();
                for _ in 0..STEPS {
                    if sim.step().is_err() {
                        break;
                    }
                }
                std::hint::black_box(sim.state())
            })
        });
    }
    // Every effect of a real plant on (the general path).
    let setup = real_plant().setup().expect("valid");
    group.bench_function(format!("book-sim, every effect on, {STEPS} steps at 1 ms"), |b| {
        b.iter(|| {
            let mut sim = setup.simulation();
            for _ in 0..STEPS {
                if sim.step().is_err() {
                    break;
                }
            }
            std::hint::black_box(sim.state())
        })
    });
    let setup = Scenario::preset("book-sim").expect("preset").setup().expect("valid");
    group.bench_function("book-sim, sample() every step (the app's worker)", |b| {
        b.iter(|| {
            let mut sim = setup.simulation();
            let mut acc = 0.0;
            for _ in 0..STEPS {
                if sim.step().is_err() {
                    break;
                }
                acc += sim.sample().lyapunov;
            }
            std::hint::black_box(acc)
        })
    });
    group.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
