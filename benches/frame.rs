//! Frame preparation on the CPU (UI build, decimation, tessellation) with one hour of
//! history at 1 kHz in every trace (issue: median under 4 ms); one full 1280x720
//! frame drawn on the headless adapter and read back; and the PNG settings an export
//! frame could be encoded with (the one the exports use was chosen here).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    reason = "benchmarks fail loudly"
)]

use criterion::{Criterion, criterion_group, criterion_main};
use pendubot_app::headless::{FrameMaker, FrameSpec, Recording};
use pendubot_app::ui::{History, ViewMode};
use pendubot_core::scenario::Scenario;

fn frame_preparation(c: &mut Criterion) {
    let mut scenario = Scenario::preset("hanging").expect("preset");
    scenario.set("sim.duration=3600").expect("duration");
    let mut rec = Recording::new(scenario).expect("valid");
    rec.advance_to(3600.0).expect("no divergence");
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

/// An export's frame: book-sim at 2 s, 1280x720, the full view, dark.
const SPEC: FrameSpec = FrameSpec {
    size: [1280, 720],
    scale: 1.0,
    view: ViewMode::Full,
    dark: true,
};

fn export_frame() -> (FrameMaker, Recording) {
    let maker = FrameMaker::new(None).expect("a software adapter (install mesa-vulkan-drivers)");
    let mut rec = Recording::new(Scenario::preset("book-sim").expect("preset")).expect("valid");
    rec.advance_to(2.0).expect("no divergence");
    (maker, rec)
}

/// The whole frame as `export` makes it: UI build, render on the adapter, readback.
fn full_frame(c: &mut Criterion) {
    let (mut maker, mut rec) = export_frame();
    let mut pixels = Vec::new();
    c.bench_function("full frame 1280x720 on the headless adapter", |b| {
        b.iter(|| {
            let pending = maker.begin(&mut rec.app, &SPEC).expect("submitted");
            maker.finish(pending, &mut pixels).expect("read back");
            std::hint::black_box(pixels.len())
        })
    });
}

/// Lossless PNG settings for one export frame: time, and the size printed once.
fn png_settings(c: &mut Criterion) {
    let (mut maker, mut rec) = export_frame();
    let rgba = maker.render(&mut rec.app, &SPEC).expect("a frame");
    let [w, h] = SPEC.size;
    let encode = |deflate: png::DeflateCompression, filter: png::Filter, out: &mut Vec<u8>| {
        out.clear();
        let mut encoder = png::Encoder::new(&mut *out, w, h);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_deflate_compression(deflate);
        encoder.set_filter(filter);
        let mut writer = encoder.write_header().expect("header");
        writer.write_image_data(&rgba).expect("data");
        writer.finish().expect("finished");
    };
    use png::DeflateCompression::{FdeflateUltraFast, Level, NoCompression};
    use png::Filter::{Adaptive, NoFilter, Paeth, Sub, Up};
    let settings = [
        ("ultrafast, adaptive", FdeflateUltraFast, Adaptive),
        ("ultrafast, up", FdeflateUltraFast, Up),
        ("ultrafast, sub", FdeflateUltraFast, Sub),
        ("ultrafast, paeth", FdeflateUltraFast, Paeth),
        ("ultrafast, none", FdeflateUltraFast, NoFilter),
        ("level 1, up", Level(1), Up),
        ("level 6, adaptive", Level(6), Adaptive),
        ("stored", NoCompression, NoFilter),
    ];
    let mut group = c.benchmark_group("png of a 1280x720 export frame");
    let mut out = Vec::new();
    for (name, deflate, filter) in settings {
        encode(deflate, filter, &mut out);
        eprintln!("{name}: {} bytes", out.len());
        group.bench_function(name, |b| {
            b.iter(|| {
                encode(deflate, filter, &mut out);
                std::hint::black_box(out.len())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, frame_preparation, full_frame, png_settings);
criterion_main!(benches);
