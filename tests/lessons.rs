//! Lessons: parsing and its errors, the built-in lesson (it loads, every step builds,
//! and what its captions say happens), stepping through one in the app, the worker's
//! pause at a step's end, presentation mode, and `app --lesson` refusing a bad file.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::time::{Duration, Instant};

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use pendubot_app::ui::LabApp;
use pendubot_app::worker::{Command, Snapshot, TimeScale, Worker};
use pendubot_core::scenario::lesson::{LESSONS, Lesson, LessonError};
use pendubot_core::scenario::{Scenario, Setup};
use pendubot_core::sim::StepEvent;
use pendubot_core::summary::Conditions;

mod common;
use common::command;

fn parse(text: &str) -> Result<Lesson, LessonError> {
    Lesson::from_toml(text, "test.toml", None)
}

/// The error's text, which must name the step and the line.
#[track_caller]
fn error_of(text: &str) -> String {
    match parse(text) {
        Ok(l) => panic!("accepted a bad lesson: {l:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_bad_key_names_the_step_and_the_line() {
    let text = "title = \"T\"\n\n[[step]]\nscenario = \"book-sim\"\ncaption = \"a\"\n\n[[step]]\nfrom = 1\nset = [\n  \"gains.ke=32\",\n  \"gains.kq=1\",\n]\ncaption = \"b\"\n";
    let e = error_of(text);
    assert!(
        e.starts_with("lesson test.toml, step 2 (line 11): set \"gains.kq=1\": unknown key 'gains.kq'"),
        "{e}"
    );
    // A value out of its key's range, in the first step.
    let e = error_of("title = \"T\"\n[[step]]\nscenario = \"book-sim\"\nset = [\"gains.ke=-1\"]\ncaption = \"a\"\n");
    assert!(
        e.starts_with("lesson test.toml, step 1 (line 4): set \"gains.ke=-1\": "),
        "{e}"
    );
    assert!(e.contains("out of range"), "{e}");
    // An unknown field of a step, found by the TOML parser.
    let e =
        error_of("title = \"T\"\n[[step]]\nscenario = \"book-sim\"\ncaption = \"a\"\n[[step]]\nscenari = \"pfl\"\n");
    assert!(
        e.starts_with("lesson test.toml, step 2 (line 6): unknown field `scenari`"),
        "{e}"
    );
}

#[test]
fn a_missing_or_unknown_scenario_is_refused() {
    let e = error_of("title = \"T\"\n[[step]]\ncaption = \"a\"\n");
    assert!(e.starts_with("lesson test.toml, step 1 (line 2): no scenario"), "{e}");
    let e = error_of("title = \"T\"\n[[step]]\nscenario = \"book-sin\"\ncaption = \"a\"\n");
    assert!(
        e.starts_with("lesson test.toml, step 1 (line 3): scenario: unknown scenario 'book-sin'"),
        "{e}"
    );
    // A whole step that does not build: a valid key whose value breaks the scenario,
    // reported at the line of that `set`.
    let e = error_of(
        "title = \"T\"\n[[step]]\nscenario = \"book-sim\"\ncaption = \"a\"\n[[step]]\nset = [\"params.theta1=0.001\"]\ncaption = \"b\"\n",
    );
    assert!(
        e.starts_with("lesson test.toml, step 2 (line 6): the step's scenario is invalid: "),
        "{e}"
    );
    let e = error_of("title = \"T\"\n[[step]]\nscenario = \"book-sim\"\n");
    assert!(e.starts_with("lesson test.toml, step 1 (line 2): no caption"), "{e}");
}

#[test]
fn a_bad_time_range_or_scale_is_refused() {
    let step = |lines: &str| format!("title = \"T\"\n[[step]]\nscenario = \"book-sim\"\ncaption = \"a\"\n{lines}\n");
    let e = error_of(&step("from = 5\nto = 5"));
    assert!(
        e.starts_with("lesson test.toml, step 1 (line 6): to = 5: give a time after from = 5 s"),
        "{e}"
    );
    let e = error_of(&step("from = -1"));
    assert!(
        e.starts_with("lesson test.toml, step 1 (line 5): from = -1: give a time of 0 s or more"),
        "{e}"
    );
    let e = error_of(&step("to = nan"));
    assert!(e.contains("(line 5): to = NaN"), "{e}");
    // Running to `from` at once is bounded (1e6 steps of dt).
    let e = error_of(&step("from = 5000"));
    assert!(e.contains("from = 5000 s is 5000000 steps"), "{e}");
    let e = error_of(&step("time_scale = 1000"));
    assert!(
        e.contains("(line 5): time_scale = 1000: give a factor from 0.1 to 100"),
        "{e}"
    );
    // A string where a number belongs: the parser's message, with the step and line.
    let e = error_of(&step("to = \"ten\""));
    assert!(e.starts_with("lesson test.toml, step 1 (line 5): "), "{e}");
}

#[test]
fn scenario_files_are_found_beside_the_lesson() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut mine = Scenario::preset("pfl").expect("preset");
    mine.gains.ke = 7.5;
    std::fs::write(dir.path().join("mine.toml"), mine.to_toml().expect("toml")).expect("write");
    let lesson_path = dir.path().join("lesson.toml");
    std::fs::write(
        &lesson_path,
        "title = \"Files\"\n[[step]]\nscenario = \"mine.toml\"\ncaption = \"mine\"\n[[step]]\nscenario = \"missing.toml\"\ncaption = \"b\"\n",
    )
    .expect("write");
    let path = lesson_path.to_string_lossy().into_owned();
    let e = Lesson::load(&path).expect_err("missing.toml");
    let text = e.to_string();
    assert!(
        text.starts_with(&format!("lesson {path}, step 2 (line 6): scenario: ")),
        "{text}"
    );
    assert!(text.contains("missing.toml"), "{text}");
    std::fs::write(
        &lesson_path,
        "title = \"Files\"\n[[step]]\nscenario = \"mine.toml\"\ncaption = \"mine\"\n",
    )
    .expect("write");
    let lesson = Lesson::load(&path).expect("lesson");
    assert_eq!(lesson.steps[0].scenario.gains.ke, 7.5);
    assert!(matches!(
        Lesson::load("no-such-lesson"),
        Err(LessonError::Unknown { .. })
    ));
}

/// The built-in lesson's steps, by the number shown ("step i/n", from 1).
fn chapter5() -> Lesson {
    Lesson::load("chapter5").expect("the built-in lesson loads")
}

#[test]
fn the_built_in_lessons_load_and_every_step_builds() {
    for (name, _) in LESSONS {
        // Loading checks the title and builds every step's scenario.
        let lesson = Lesson::load(name).expect("loads");
        for (i, step) in lesson.steps.iter().enumerate() {
            assert!(step.to.is_some_and(|to| to > step.from), "{name} step {}", i + 1);
        }
    }
    let l = chapter5();
    assert_eq!(l.steps.len(), 8);
    let presets = ["book-sim", "book-experiment"].map(|p| Scenario::preset(p).expect("preset"));
    // The switch and the homoclinic orbit are the book's own scenario, untouched.
    for i in [2, 3, 4] {
        assert_eq!(l.steps[i].scenario, presets[0], "step {}", i + 1);
    }
    assert_eq!(l.steps[5].scenario, presets[1]);
}

/// Runs `setup` to `t_end`, with the times it switched to the balancer and lost the arm.
fn run(setup: &Setup, t_end: f64, mut each: impl FnMut(f64, f64)) -> (Vec<f64>, Vec<f64>) {
    let mut sim = setup.simulation();
    let (mut switched, mut lost) = (Vec::new(), Vec::new());
    while sim.time() < t_end {
        match sim.step().expect("no divergence") {
            StepEvent::Switched { t, .. } => switched.push(t),
            StepEvent::Lost { t, .. } => lost.push(t),
            _ => {}
        }
        let s = sim.sample();
        each(s.t, s.energy_error);
    }
    (switched, lost)
}

#[test]
fn the_built_in_lesson_says_what_its_steps_show() {
    let l = chapter5();
    // Steps 1-2, torque off: the energy stays at the value the caption gives.
    let passive = l.steps[0].scenario.setup().expect("setup");
    let e0 = Conditions::of(&passive).energy_error0;
    assert!(l.steps[1].caption.contains(&format!("{e0:.2} J")), "{e0}");
    let mut drift: f64 = 0.0;
    let (switched, _) = run(&passive, l.steps[1].to.unwrap_or(0.0), |_, e| {
        drift = drift.max((e - e0).abs())
    });
    assert!(drift < 1e-6, "the passive energy moved by {drift}");
    assert!(switched.is_empty());
    // Step 5: the book's switch, inside the step, at the time the caption gives.
    let book = l.steps[4].scenario.setup().expect("setup");
    let (switched, _) = run(&book, l.steps[4].to.unwrap_or(0.0), |_, _| {});
    let t = switched[0];
    assert!((l.steps[4].from..l.steps[4].to.unwrap_or(0.0)).contains(&t), "{t}");
    assert!(l.steps[4].caption.contains(&format!("t = {t:.0} s")), "{t}");
    // Step 6: (5.29) broken by the experiment's gains, and no switch in the step.
    let experiment = l.steps[5].scenario.setup().expect("setup");
    assert!(!Conditions::of(&experiment).singularity_free.holds());
    let (switched, _) = run(&experiment, l.steps[5].to.unwrap_or(0.0), |_, _| {});
    assert!(switched.is_empty(), "{switched:?}");
    // Steps 7-8: the kick loses the arm within step 7, and it is caught again within
    // step 8, at the time the caption gives.
    let kicked = l.steps[6].scenario.setup().expect("setup");
    let (switched, lost) = run(&kicked, l.steps[7].to.unwrap_or(0.0), |_, _| {});
    assert_eq!(lost.len(), 1, "{lost:?}");
    assert!(
        (l.steps[6].from..l.steps[6].to.unwrap_or(0.0)).contains(&lost[0]),
        "{lost:?}"
    );
    assert_eq!(switched.len(), 2, "{switched:?}");
    assert!(
        (l.steps[7].from..l.steps[7].to.unwrap_or(0.0)).contains(&switched[1]),
        "{switched:?}"
    );
    assert!(
        l.steps[7].caption.contains(&format!("t = {:.1} s", switched[1])),
        "{switched:?}"
    );
}

#[test]
fn the_worker_pauses_at_the_time_asked() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let worker = Worker::spawn(scenario, TimeScale::Factor(100.0), false).expect("worker");
    assert!(worker.send(Command::PauseAt(Some(0.7))));
    assert!(worker.send(Command::Play));
    let start = Instant::now();
    let mut last = None;
    while start.elapsed() < Duration::from_secs(20) {
        if let Some(b) = worker.recv_timeout(Duration::from_millis(100)) {
            let done = !b.snapshot.running && b.snapshot.sample.t > 0.0;
            last = Some(b.snapshot);
            if done {
                break;
            }
        }
    }
    let s = last.expect("snapshots");
    assert!(!s.running, "paused");
    assert!((s.sample.t - 0.7).abs() < 0.5 * s.dt, "paused at {}", s.sample.t);
    // Played again, it goes on past that time.
    assert!(worker.send(Command::Play));
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(20) {
        if let Some(b) = worker.recv_timeout(Duration::from_millis(100))
            && b.snapshot.sample.t > 0.8
        {
            return;
        }
    }
    panic!("it did not play on past the pause");
}

