//! Two controllers side by side (`--compare`, `--compare-set`): the compare frame's
//! regression image, the second arm where its kinematics put it, the frame without a
//! comparison unchanged, and a compared scenario that fails to load.
//!
//! References in tests/snapshots/ come from lavapipe (see tests/render.rs);
//! `UPDATE_SNAPSHOTS=1 cargo test --test compare` rewrites them.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

mod common;
use common::{assert_rejected_with, frame_maker, pendubot};
#[path = "common/snapshot.rs"]
mod snapshot;
use snapshot::{check_snapshot, read_png};

use glam::Vec2;
use pendubot_app::headless::{FrameSpec, Recording};
use pendubot_app::ui::ViewMode;
use pendubot_core::scenario::Scenario;
use pendubot_render::ArmLayout;

fn spec(size: [u32; 2], view: ViewMode) -> FrameSpec {
    FrameSpec {
        size,
        scale: 1.0,
        view,
        dark: true,
    }
}

/// `hanging` beside itself under Spong's PFL, as `--compare-set swing.law=pfl` makes it.
fn energy_vs_pfl() -> (Scenario, Scenario, [String; 2]) {
    let hanging = Scenario::preset("hanging").expect("preset");
    let mut pfl = hanging.clone();
    pfl.set("swing.law=pfl").expect("law");
    let names = ["hanging".to_string(), "hanging + swing.law=pfl".to_string()];
    (hanging, pfl, names)
}

#[test]
fn a_compare_frame_matches_its_reference() {
    let (hanging, pfl, names) = energy_vs_pfl();
    let mut rec = Recording::new(hanging)
        .expect("valid")
        .with_compare(pfl, names)
        .expect("one clock");
    rec.advance_to(20.0).expect("no divergence");
    let compared = rec.compare.as_ref().expect("the compared run");
    assert_eq!(compared.steps(), rec.sim.steps(), "both at the same step");
    // PFL balances within the first second; the energy law is still pumping.
    assert!(compared.switched().is_some_and(|(t, _)| t < 1.0));
    assert!(rec.sim.switched().is_none());
    let size = [1280, 720];
    let px = frame_maker()
        .render(&mut rec.app, &spec(size, ViewMode::Full))
        .expect("rendered");
    check_snapshot("compare_hanging_pfl_20s", size, &px);
}

#[test]
fn the_second_arm_lies_where_its_kinematics_put_it() {
    // Two starts, no history (t = 0): the first arm at q1 = -pi/2 (hanging), the
    // second at q1 = 0.4, q2 = 1.9.
    let (hanging, mut other, _) = energy_vs_pfl();
    other.set("initial.q1=0.4").expect("q1");
    other.set("initial.q2=1.9").expect("q2");
    let names = ["a".to_string(), "b".to_string()];
    let mut rec = Recording::new(hanging.clone())
        .expect("valid")
        .with_compare(other, names)
        .expect("one clock");
    let (w, h) = (500u32, 400u32);
    let px = frame_maker()
        .render(&mut rec.app, &spec([w, h], ViewMode::Arm))
        .expect("rendered");
    let margin = 8.0;
    let lengths = hanging.model().expect("model").lengths;
    let layout = ArmLayout::new(Vec2::new(w as f32 - 2.0 * margin, h as f32 - 2.0 * margin), lengths);
    let (elbow, tip) = layout.joints(lengths, 0.4, 1.9);
    let teal = |p: Vec2| {
        let (x, y) = ((p.x + margin).round() as u32, (p.y + margin).round() as u32);
        let i = 4 * (y * w + x) as usize;
        let [r, g, b] = [px[i], px[i + 1], px[i + 2]].map(i32::from);
        g > r + 60 && b > r + 60
    };
    for p in [layout.shoulder.lerp(elbow, 0.6), elbow.lerp(tip, 0.5)] {
        assert!(teal(p), "the compared arm at {p}");
    }
    // And not where the first arm hangs with nothing over it.
    let (_, first_tip) = layout.joints(lengths, -std::f64::consts::FRAC_PI_2, 0.0);
    assert!(!teal(layout.shoulder.lerp(first_tip, 0.8)));
}

