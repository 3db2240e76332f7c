//! The app's UI with egui_kittest, driving a real worker thread.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::time::{Duration, Instant};

use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use pendubot_app::ui::LabApp;
use pendubot_app::worker::{Snapshot, TimeScale, Worker};
use pendubot_batch::robustness::{Engine, Protocol, scores};
use pendubot_core::scenario::Scenario;

fn harness(scenario: &str, running: bool) -> Harness<'static, LabApp> {
    let scenario = Scenario::preset(scenario).expect("preset");
    let worker = Worker::spawn(scenario.clone(), TimeScale::Factor(1.0), running).expect("worker");
    let app = LabApp::new(scenario, Some(worker));
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .build_ui_state(|ui, app: &mut LabApp| app.ui(ui), app);
    h.step();
    h
}

/// Steps the UI until the worker's snapshot satisfies `ok`.
#[track_caller]
fn step_until(h: &mut Harness<'_, LabApp>, ok: impl Fn(&Snapshot) -> bool) -> Snapshot {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(10) {
        h.step();
        if let Some(s) = h.state().data().snapshot.clone()
            && ok(&s)
        {
            return s;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!(
        "the snapshot never reached the expected state: {:?}",
        h.state().data().snapshot
    );
}

#[test]
fn play_and_pause_reach_the_worker() {
    let mut h = harness("book-sim", true);
    let s = step_until(&mut h, |s| s.running && s.sample.t > 0.0);
    assert!(s.running);
    h.get_by_label("Pause").click();
    step_until(&mut h, |s| !s.running);
    let t = h.state().data().snapshot.as_ref().map(|s| s.sample.t).unwrap_or(-1.0);
    std::thread::sleep(Duration::from_millis(100));
    let s = step_until(&mut h, |s| !s.running);
    assert_eq!(s.sample.t, t, "paused time stands still");
    h.get_by_label("Play").click();
    step_until(&mut h, |s| s.running && s.sample.t > t);
    // Space toggles too.
    h.key_press(egui::Key::Space);
    step_until(&mut h, |s| !s.running);
}

#[test]
fn typing_into_the_ke_slider_changes_the_gain_the_worker_uses() {
    let mut h = harness("book-sim", false);
    step_until(&mut h, |s| s.gains.ke == 5.0);
    // The slider's value field (a spin button) shows 5.0; focus it and type.
    h.get_by(|n| n.role() == Role::SpinButton && n.numeric_value() == Some(5.0))
        .focus();
    h.step();
    h.key_press(egui::Key::A);
    h.get_by(|n| n.is_focused()).type_text("32");
    h.key_press(egui::Key::Enter);
    let s = step_until(&mut h, |s| s.gains.ke == 32.0);
    assert_eq!(s.gains.ke, 32.0);
    assert_eq!(h.state().scenario().gains.ke, 32.0);
    // kD/kE = 1/32 breaks (5.29), and the window says so in words.
    h.step();
    assert!(h.query_by_label_contains("(5.29) is broken").is_some());
}

#[test]
fn preset_switching_loads_and_runs_the_preset() {
    let mut h = harness("book-sim", false);
    step_until(&mut h, |s| s.sample.state.q1 == 0.0);
    h.get_by_label("scenario").click();
    h.step();
    h.get_by_label("hanging").click();
    let s = step_until(&mut h, |s| s.generation >= 1 && s.running);
    assert_eq!(h.state().scenario().name, "hanging");
    // The hanging start: q1 = -pi/2 at t = 0 of the new run.
    assert!(s.sample.t < 1.0);
    assert!((h.state().scenario().initial.q1 + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn a_dead_worker_is_shown() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let worker = Worker::spawn(scenario.clone(), TimeScale::Factor(1.0), false).expect("worker");
    // The thread ends before the app ever talks to it.
    worker.send(pendubot_app::worker::Command::Shutdown);
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .build_ui_state(|ui, app: &mut LabApp| app.ui(ui), LabApp::new(scenario, Some(worker)));
    let start = Instant::now();
    while h.state().worker_gone().is_none() && start.elapsed() < Duration::from_secs(10) {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    h.step();
    assert!(
        h.query_by_label_contains("No live simulation: the simulation thread has stopped")
            .is_some(),
        "{:?}",
        h.state().worker_gone()
    );
}

#[test]
fn a_broken_condition_is_shown_in_words() {
    let mut h = harness("book-experiment", false);
    h.step();
    assert!(h.query_by_label_contains("(5.29) is broken").is_some());
    assert!(h.query_by_label_contains("kD/kE = 0.0312").is_some());
    let mut ok = harness("book-sim", false);
    ok.step();
    assert!(ok.query_by_label_contains("(5.29) holds").is_some());
    assert!(ok.query_by_label_contains("(5.29) is broken").is_none());
}

#[test]
fn reset_and_help_keys_work() {
    let mut h = harness("book-sim", true);
    step_until(&mut h, |s| s.sample.t > 0.05);
    h.key_press(egui::Key::R);
    step_until(&mut h, |s| s.generation >= 1);
    h.key_press(egui::Key::H);
    h.step();
    assert!(h.query_by_label_contains("play / pause").is_some());
}

#[test]
fn maps_refine_in_the_background_and_a_click_loads_the_cell() {
    let mut h = harness("book-sim", false);
    h.state_mut().maps_mut().grids = vec![4, 8];
    h.state_mut().maps_mut().duration = 1.0;
    h.key_press(egui::Key::M);
    h.step();
    h.get_by_label("Compute").click();
    let start = Instant::now();
    while h.state().maps().received.len() < 2 && start.elapsed() < Duration::from_secs(60) {
        h.step();
        std::thread::sleep(Duration::from_millis(20));
    }
    // Coarse first, then refined; the window kept stepping all the while.
    assert_eq!(h.state().maps().received, [4, 8]);
    assert!(h.query_by_label_contains("8x8 cells").is_some());
    h.step();
    // Click the image's bottom-left cell: initial q1 and q2 near -pi + pi/8.
    let rect = h.get_by_role(Role::Image).rect();
    h.get_by_role(Role::Image).hover();
    let corner = egui::pos2(rect.left() + 2.0, rect.bottom() - 2.0);
    h.event(egui::Event::PointerMoved(corner));
    h.event(egui::Event::PointerButton {
        pos: corner,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: Default::default(),
    });
    h.event(egui::Event::PointerButton {
        pos: corner,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: Default::default(),
    });
    let expected = -std::f64::consts::PI + std::f64::consts::PI / 8.0;
    let s = step_until(&mut h, |s| {
        (s.sample.state.q1 - expected).abs() < 1e-9 || s.generation >= 1
    });
    let initial = h.state().scenario().initial;
    assert!((initial.q1 - expected).abs() < 1e-9, "q1 = {}", initial.q1);
    assert!((initial.q2 - expected).abs() < 1e-9, "q2 = {}", initial.q2);
    assert!(s.generation >= 1, "the main simulation was reloaded");
}

/// The window destroyed from outside (not closed through the window manager) ends
/// the app cleanly: exit 0, one line, no panic. Needs Xvfb and xdotool, which CI
/// has only where `.ci/run` installs them: `cargo test --test ui -- --ignored`.
#[test]
#[ignore = "needs xvfb-run and xdotool"]
fn a_window_destroyed_from_outside_ends_the_app_cleanly() {
    let app = env!("CARGO_BIN_EXE_pendubot");
    let script = format!(
        "'{app}' app > \"$OUT\" 2>&1 & P=$!; xdotool search --sync --name 'Pendubot Lab' >/dev/null; sleep 2; \
         xdotool search --name 'Pendubot Lab' windowclose; wait $P; echo \"rc=$?\""
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let out_file = dir.path().join("app.txt");
    let o = std::process::Command::new("timeout")
        .args([
            "120",
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1280x800x24",
            "sh",
            "-c",
            &script,
        ])
        .env("OUT", &out_file)
        .output()
        .expect("xvfb-run and xdotool (apt-get install xvfb xdotool)");
    let rc = String::from_utf8_lossy(&o.stdout);
    let log = std::fs::read_to_string(&out_file).unwrap_or_default();
    assert!(rc.contains("rc=0"), "{rc}\n{log}");
    assert!(!log.contains("panicked"), "{log}");
    assert!(
        log.contains("The window was closed from outside; the app ends."),
        "{log}"
    );
}

/// What the app printed and its exit code when the connection to its X server is
/// lost: the window killed from outside (`xdotool windowkill`, as `xkill` does), or
/// the server itself ended. Exit 3 (the machine, not the input) and one line of its
/// own, never Xlib's "XIO: fatal IO error" and its exit 1, which is `simulate`'s
/// "diverged". Needs Xvfb and xdotool: `cargo test --test ui -- --ignored`.
#[test]
#[ignore = "needs Xvfb and xdotool"]
fn a_lost_display_connection_ends_the_app_with_exit_3_and_one_line() {
    use std::io::BufRead;
    let app = env!("CARGO_BIN_EXE_pendubot");
    for kill_server in [false, true] {
        // A server of its own, on the first free display it finds.
        let mut server = std::process::Command::new("Xvfb")
            .args(["-displayfd", "1", "-screen", "0", "1280x800x24"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("Xvfb (apt-get install xvfb)");
        let mut number = String::new();
        std::io::BufReader::new(server.stdout.take().expect("piped"))
            .read_line(&mut number)
            .expect("the display's number");
        let display = format!(":{}", number.trim());
        let child = std::process::Command::new(app)
            .arg("app")
            .env("DISPLAY", &display)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("the app");
        let found = std::process::Command::new("timeout")
            .args(["60", "xdotool", "search", "--sync", "--name", "Pendubot Lab"])
            .env("DISPLAY", &display)
            .output()
            .expect("xdotool (apt-get install xdotool)");
        assert!(found.status.success(), "the window never showed");
        std::thread::sleep(Duration::from_secs(2));
        if kill_server {
            server.kill().expect("kill Xvfb");
        } else {
            let killed = std::process::Command::new("xdotool")
                .args(["search", "--name", "Pendubot Lab", "windowkill"])
                .env("DISPLAY", &display)
                .status()
                .expect("xdotool");
            assert!(killed.success());
        }
        let o = child.wait_with_output().expect("the app ends");
        // The server may have ended already (the case that kills it): reap it either way.
        if let Err(e) = server.kill() {
            assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput, "kill Xvfb: {e}");
        }
        server.wait().expect("Xvfb reaped");
        let err = String::from_utf8_lossy(&o.stderr);
        let what = if kill_server { "server ended" } else { "window killed" };
        assert_eq!(o.status.code(), Some(3), "{what}: {err}");
        let ours: Vec<&str> = err.lines().filter(|l| l.contains("the app ends")).collect();
        assert_eq!(
            ours,
            [
                "error: the connection to the display was closed (the X server ended, or the window was killed from outside); the app ends"
            ],
            "{what}: {err}"
        );
        assert!(!err.contains("XIO") && !err.contains("panicked"), "{what}: {err}");
        assert!(o.stdout.is_empty(), "{what}: {}", String::from_utf8_lossy(&o.stdout));
    }
}

#[test]
fn the_plant_window_shows_the_error_in_percent_and_k_kicks() {
    let mut scenario = Scenario::preset("book-sim").expect("preset");
    scenario.set("plant.scale.theta5=1.1").expect("scale");
    let worker = Worker::spawn(scenario.clone(), TimeScale::Factor(1.0), true).expect("worker");
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .build_ui_state(|ui, app: &mut LabApp| app.ui(ui), LabApp::new(scenario, Some(worker)));
    h.step();
    assert!(h.query_by_label("+10.0 %").is_none(), "the window starts closed");
    h.key_press(egui::Key::T);
    h.step();
    // theta5 of the plant is 10 % above the model's, and only theta5.
    assert!(h.query_by_label("+10.0 %").is_some(), "theta5's error");
    assert_eq!(h.query_all_by_label("0 %").count(), 5, "theta1..4 and g agree");
    assert!(
        h.query_by_label_contains("0.08030").is_some(),
        "the plant's theta5, 1.1 x 0.073"
    );
    // K kicks the running arm: a pulse on the elbow, centred just ahead.
    let before = step_until(&mut h, |s| s.running && s.sample.t > 0.0);
    assert!(before.pulses.is_empty());
    h.key_press(egui::Key::K);
    let s = step_until(&mut h, |s| !s.pulses.is_empty());
    let kick = s.pulses[0];
    assert_eq!(kick.joint, pendubot_core::sim::Joint::Elbow);
    assert_eq!(
        (kick.amplitude, kick.width),
        (pendubot_app::ui::KICK_AMPLITUDE, pendubot_app::ui::KICK_WIDTH)
    );
    assert!(kick.t > before.sample.t, "centred after the key press");
    // A reset drops the kick.
    h.key_press(egui::Key::R);
    step_until(&mut h, |s| s.generation >= 1 && s.pulses.is_empty());
}

#[test]
fn the_robustness_window_scores_the_scenario_in_the_background() {
    let mut h = harness("dfki-energy-pfl", false);
    assert!(
        h.query_by_label("Torque step response").is_none(),
        "the window starts closed"
    );
    h.key_press(egui::Key::U);
    h.step();
    // The protocol's columns at once, while the runs go on in the background.
    for column in [
        "Model",
        "Velocity noise",
        "Torque noise",
        "Torque step response",
        "Time delay",
    ] {
        assert!(h.query_by_label(column).is_some(), "the column {column}");
    }
    assert!(h.query_by_label_contains("computing dfki-v1 on").is_some());
    let start = Instant::now();
    while h.state().robustness().outcome.is_none() && start.elapsed() < Duration::from_secs(300) {
        h.step();
        std::thread::sleep(Duration::from_millis(20));
    }
    h.step();
    // The published, deterministic figures of the preset under dfki-v1.
    for score in ["11.0 %", "9.5 %", "19.0 %"] {
        assert!(h.query_by_label_contains(score).is_some(), "the score {score}");
    }
}

#[test]
fn the_robustness_window_says_why_a_score_is_zero() {
    // book-sim's law on the DFKI arm: no run of dfki-v1 reaches the top in 10 s.
    let mut h = harness("book-sim", false);
    // The window opens on the book's own protocol for the book's pendubot.
    h.key_press(egui::Key::U);
    h.step();
    assert_eq!(h.state().robustness().protocol(), "book");
    assert!(h.query_by_label_contains("computing book on").is_some());
    h.state_mut().robustness_mut().choose_protocol("dfki-v1");
    h.step();
    let start = Instant::now();
    while h.state().robustness().outcome.is_none() && start.elapsed() < Duration::from_secs(300) {
        h.step();
        std::thread::sleep(Duration::from_millis(20));
    }
    h.step();
    assert!(
        h.query_by_label_contains(
            "Model is 0: no run reached the top (the success box) within the 10 s horizon on dfki-v1's plant."
        )
        .is_some(),
        "the reason under the model's 0"
    );
}

/// The whole protocol in the window, as `pendubot robustness` scores it: 2 x 672 runs,
/// about 70 s in a debug build on 2 cores, so not by default:
/// `cargo test --release --test ui -- --ignored robustness`.
#[test]
#[ignore = "slow in a debug build (2 x 672 runs)"]
fn the_robustness_window_ends_with_the_whole_protocols_scores() {
    let mut h = harness("dfki-energy-pfl", false);
    h.key_press(egui::Key::U);
    h.step();
    let start = Instant::now();
    while !h.state().robustness().outcome.as_ref().is_some_and(|o| o.full) && start.elapsed() < Duration::from_secs(600)
    {
        h.step();
        std::thread::sleep(Duration::from_millis(50));
    }
    h.step();
    let scenario = Scenario::preset("dfki-energy-pfl").expect("preset");
    let engine = Engine::new(Protocol::load("dfki-v1").expect("dfki-v1"), &scenario, 0).expect("engine");
    let records = engine.run_cpu(&mut |_| Ok(())).expect("runs");
    let expected = scores(engine.protocol(), &records);
    let shown = h.state().robustness().outcome.as_ref().map(|o| o.scores.clone());
    assert_eq!(shown.as_ref(), Some(&expected));
    let overall = format!("{:.1} %", 100.0 * expected.overall);
    assert!(h.query_by_label_contains(&overall).is_some(), "the overall {overall}");
    assert!(h.query_by_label_contains("computing").is_none());
}

#[test]
fn the_compare_window_runs_pfl_beside_the_energy_law_in_lockstep() {
    let mut h = harness("book-sim", true);
    step_until(&mut h, |s| s.sample.t > 0.0);
    h.key_press(egui::Key::C);
    h.step();
    h.get_by_label("energy law vs Spong's PFL").click();
    let start = Instant::now();
    while h
        .state()
        .compare_run()
        .and_then(|r| r.data.latest)
        .is_none_or(|s| s.t < 0.2)
    {
        assert!(start.elapsed() < Duration::from_secs(10), "no compared samples");
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let app = h.state();
    let run = app.compare_run().expect("a comparison");
    assert_eq!(
        run.names,
        ["book-sim".to_string(), "book-sim + swing.law=pfl".to_string()]
    );
    // Both restarted together and arrive in the same batches: the same samples' times.
    let (main, other) = (app.data(), &run.data);
    assert_eq!(main.traces.q1.len(), other.traces.q1.len());
    assert_eq!(main.latest.map(|s| s.t), other.latest.map(|s| s.t));
    assert_ne!(main.latest.map(|s| s.tau), other.latest.map(|s| s.tau), "two laws");
    h.get_by_label("off").click();
    h.step();
    assert!(h.state().compare_run().is_none());
}

/// A scenario that does not build is said on the status line, not passed over.
#[test]
fn an_invalid_scenario_is_said_on_the_status_line() {
    let mut bad = Scenario::preset("book-sim").expect("preset");
    bad.plant.scale.theta1 = -1.0;
    let error = bad.setup().expect_err("a negative theta1");
    let app = LabApp::new(bad, None);
    assert_eq!(app.status(), format!("The scenario is not valid: {error}"));
    assert!(
        LabApp::new(Scenario::preset("book-sim").expect("preset"), None)
            .status()
            .is_empty()
    );
}