const STEPPING: &str = r#"title = "Stepping"
[[step]]
scenario = "book-sim"
from = 0
to = 1
time_scale = 100
caption = "one"
[[step]]
from = 1
to = 2
caption = "two: plays on"
[[step]]
scenario = "pfl"
from = 3
to = 4
caption = "three"
[[step]]
set = ["gains.ke=32"]
from = 0.5
to = 1
caption = "four"
"#;

/// A key press, and the frame that acts on it.
fn press(h: &mut Harness<'_, LabApp>, key: egui::Key) {
    h.key_press(key);
    h.step();
}

fn lesson_harness(lesson: &Lesson) -> Harness<'static, LabApp> {
    let first = lesson.steps[0].scenario.clone();
    let worker = Worker::spawn(first.clone(), TimeScale::Factor(1.0), true).expect("worker");
    let mut app = LabApp::new(first, Some(worker));
    app.start_lesson(lesson.clone());
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .build_ui_state(|ui, app: &mut LabApp| app.ui(ui), app);
    h.step();
    h
}

/// Steps the UI until the worker is paused at `t` (within half a step).
#[track_caller]
fn paused_at(h: &mut Harness<'_, LabApp>, t: f64) -> Snapshot {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(20) {
        h.step();
        if let Some(s) = h.state().data().snapshot.clone()
            && !s.running
            && (s.sample.t - t).abs() < 0.5 * s.dt
        {
            return s;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!(
        "never paused at {t}: {:?}",
        h.state().data().snapshot.as_ref().map(|s| (s.running, s.sample.t))
    );
}

#[test]
fn page_down_and_page_up_step_through_the_lesson() {
    let lesson = Lesson::from_toml(STEPPING, "stepping", None).expect("lesson");
    let mut h = lesson_harness(&lesson);
    let index = |h: &Harness<'_, LabApp>| h.state().lesson().map(|p| p.index);
    assert_eq!(index(&h), Some(0));
    assert_eq!(h.state().scenario(), &lesson.steps[0].scenario);
    let first = paused_at(&mut h, 1.0);
    // Step 2 plays on from where step 1 paused: the same run, not a reload.
    press(&mut h, egui::Key::PageDown);
    assert_eq!(index(&h), Some(1));
    let second = paused_at(&mut h, 2.0);
    assert_eq!(second.generation, first.generation, "played on, not reloaded");
    assert_eq!(h.state().settings().time_scale, 100.0, "step 1's scale still holds");
    // Step 3: another preset, run at once to its start.
    press(&mut h, egui::Key::PageDown);
    assert_eq!(h.state().scenario(), &lesson.steps[2].scenario);
    assert_eq!(h.state().scenario().name, "pfl");
    let third = paused_at(&mut h, 4.0);
    assert!(third.generation > second.generation, "a new run");
    // Step 4: step 3's scenario with its change.
    press(&mut h, egui::Key::PageDown);
    assert_eq!(h.state().scenario(), &lesson.steps[3].scenario);
    assert_eq!(h.state().scenario().gains.ke, 32.0);
    paused_at(&mut h, 1.0);
    assert_eq!(h.state().status(), "Lesson Stepping: step 4/4.");
    // Past the end: nothing.
    press(&mut h, egui::Key::PageDown);
    assert_eq!(index(&h), Some(3));
    // Back: step 3 again, from its start.
    press(&mut h, egui::Key::PageUp);
    assert_eq!(index(&h), Some(2));
    assert_eq!(h.state().scenario(), &lesson.steps[2].scenario);
    paused_at(&mut h, 4.0);
    // Back twice to step 1, and not before it; going back is never a "play on".
    press(&mut h, egui::Key::PageUp);
    assert_eq!(h.state().scenario(), &lesson.steps[1].scenario);
    paused_at(&mut h, 2.0);
    press(&mut h, egui::Key::PageUp);
    press(&mut h, egui::Key::PageUp);
    assert_eq!(index(&h), Some(0));
    assert_eq!(h.state().scenario(), &lesson.steps[0].scenario);
    paused_at(&mut h, 1.0);
}

#[test]
fn a_comparison_follows_the_lessons_steps() {
    let lesson = Lesson::from_toml(STEPPING, "stepping", None).expect("lesson");
    let mut h = lesson_harness(&lesson);
    paused_at(&mut h, 1.0);
    press(&mut h, egui::Key::C);
    h.get_by_label("energy law vs Spong's PFL").click();
    h.step();
    let names = |h: &Harness<'_, LabApp>| h.state().compare_run().map(|r| r.names.clone());
    assert_eq!(
        names(&h),
        Some(["book-sim".to_string(), "book-sim + swing.law=pfl".to_string()])
    );
    // Step 3 loads another preset: the comparison is made again from it.
    press(&mut h, egui::Key::PageDown);
    press(&mut h, egui::Key::PageDown);
    assert_eq!(h.state().scenario().name, "pfl");
    assert_eq!(
        names(&h),
        Some(["pfl".to_string(), "pfl + swing.law=energy".to_string()])
    );
}

#[test]
fn p_toggles_presentation_mode() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let worker = Worker::spawn(scenario.clone(), TimeScale::Factor(1.0), true).expect("worker");
    let mut h = Harness::builder()
        .with_size(egui::vec2(1920.0, 1080.0))
        .build_ui_state(|ui, app: &mut LabApp| app.ui(ui), LabApp::new(scenario, Some(worker)));
    h.step();
    // Off by default: the full layout, its controls and no trace selector.
    assert!(!h.state().settings().presentation);
    let (style, zoom) = (h.ctx.global_style(), h.ctx.zoom_factor());
    assert!(h.query_by_label("phase of link 2").is_none());
    assert!(h.query_by_label("Maps (M)").is_some());
    h.key_press(egui::Key::P);
    h.step();
    assert!(h.state().settings().presentation);
    assert!(h.query_by_label("Maps (M)").is_none(), "the toolbar gives way");
    // The selector picks the trace beside the arm.
    h.get_by_label("phase of link 2").click();
    h.step();
    assert_eq!(h.state().settings().presented, pendubot_app::ui::Presented::Phase);
    assert_ne!(h.ctx.global_style(), style, "its own look");
    assert_ne!(h.ctx.zoom_factor(), zoom, "and larger");
    h.key_press(egui::Key::P);
    h.step();
    assert!(!h.state().settings().presentation);
    assert!(h.query_by_label("Maps (M)").is_some());
    // Left, the window looks exactly as before (a zoom takes effect a frame later).
    h.step();
    assert_eq!(h.ctx.global_style(), style);
    assert_eq!(h.ctx.zoom_factor(), zoom);
}

