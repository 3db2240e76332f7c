//! Headless rendering: regression images, a geometric check that no stale reference
//! can fool, determinism, and the `render`/`export` commands' bad inputs.
//!
//! The references in tests/snapshots/ come from the software renderer CI uses (Mesa's
//! lavapipe). On a mismatch the test writes NAME.new.png and NAME.diff.png beside the
//! reference; `UPDATE_SNAPSHOTS=1 cargo test` rewrites the references.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

mod common;
use common::{assert_rejected_with, pendubot};
#[path = "common/snapshot.rs"]
mod snapshot;
use snapshot::{check_snapshot, read_png};
use std::sync::{Mutex, OnceLock};

use glam::Vec2;
use pendubot_app::headless::{FrameMaker, FrameSpec, Recording};
use pendubot_app::ui::ViewMode;
use pendubot_core::scenario::Scenario;
use pendubot_render::{ArmLayout, ArmPalette};

/// One renderer for the whole file: a software adapter, or a loud failure.
fn maker() -> &'static Mutex<FrameMaker> {
    static MAKER: OnceLock<Mutex<FrameMaker>> = OnceLock::new();
    MAKER.get_or_init(|| {
        let m = common::frame_maker();
        eprintln!("rendering on {}", m.adapter_name());
        Mutex::new(m)
    })
}

fn render(scenario: Scenario, at: f64, spec: FrameSpec) -> Vec<u8> {
    let mut rec = Recording::new(scenario).expect("valid scenario");
    rec.advance_to(at).expect("no divergence");
    let mut m = maker().lock().unwrap_or_else(|p| p.into_inner());
    // A fresh renderer state per image, so each image stands alone.
    *m = FrameMaker::new(None).expect("software adapter");
    m.render(&mut rec.app, &spec).expect("rendered")
}

fn spec(w: u32, h: u32, view: ViewMode) -> FrameSpec {
    FrameSpec {
        size: [w, h],
        scale: 1.0,
        view,
        dark: true,
    }
}

fn upright() -> Scenario {
    let mut s = Scenario::preset("book-sim").expect("preset");
    s.set("initial.q1=1.5707963267948966").expect("q1");
    s
}

