//! Pendubot-steps per second of the batch: the CPU on all cores (rayon, f64; goal
//! 2e7 on the 2-core CI machine) and the GPU compute shader (f32; here a software
//! adapter, lavapipe). A 32 x 32 start map of book-sim over 5 s: 5.1 million steps.
//! The same map with every effect of a real plant on (issue 11: `benches/common/real_plant.rs`), on
//! both. Also the cost of building the cells' setups of a 64 x 64 gain map (patched
//! from one validated setup), to set against the run itself (64 x 64 x 20 s on the CPU).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pendubot::batch::{Axis, CellSetups, MapSpec, run_cpu, run_gpu};
use pendubot::scenario::Scenario;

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
    let gpu = pendubot::gpu::headless(None).expect("a GPU adapter (software is fine)");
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
            format!("CPU f64, {} threads, 32x32 x 5 s{label}", rayon::current_num_threads()),
            |b| b.iter(|| std::hint::black_box(run_cpu(&scenario, &spec).expect("CPU map"))),
        );
        group.bench_function(format!("GPU f32, {name}, 32x32 x 5 s{label}"), |b| {
            b.iter(|| std::hint::black_box(run_gpu(&gpu, &scenario, &spec).expect("GPU map")))
        });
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

criterion_group!(benches, batch, cell_setups);
criterion_main!(benches);