#[test]
fn app_refuses_a_lesson_with_a_bad_step_before_any_window() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bad.toml");
    std::fs::write(
        &path,
        "title = \"T\"\n[[step]]\nscenario = \"book-sim\"\ncaption = \"a\"\n[[step]]\nfrom = 10\nto = 2\ncaption = \"b\"\n",
    )
    .expect("write");
    let path = path.to_string_lossy().into_owned();
    // A display is there (or not): the lesson is refused before the window is tried.
    let o = command(&["app", "--lesson", &path])
        .env("DISPLAY", ":9999")
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "lesson {path}, step 2 (line 7): to = 2: give a time after from = 10 s"
        )),
        "{err}"
    );
    assert!(!err.contains("window"), "{err}");
    let names: Vec<_> = std::fs::read_dir(dir.path()).expect("dir").collect();
    assert_eq!(names.len(), 1, "nothing written beside it");
    let o = command(&["app", "--lesson", "chapter6"]).output().expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("unknown lesson 'chapter6': not a built-in lesson (chapter5)"),
        "{err}"
    );
    let o = command(&["app", "--help"]).output().expect("runs");
    assert!(String::from_utf8_lossy(&o.stdout).contains("--lesson <NAME|FILE>"));
}

#[test]
fn the_docs_document_the_lessons_and_presentation_mode() {
    let cli = std::fs::read_to_string("docs/cli.md").expect("docs/cli.md");
    assert!(cli.contains("[--lesson NAME\\|FILE]"));
    let classroom = std::fs::read_to_string("docs/classroom.md").expect("docs/classroom.md");
    for (name, _) in LESSONS {
        assert!(classroom.contains(&format!("`pendubot app --lesson {name}`")), "{name}");
        assert!(classroom.contains(&format!("assets/lessons/{name}.toml")), "{name}");
    }
    for label in pendubot_app::ui::presentation::presented_labels() {
        assert!(classroom.contains(label), "the selector's {label}");
    }
    for keys in [
        "P presentation mode",
        "Page Down / Page Up",
        "T plant",
        "**Plant window** (T",
    ] {
        assert!(classroom.contains(keys), "{keys}");
    }
}

