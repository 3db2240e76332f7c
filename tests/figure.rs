//! `pendubot figure`: the book's figures as regression images (light theme, made on
//! lavapipe, checked by tests/common/snapshot.rs as the other images), their claims
//! lines against an independent run of the same preset, and bad input.
//! `UPDATE_SNAPSHOTS=1 cargo test --test figure` rewrites the references.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

mod common;
#[path = "common/snapshot.rs"]
mod snapshot;
use common::{assert_rejected_with, names_in, pendubot, stderr};
use snapshot::check_snapshot;

use pendubot::cli::figure::{draw, record};
use pendubot_app::headless::{FrameSpec, Recording};
use pendubot_app::ui::ViewMode;
use pendubot_app::ui::figure::Figure;
use pendubot_core::scenario::Scenario;

/// The book's three figures at the book's spans (200 s of book-sim, one run for 5.2
/// and 5.3, and 25 s of book-experiment), light theme, 960 x 720.
#[test]
fn snapshots_of_the_books_figures() {
    let mut maker = common::frame_maker();
    let size = [960, 720];
    let (sim_scenario, sim_run) = record(Figure::Angles, 200.0).expect("book-sim runs");
    let (exp_scenario, exp_run) = record(Figure::Experiment, 25.0).expect("book-experiment runs");
    for (figure, run, name) in [
        (Figure::Angles, (&sim_scenario, &sim_run), "figure_5_2"),
        (Figure::Energy, (&sim_scenario, &sim_run), "figure_5_3"),
        (Figure::Experiment, (&exp_scenario, &exp_run), "figure_5_4"),
    ] {
        let (rgba, _) = draw(&mut maker, figure, figure.span(), run, size, false).expect("drawn");
        // Light theme for print: the corners are white.
        assert_eq!(&rgba[..4], &[255, 255, 255, 255], "{name}: not on white");
        check_snapshot(name, size, &rgba);
    }
}

/// The app's Book window (B) shows the same figure for the current run: here 5.3 of
/// book-sim at 20 s, in the app's dark theme over the whole window.
#[test]
fn snapshot_of_the_book_window() {
    let mut rec = Recording::new(Scenario::preset("book-sim").expect("preset")).expect("valid");
    rec.advance_to(20.0).expect("no divergence");
    rec.app.book_mut().open = true;
    rec.app.book_mut().figure = Figure::Energy;
    let mut maker = common::frame_maker();
    let spec = FrameSpec {
        size: [1280, 720],
        scale: 1.0,
        view: ViewMode::Full,
        dark: true,
    };
    let rgba = maker.render(&mut rec.app, &spec).expect("rendered");
    check_snapshot("book_window", spec.size, &rgba);
}

/// The claims lines `figure all` prints hold the numbers of an independent run of
/// each preset: the switch time written is the one simulated.
#[test]
fn the_claims_lines_are_the_simulations() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().to_string_lossy().into_owned();
    let o = pendubot(&["figure", "all", "--size", "480x360", "--out", &out]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        names_in(dir.path()),
        ["figure-5.2.png", "figure-5.3.png", "figure-5.4.png"]
    );
    let text = String::from_utf8_lossy(&o.stdout).into_owned();

    let mut sim = Scenario::preset("book-sim")
        .expect("preset")
        .setup()
        .expect("valid")
        .simulation();
    sim.run_until(200.0, |_, _| {}).expect("no divergence");
    let (t, _) = sim.switched().expect("book-sim switches within 200 s");
    assert!((t - 159.0).abs() < 1.0, "docs/physics.md, fact 3: about 159 s, got {t}");
    let line = format!("Switching to the linear controller occurs at about t = 160 s: book about 160 s; ours {t:.3} s");
    assert!(text.contains(&line), "expected '{line}' in:\n{text}");

    let mut sim = Scenario::preset("book-experiment")
        .expect("preset")
        .setup()
        .expect("valid")
        .simulation();
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    sim.run_until(25.0, |sim, _| {
        let dq1 = sim.state().dq1 as f32;
        lo = lo.min(dq1);
        hi = hi.max(dq1);
    })
    .expect("no divergence");
    let first = Scenario::preset("book-experiment").expect("preset").initial.dq1 as f32;
    let (lo, hi) = (lo.min(first), hi.max(first));
    let switch = match sim.switched() {
        Some((t, _)) if t <= 25.0 => format!("{t:.3} s"),
        _ => "never within 25 s".to_string(),
    };
    for line in [
        format!("Switching to the linear controller occurs at t = 15 s: book 15 s; ours {switch}"),
        format!("dq1 reaches about -120 rad/s: book about -120 rad/s; ours from {lo:.2} to {hi:.2} rad/s"),
    ] {
        assert!(text.contains(&line), "expected '{line}' in:\n{text}");
    }
}