#[test]
fn without_a_comparison_render_draws_the_reference_frame() {
    // The command line's frame at t = 5 s is tests/render.rs's book_sim_5s reference.
    let dir = tempfile::tempdir().expect("temp dir");
    let png = dir.path().join("frame.png");
    let o = pendubot(&[
        "render",
        "--at",
        "5",
        "--size",
        "1280x720",
        "--out",
        png.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (w, h, px) = read_png(&png).expect("a PNG");
    check_snapshot("book_sim_5s", [w, h], &px);
}

#[test]
fn export_runs_both_on_the_frames_clock() {
    let dir = tempfile::tempdir().expect("temp dir");
    let clip = dir.path().join("clip");
    let o = pendubot(&[
        "export",
        "--scenario",
        "hanging",
        "--compare",
        "pfl",
        "--size",
        "160x120",
        "--view",
        "arm",
        "--to",
        "1",
        "--fps",
        "2",
        "--out",
        clip.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(common::names_in(&clip).len(), 3, "t = 0, 0.5, 1");
}

#[test]
fn a_compared_scenario_that_fails_to_load_is_refused_before_anything_is_written() {
    let inputs = tempfile::tempdir().expect("temp dir");
    let bad = inputs.path().join("bad.toml");
    std::fs::write(&bad, "name = \"bad\"\n[gains]\nkp = \"a\"\n").expect("write");
    let bad = bad.to_str().expect("utf-8");
    let loader = Scenario::load(bad).expect_err("malformed").to_string();
    assert!(loader.contains("line 3"), "{loader}");
    for (command, out) in [("render", "f.png"), ("export", "clip"), ("export", "clip.gif")] {
        let first_line = loader.lines().next().unwrap_or_default();
        assert_rejected_with(&[command, "--compare", bad], &[("--out", out)], first_line);
        assert_rejected_with(
            &[command, "--compare", "no-such-preset"],
            &[("--out", out)],
            "--compare: unknown scenario 'no-such-preset'",
        );
        assert_rejected_with(
            &[command, "--compare-set", "gains.kq=1"],
            &[("--out", out)],
            "--compare-set gains.kq=1: unknown key 'gains.kq'",
        );
        assert_rejected_with(
            &[command, "--compare-set", "swing.law"],
            &[("--out", out)],
            "--compare-set swing.law: expected KEY=VALUE",
        );
        assert_rejected_with(
            &[command, "--compare-set", "sim.dt=0.002"],
            &[("--out", out)],
            "both must share one clock",
        );
    }
    // The window checks it before it opens (and needs no display to say so).
    let o = pendubot(&["app", "--compare", "no-such-preset"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--compare: unknown scenario"));
}

/// Presentation mode's trace draws the compared run over the main one, in the compared
/// run's colour; without a comparison, none of it. (Its frame is laid out at the
/// presentation zoom, as the window lays it out.)
#[test]
fn presentation_mode_draws_the_compared_run_in_its_trace() {
    use pendubot_render::arm::COMPARE_RGB;
    let (hanging, pfl, names) = energy_vs_pfl();
    let (w, h) = (1280u32, 720u32);
    let frame = |compare: bool| {
        let rec = Recording::new(hanging.clone()).expect("valid");
        let mut rec = if compare {
            rec.with_compare(pfl.clone(), names.clone()).expect("one clock")
        } else {
            rec
        };
        rec.advance_to(20.0).expect("no divergence");
        rec.app.settings_mut().presentation = true;
        frame_maker()
            .render(&mut rec.app, &spec([w, h], ViewMode::Full))
            .expect("rendered")
    };
    // Pixels of the compared colour right of the arm (at most 60 % of the width).
    let in_trace = |px: &[u8]| {
        px.chunks_exact(4)
            .enumerate()
            .filter(|(i, p)| {
                (*i as u32 % w) as f32 > 0.62 * w as f32
                    && p[..3].iter().zip(COMPARE_RGB).all(|(a, b)| a.abs_diff(b) < 40)
            })
            .count()
    };
    let (plain, over) = (frame(false), frame(true));
    assert_eq!(in_trace(&plain), 0, "the compared colour without a comparison");
    assert!(
        in_trace(&over) > 300,
        "no compared run in the trace: {}",
        in_trace(&over)
    );
}