/// The real window gives a lesson in presentation mode: P, Page Down twice, Page Up,
/// then Ctrl+S saves a 1920x1080 screenshot, and the app ends cleanly. Needs Xvfb and
/// xdotool: `cargo test --test lessons -- --ignored`.
#[test]
#[ignore = "needs xvfb-run and xdotool"]
fn the_window_gives_a_lesson_in_presentation_mode() {
    let app = env!("CARGO_BIN_EXE_pendubot");
    let dir = tempfile::tempdir().expect("temp dir");
    let script = format!(
        "cd '{}' && '{app}' app --lesson chapter5 > log.txt 2>&1 & P=$!; \
         W=$(xdotool search --sync --name 'Pendubot Lab' | head -1); sleep 2; \
         xdotool windowsize $W 1920 1080; xdotool windowfocus --sync $W; sleep 1; \
         for k in p Next Next Prior ctrl+s; do xdotool key $k; sleep 1; done; sleep 3; \
         xdotool windowclose $W; wait $P; echo \"rc=$?\"",
        dir.path().display()
    );
    let o = std::process::Command::new("timeout")
        .args([
            "120",
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1920x1080x24",
            "sh",
            "-c",
            &script,
        ])
        .output()
        .expect("xvfb-run and xdotool (apt-get install xvfb xdotool)");
    let rc = String::from_utf8_lossy(&o.stdout);
    let log = std::fs::read_to_string(dir.path().join("log.txt")).unwrap_or_default();
    assert!(rc.contains("rc=0"), "{rc}\n{log}");
    assert!(!log.contains("panicked"), "{log}");
    let shots: Vec<_> = common::names_in(dir.path())
        .into_iter()
        .filter(|n| n.starts_with("pendubot-screenshot-") && n.ends_with(".png"))
        .collect();
    assert_eq!(shots.len(), 1, "{shots:?}\n{log}");
    // The PNG's size, from its IHDR chunk.
    let png = std::fs::read(dir.path().join(&shots[0])).expect("the screenshot");
    let be = |i: usize| u32::from_be_bytes([png[i], png[i + 1], png[i + 2], png[i + 3]]);
    assert_eq!(&png[12..16], b"IHDR");
    assert_eq!((be(16), be(20)), (1920, 1080));
}