/// The regression images: reference name, scenario, time rendered, size and view.
#[test]
fn snapshots_match_their_references() {
    let preset = |name: &str| Scenario::preset(name).expect("preset");
    let table: [(&str, Scenario, f64, [u32; 2], ViewMode); 6] = [
        ("upright", upright(), 0.0, [480, 480], ViewMode::Arm),
        ("hanging", preset("hanging"), 0.0, [480, 480], ViewMode::Arm),
        ("book_sim_5s", preset("book-sim"), 5.0, [1280, 720], ViewMode::Full),
        ("balanced", preset("book-sim"), 165.0, [1280, 720], ViewMode::Full),
        ("phase", preset("book-sim"), 60.0, [640, 480], ViewMode::Phase),
        ("traces", preset("hanging"), 20.0, [800, 600], ViewMode::Traces),
    ];
    // Every image is checked before the test fails, so one run names all that differ.
    let failures: Vec<String> = table
        .into_iter()
        .filter_map(|(name, scenario, at, [w, h], view)| {
            let px = render(scenario, at, spec(w, h, view));
            std::panic::catch_unwind(|| check_snapshot(name, [w, h], &px))
                .err()
                .map(|e| {
                    e.downcast_ref::<String>()
                        .cloned()
                        .unwrap_or_else(|| format!("{name}: mismatch"))
                })
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn pixel(rgba: &[u8], w: u32, p: Vec2) -> [u8; 3] {
    let (x, y) = (p.x.round() as u32, p.y.round() as u32);
    let i = 4 * (y * w + x) as usize;
    [rgba[i], rgba[i + 1], rgba[i + 2]]
}

fn close(a: [u8; 3], c: [f32; 4]) -> bool {
    a.iter().zip(c).all(|(x, y)| (f32::from(*x) - y * 255.0).abs() < 40.0)
}

#[test]
fn the_trajectory_laws_reference_shows_as_a_ghost_arm_where_the_reference_is() {
    use pendubot_app::ui::reference::{Reference, ReferenceKind};
    // The TVLQR preset started 1.2 rad off its trajectory: at t = 0 the reference
    // hangs straight down while the arm points out to the side.
    let mut tracked = Scenario::preset("dfki-tvlqr").expect("preset");
    tracked.set("initial.q1=-0.37").expect("q1");
    let mut untracked = tracked.clone();
    untracked.set("swing.law=energy").expect("law");
    let (w, h) = (480u32, 480u32);
    let lengths = tracked.model().expect("model").lengths;
    let margin = 8.0;
    let layout = ArmLayout::new(Vec2::new(w as f32 - 2.0 * margin, h as f32 - 2.0 * margin), lengths);
    let at = |p: Vec2| p + Vec2::splat(margin);
    let reference = Reference::of_scenario(&tracked)
        .expect("a trajectory")
        .at(0.0)
        .expect("from t = 0");
    let (elbow, tip) = layout.joints(lengths, reference.q1, reference.q2);
    let ghost = at(elbow.lerp(tip, 0.6));
    let [r, g, b] = ReferenceKind::Trajectory.rgb().map(i32::from);
    let tint = |c: [u8; 3]| {
        let [cr, cg, cb] = c.map(i32::from);
        // The ghost's hue: green well above red and blue, as in its colour.
        (cg - cr, cg - cb)
    };
    assert!(g - r > 60 && g - b > 60, "the colour is green");
    let with = pixel(&render(tracked, 0.0, spec(w, h, ViewMode::Arm)), w, ghost);
    let without = pixel(&render(untracked, 0.0, spec(w, h, ViewMode::Arm)), w, ghost);
    let (over_red, over_blue) = tint(with);
    assert!(over_red > 25 && over_blue > 25, "no ghost at {ghost}: {with:?}");
    let (over_red, over_blue) = tint(without);
    assert!(
        over_red < 10 && over_blue < 10,
        "a ghost with no trajectory law at {ghost}: {without:?}"
    );
}

#[test]
fn links_and_joints_lie_where_the_kinematics_put_them() {
    // Known angles, no history (t = 0): link 1 at 0.4 rad, link 2 at 1.9 rad from it.
    let (q1, q2) = (0.4, 1.9);
    let mut s = Scenario::preset("book-sim").expect("preset");
    s.set(&format!("initial.q1={q1}")).expect("q1");
    s.set(&format!("initial.q2={q2}")).expect("q2");
    let (w, h) = (500u32, 400u32);
    let px = render(s.clone(), 0.0, spec(w, h, ViewMode::Arm));
    let lengths = s.model().expect("model").lengths;
    // The arm view fills the central panel, inset by the panel's margin.
    let margin = 8.0;
    let size = Vec2::new(w as f32 - 2.0 * margin, h as f32 - 2.0 * margin);
    let layout = ArmLayout::new(size, lengths);
    let at = |p: Vec2| p + Vec2::splat(margin);
    let pal = ArmPalette::new(true);
    let (elbow, tip) = layout.joints(lengths, q1, q2);
    let shoulder = layout.shoulder;
    let mid1 = shoulder.lerp(elbow, 0.6);
    let mid2 = elbow.lerp(tip, 0.5);
    assert!(
        close(pixel(&px, w, at(mid1)), pal.link1),
        "link 1 at {mid1}: {:?}",
        pixel(&px, w, at(mid1))
    );
    assert!(
        close(pixel(&px, w, at(mid2)), pal.link2),
        "link 2 at {mid2}: {:?}",
        pixel(&px, w, at(mid2))
    );
    assert!(
        close(pixel(&px, w, at(elbow)), pal.joint),
        "elbow at {elbow}: {:?}",
        pixel(&px, w, at(elbow))
    );
    assert!(
        close(pixel(&px, w, at(tip)), pal.link2),
        "tip at {tip}: {:?}",
        pixel(&px, w, at(tip))
    );
    // And nothing of the arm where the mirrored angles would put it.
    let (elbow_m, tip_m) = layout.joints(lengths, std::f64::consts::PI - q1, -q2);
    for p in [shoulder.lerp(elbow_m, 0.6), elbow_m.lerp(tip_m, 0.5)] {
        let c = pixel(&px, w, at(p));
        assert!(
            !close(c, pal.link1) && !close(c, pal.link2),
            "unexpected arm pixels at {p}: {c:?}"
        );
    }
    // The link widths follow the layout: just beyond the radius is background.
    let n = (elbow - shoulder).normalize().perp();
    let outside = at(mid1 + n * (layout.link_radius() + 3.0));
    assert!(!close(pixel(&px, w, outside), pal.link1), "link 1 too thick");
}

#[test]
fn the_same_frame_gives_the_same_pixels() {
    let a = render(
        Scenario::preset("book-sim").expect("preset"),
        2.0,
        spec(640, 400, ViewMode::Full),
    );
    let b = render(
        Scenario::preset("book-sim").expect("preset"),
        2.0,
        spec(640, 400, ViewMode::Full),
    );
    assert!(a == b, "two renders of one frame differ");
    // And the frame is not blank: several distinct colours.
    let mut colours: Vec<&[u8]> = a.chunks_exact(4).collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 50);
}

/// Exit code 2, the message, and an empty output folder.
#[track_caller]
fn assert_rejected(args: &[&str], out_name: &str, message: &str) {
    assert_rejected_with(args, &[("--out", out_name)], message);
}

#[test]
fn render_rejects_bad_input() {
    assert_rejected(
        &["render", "--size", "0x100"],
        "f.png",
        "--size 0x100: both sides must be at least 1 pixel",
    );
    assert_rejected(
        &["render", "--size", "100"],
        "f.png",
        "--size 100: expected WIDTHxHEIGHT",
    );
    assert_rejected(&["render", "--size", "axb"], "f.png", "expected WIDTHxHEIGHT");
    assert_rejected(
        &["render", "--size", "100000x100"],
        "f.png",
        "this adapter draws at most",
    );
    assert_rejected(
        &["render", "--at", "-1"],
        "f.png",
        "--at -1: a time must be zero or positive",
    );
    assert_rejected(
        &["render", "--at", "999"],
        "f.png",
        "beyond the scenario's duration of 200 s",
    );
    assert_rejected(&["render", "--scale", "0"], "f.png", "--scale 0");
    assert_rejected(&["render"], "f.jpg", "give a file name ending in .png");
    assert_rejected(&["render", "--set", "gains.kq=1"], "f.png", "unknown key 'gains.kq'");
    assert_rejected(&["export", "--fps", "0"], "clip", "--fps 0");
    assert_rejected(
        &["export", "--from", "5", "--to", "1"],
        "clip",
        "--to 1 is before --from 5",
    );
}

#[test]
fn render_to_an_unwritable_place_fails_cleanly() {
    let o = pendubot(&["render", "--size", "64x64", "--out", "/nonexistent-dir/f.png"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent-dir"));
}

#[test]
fn render_and_export_write_what_they_say() {
    let dir = tempfile::tempdir().expect("temp dir");
    let png = dir.path().join("frame.png");
    let o = pendubot(&[
        "render",
        "--size",
        "320x200",
        "--view",
        "arm",
        "--at",
        "1",
        "--out",
        png.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (w, h, _) = read_png(&png).expect("a PNG");
    assert_eq!((w, h), (320, 200));
    // The same command gives the same bytes.
    let png2 = dir.path().join("frame2.png");
    let o = pendubot(&[
        "render",
        "--size",
        "320x200",
        "--view",
        "arm",
        "--at",
        "1",
        "--out",
        png2.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(&png).expect("read"), std::fs::read(&png2).expect("read"));
    // Frames exact in simulated time: from 0 to 1 s at 4 fps, speed 2: t = 0, 0.5, 1.
    let clip = dir.path().join("clip");
    let o = pendubot(&[
        "export",
        "--size",
        "160x120",
        "--view",
        "arm",
        "--to",
        "1",
        "--fps",
        "4",
        "--speed",
        "2",
        "--out",
        clip.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut names: Vec<String> = std::fs::read_dir(&clip)
        .expect("clip folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["frame_00000.png", "frame_00001.png", "frame_00002.png"]);
    let gif = dir.path().join("clip.gif");
    let o = pendubot(&[
        "export",
        "--size",
        "160x120",
        "--view",
        "arm",
        "--to",
        "1",
        "--fps",
        "4",
        "--speed",
        "2",
        "--out",
        gif.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&gif).expect("gif");
    assert_eq!(&bytes[..6], b"GIF89a");
}

#[test]
fn frame_times_are_exact_in_simulated_time() {
    let t: Vec<f64> = pendubot_app::headless::frame_times(0.0, 600.0, 30.0, 20.0)
        .expect("a valid clip")
        .collect();
    assert_eq!(
        t.len(),
        901,
        "8 minutes at 20x in 30 s of clip: 900 steps plus the first"
    );
    assert_eq!(t[0], 0.0);
    assert!((t[1] - 2.0 / 3.0).abs() < 1e-12);
    assert!((t[900] - 600.0).abs() < 1e-9);
}

#[test]
fn export_frames_are_the_bytes_render_at_writes() {
    // The full view, so the UI, the plots and the arm all go through the pipelined
    // path: frame k shows t = k / 2 and must be the very file `render --at` writes.
    let dir = tempfile::tempdir().expect("temp dir");
    let clip = dir.path().join("clip");
    let frame_args = ["--size", "480x300", "--scale", "0.75"];
    let mut args = vec![
        "export",
        "--to",
        "1.5",
        "--fps",
        "2",
        "--out",
        clip.to_str().expect("utf-8"),
    ];
    args.extend(frame_args);
    let o = pendubot(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let frames: Vec<Vec<u8>> = (0..4)
        .map(|k| std::fs::read(clip.join(format!("frame_{k:05}.png"))).expect("a frame"))
        .collect();
    for (k, at) in [(1, "0.5"), (3, "1.5")] {
        let png = dir.path().join(format!("at{at}.png"));
        let mut args = vec!["render", "--at", at, "--out", png.to_str().expect("utf-8")];
        args.extend(frame_args);
        let o = pendubot(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let single = std::fs::read(&png).expect("the render");
        assert!(single == frames[k], "frame {k} is not the file render --at {at} writes");
        assert!(
            single != frames[k - 1],
            "frames {k} and {} are alike: nothing moved",
            k - 1
        );
    }
}