#[test]
fn figure_rejects_bad_input() {
    assert_rejected_with(
        &["figure", "5.9"],
        &[("--out", "f.png")],
        "unknown figure 5.9: give 5.2, 5.3, 5.4 or all",
    );
    assert_rejected_with(
        &["figure", "5.2", "--size", "12by3"],
        &[("--out", "f.png")],
        "--size 12by3: expected WIDTHxHEIGHT in pixels",
    );
    assert_rejected_with(
        &["figure", "5.4", "--size", "0x10"],
        &[("--out", "f.png")],
        "--size 0x10: both sides must be at least 1 pixel",
    );
    assert_rejected_with(
        &["figure", "5.4"],
        &[("--out", "f.jpg")],
        "give a file name ending in .png",
    );
    assert_rejected_with(
        &["figure", "all"],
        &[("--out", "f.png")],
        "`figure all` writes one PNG per figure into a folder",
    );
    assert_rejected_with(
        &["figure", "5.4", "--light", "--dark"],
        &[("--out", "f.png")],
        "cannot be used with",
    );
    // --out onto a folder: refused, and the folder stays empty.
    let dir = tempfile::tempdir().expect("temp dir");
    let o = pendubot(&["figure", "5.2", "--out", &dir.path().to_string_lossy()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("is a folder; give a file name ending in .png"), "{err}");
    assert!(names_in(dir.path()).is_empty());
}

/// Under a comparison the Book window's figure draws the compared run over the main
/// one, in the compared run's colour, in every panel; without one, none of it.
#[test]
fn a_figure_draws_a_compared_run_over_the_main_one() {
    use pendubot_app::ui::figure::{FigureData, figure_frame_ui};
    use pendubot_app::ui::plots::Overlay;
    use pendubot_render::arm::COMPARE_RGB;
    let scenario = Scenario::preset("book-sim").expect("preset");
    let mut other = scenario.clone();
    other.set("gains.ke=10").expect("key");
    let mut main = Recording::new(scenario.clone()).expect("valid");
    let mut compared = Recording::new(other).expect("valid");
    main.advance_to(20.0).expect("no divergence");
    compared.advance_to(20.0).expect("no divergence");
    let mut maker = common::frame_maker();
    let size = [960, 720];
    let mut data = FigureData::new(Figure::Energy, 20.0, main.app.data(), &scenario).expect("figure");
    let plain = maker
        .render_ui(size, 1.0, |ui| figure_frame_ui(ui, &data))
        .expect("rendered");
    data.compared = Some(Overlay {
        data: compared.app.data(),
        names: ["book-sim", "book-sim + gains.ke=10"],
    });
    let over = maker
        .render_ui(size, 1.0, |ui| figure_frame_ui(ui, &data))
        .expect("rendered");
    // Pixels of the compared run's colour, in each quarter of the frame (the four panels).
    let teal = |rgba: &[u8], quarter: usize| {
        rgba.chunks_exact(4)
            .enumerate()
            .filter(|(i, p)| {
                let (x, y) = (i % 960, i / 960);
                (x >= 480) as usize + 2 * (y >= 400) as usize == quarter
                    && p[..3].iter().zip(COMPARE_RGB).all(|(a, b)| a.abs_diff(b) < 40)
            })
            .count()
    };
    for quarter in 0..4 {
        assert_eq!(
            teal(&plain, quarter),
            0,
            "panel {quarter}: the compared colour without a comparison"
        );
        assert!(teal(&over, quarter) > 50, "panel {quarter}: no compared run drawn");
    }
}
