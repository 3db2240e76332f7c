//! Frame preparation on the CPU (UI build, decimation, tessellation) with one hour of
//! history at 1 kHz in every trace (issue: median under 4 ms).

use criterion::{Criterion, criterion_group, criterion_main};
use pendubot::cli::headless::Recording;
use pendubot::scenario::Scenario;
use pendubot::ui::{History, ViewMode};

fn frame_preparation(c: &mut Criterion) {
    let mut scenario = Scenario::preset("hanging").expect("preset");
    scenario.set("sim.duration=3600").expect("duration");
    let mut rec = Recording::new(scenario).expect("valid");
    rec.advance_to(3600.0);
    assert_eq!(rec.app.data().traces.q1.len(), 3_600_001);
    let ctx = egui::Context::default();
    let input = || egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(1280.0, 800.0))),
        ..Default::default()
    };
    let mut group = c.benchmark_group("frame preparation, 1 h of history at 1 kHz");
    for (name, history) in [
        ("last 30 s", History::LastSeconds(30.0)),
        ("everything", History::Everything),
    ] {
        rec.app.set_view(ViewMode::Full);
        rec.app.settings_mut().history = history;
        group.bench_function(name, |b| {
            b.iter(|| {
                let output = ctx.run_ui(input(), |ui| rec.app.ui(ui));
                let primitives = ctx.tessellate(output.shapes, output.pixels_per_point);
                std::hint::black_box(primitives.len())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, frame_preparation);
criterion_main!(benches);