#[test]
fn an_error_is_reported_at_the_line_the_fault_is_on() {
    // A step made invalid by its sets: the line of the one the error names, not
    // the step's header.
    let text = "title = \"T\"\n[[step]]\nscenario = \"book-sim\"\nset = [\n  \"switch.reswing=true\",\n  \"switch.lost_q1=0.1\",\n  \"gains.ke=32\",\n]\ncaption = \"a\"\n";
    let e = error_of(text);
    assert!(
        e.starts_with(
            "lesson test.toml, step 1 (line 6): the step's scenario is invalid: switch.lost_q1: 0.1 must be at least"
        ),
        "{e}"
    );
    // A caption too long, or empty: its own line.
    let long = "title = \"T\"\n[[step]]\nscenario = \"book-sim\"\nfrom = 1\n\ncaption = \"\"\"\n1\n2\n3\n4\n5\n6\n7\n8\n9\"\"\"\n";
    let e = error_of(long);
    assert!(
        e.starts_with("lesson test.toml, step 1 (line 6): the caption has 9 lines"),
        "{e}"
    );
    let e = error_of("title = \"T\"\n[[step]]\nscenario = \"book-sim\"\n\ncaption = \"  \"\n");
    assert!(e.starts_with("lesson test.toml, step 1 (line 5): no caption"), "{e}");
}

