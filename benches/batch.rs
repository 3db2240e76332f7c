//! Pendubot-steps per second of the batch: the CPU on all cores (rayon, f64, in the
//! widest vector lanes the CPU has; goal 6e7 on the 2-core CI machine) and the GPU
//! compute shader (f32; here a software adapter, lavapipe). The CPU batch also with
//! each kind of lanes (scalar step, AVX2, AVX-512) side by side. A 32 x 32 start map of book-sim over 5 s: 5.1 million steps.
//! The same map with every effect of a real plant on (`benches/common/real_plant.rs`), on
//! both. Also the cost of building the cells' setups of a 64 x 64 gain map (patched
//! from one validated setup), to set against the run itself (64 x 64 x 20 s on the CPU).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    reason = "benchmarks fail loudly"
)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pendubot_batch::{Axis, CellSetups, CpuLanes, MapSpec, run_cpu, run_cpu_cells_with, run_gpu};
use pendubot_core::cancel::Stop;
use pendubot_core::scenario::Scenario;

#[path = "common/real_plant.rs"]
mod real_plant;
use real_plant::real_plant;

fn spec() -> MapSpec {
    MapSpec {
        x: Axis::parse("initial.q1:-3.1416:3.1416").expect("axis"),
        y: Axis::parse("initial.q2:-3.1416:3.1416").expect("axis"),
        width: 32,
        height: 32,
        duration: 5.0,
    }
}

fn batch(c: &mut Criterion) {
    let spec = spec();
    let gpu = pendubot_gpu::headless(None).expect("a GPU adapter (software is fine)");
    let name = gpu.adapter.get_info().name;
    let mut group = c.benchmark_group("batch");
    group.sample_size(10);
    for (label, scenario) in [
        ("", Scenario::preset("book-sim").expect("preset")),
        (", every effect on", real_plant()),
    ] {
        let steps = (spec.cells() as f64 * (spec.duration / scenario.sim.dt).round()) as u64;
        group.throughput(Throughput::Elements(steps));
        group.bench_function(
            format!(
                "CPU f64 {}, {} threads, 32x32 x 5 s{label}",
                CpuLanes::best().as_str(),
                rayon::current_num_threads()
            ),
            |b| b.iter(|| std::hint::black_box(run_cpu(&scenario, &spec).expect("CPU map"))),
        );
        group.bench_function(format!("GPU f32, {name}, 32x32 x 5 s{label}"), |b| {
            b.iter(|| std::hint::black_box(run_gpu(&gpu, &scenario, &spec).expect("GPU map")))
        });
    }
    group.finish();
}

/// The CPU batch with each kind of lanes this CPU has, on book-sim's start and gain
/// maps, a gain map of dfki-pendubot (500 Hz hold, 6 N m limit) and the real plant's
/// start map (every effect on: the general path).
fn cpu_lanes(c: &mut Criterion) {
    let mut group = c.benchmark_group("cpu lanes");
    group.sample_size(10);
    let dfki = MapSpec {
        x: Axis::parse("gains.ke:0.01:0.5").expect("axis"),
        y: Axis::parse("gains.kd:0.05:1").expect("axis"),
        ..spec()
    };
    let gains = MapSpec {
        x: Axis::parse("gains.ke:1:40").expect("axis"),
        y: Axis::parse("gains.kd:0.1:2").expect("axis"),
        ..spec()
    };
    for (preset, map, spec, scenario) in [
        (
            "book-sim",
            "start",
            spec(),
            Scenario::preset("book-sim").expect("preset"),
        ),
        ("book-sim", "gain", gains, Scenario::preset("book-sim").expect("preset")),
        (
            "dfki-pendubot",
            "gain",
            dfki,
            Scenario::preset("dfki-pendubot").expect("preset"),
        ),
        ("real plant", "start", spec(), real_plant()),
    ] {
        let steps = (spec.cells() as f64 * (spec.duration / scenario.sim.dt).round()) as u64;
        group.throughput(Throughput::Elements(steps));
        for lanes in [CpuLanes::Scalar, CpuLanes::Avx2, CpuLanes::Avx512] {
            if !lanes.is_available() {
                continue;
            }
            group.bench_function(format!("{preset} {map} map 32x32 x 5 s, {}", lanes.as_str()), |b| {
                b.iter(|| {
                    let mut balanced = 0;
                    run_cpu_cells_with(
                        lanes,
                        &scenario,
                        &spec,
                        0..spec.cells(),
                        &mut |_, outcomes| {
                            balanced += outcomes.iter().filter(|o| o.balanced).count();
                            Ok(())
                        },
                        &|_| {},
                        Stop::process(),
                    )
                    .expect("CPU map");
                    std::hint::black_box(balanced)
                })
            });
        }
    }
    group.finish();
}

fn cell_setups(c: &mut Criterion) {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let spec = MapSpec {
        x: Axis::parse("gains.ke:1:40").expect("axis"),
        y: Axis::parse("gains.kd:0.1:2").expect("axis"),
        width: 64,
        height: 64,
        duration: 20.0,
    };
    let mut group = c.benchmark_group("cell setups");
    group.throughput(Throughput::Elements(spec.cells() as u64));
    group.bench_function("64x64 gain map of book-sim", |b| {
        b.iter(|| {
            let mut cells = CellSetups::new(&scenario, &spec).expect("valid map");
            std::hint::black_box(cells.setups(0..spec.cells()).expect("setups"))
        })
    });
    group.finish();
}

criterion_group!(benches, batch, cpu_lanes, cell_setups);
criterion_main!(benches);