/// A lesson step starting far into a run (book-sim switches at 159 s; the step starts
/// at 300 s, run at once): the Mode panel names the run's own switch time, not the
/// time of the first sample the worker kept raw.
#[test]
fn a_step_far_into_a_run_shows_the_runs_own_switch_time() {
    let text = "title = \"Far\"\n[[step]]\nscenario = \"book-sim\"\nfrom = 300\ncaption = \"balanced\"\n";
    let lesson = Lesson::from_toml(text, "far", None).expect("lesson");
    let mut sim = lesson.steps[0].scenario.setup().expect("setup").simulation();
    sim.run_until(300.0, |_, _| {}).expect("book-sim does not diverge");
    let (switched, _) = sim.switched().expect("it switches before 300 s");
    assert!(switched < 200.0, "{switched}");
    let mut h = lesson_harness(&lesson);
    let start = Instant::now();
    while h.state().data().snapshot.as_ref().is_none_or(|s| s.sample.t < 300.0) {
        assert!(start.elapsed() < Duration::from_secs(60), "never reached 300 s");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    h.step();
    assert_eq!(h.state().data().traces.switches, vec![switched], "the switches marked");
    let shown = format!(
        "BALANCE since t = {:.0} min {:.1} s",
        (switched / 60.0).floor(),
        switched % 60.0
    );
    assert!(h.query_by_label(&shown).is_some(), "no '{shown}' in the Mode panel");
}
