//! What every command promises whatever it is given (docs/reliability.md),
//! through the real binary: special files, one file for two outputs, signals,
//! re-exports, closed and full standard output, sizes and lengths, messages, exit codes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::os::unix::fs::FileTypeExt;
use std::path::Path;
use std::process::{Command, Output, Stdio};

mod common;
use common::{assert_rejected_with, command, names_in, pendubot, send_signal, stderr, wait_until};

/// A bad input: exit code 2, the message, and no CSV file left behind.
#[track_caller]
fn assert_rejected(args: &[&str], message: &str) {
    assert_rejected_with(args, &[("--csv", "out.csv")], message);
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

#[test]
fn a_full_device_is_exit_2_with_the_reason_once_and_stays_a_device() {
    let o = pendubot(&["simulate", "--duration", "0.1", "--csv", "/dev/full"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("No space left on device").count(), 1, "{err}");
    let kind = std::fs::metadata("/dev/full").expect("/dev/full").file_type();
    assert!(kind.is_char_device(), "/dev/full was replaced");
}

#[test]
fn csv_onto_dev_null_and_dev_stdout_is_written_in_place() {
    let o = pendubot(&["simulate", "--duration", "0.002", "--csv", "/dev/null"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::metadata("/dev/null")
            .expect("null")
            .file_type()
            .is_char_device()
    );
    let o = pendubot(&["simulate", "--duration", "0.002", "--csv", "/dev/stdout"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().count(), 1 + 3, "the trace only: {}", stdout(&o));
    assert!(stdout(&o).starts_with("t,q1,dq1,q2,dq2"), "{}", stdout(&o));
    assert!(stderr(&o).contains("final E - E_top"), "the summary moves to stderr");
}

#[test]
fn csv_into_a_fifo_reaches_its_reader_and_the_fifo_stays() {
    let dir = tempfile::tempdir().expect("temp dir");
    let fifo = dir.path().join("pipe");
    assert!(Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).expect("read fifo"))
    };
    let o = pendubot(&["simulate", "--duration", "0.01", "--csv", path_str(&fifo)]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Checked before joining: a replaced FIFO would leave the reader blocked for ever.
    assert!(std::fs::metadata(&fifo).expect("fifo").file_type().is_fifo());
    let text = reader.join().expect("reader");
    assert_eq!(text.lines().count(), 1 + 11, "header and rows at t = 0 .. 0.01");
    assert_eq!(names_in(dir.path()), ["pipe"]);
}

#[test]
fn a_symlink_is_followed_and_stays_a_link() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (link, target) = (dir.path().join("link.csv"), dir.path().join("target.csv"));
    std::os::unix::fs::symlink("target.csv", &link).expect("symlink");
    // Dangling first: the target is created; then replaced atomically.
    for _ in 0..2 {
        let o = pendubot(&["simulate", "--duration", "0.002", "--csv", path_str(&link)]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(std::fs::symlink_metadata(&link).expect("link").file_type().is_symlink());
        let text = std::fs::read_to_string(&target).expect("target written");
        assert_eq!(text.lines().count(), 1 + 3);
    }
    assert_eq!(names_in(dir.path()), ["link.csv", "target.csv"]);
}

#[test]
fn a_folder_a_socket_and_a_file_as_folder_are_refused_in_words() {
    let dir = tempfile::tempdir().expect("temp dir");
    let socket = dir.path().join("sock");
    let _listener = std::os::unix::net::UnixListener::bind(&socket).expect("socket");
    let cases = [
        (dir.path().to_path_buf(), "is a folder; give a file name"),
        (socket.clone(), "is a socket; give a regular file"),
        (dir.path().join("x.csv/"), "names a folder, not a file"),
    ];
    for (path, message) in cases {
        let o = pendubot(&["simulate", "--duration", "0.01", "--csv", path_str(&path)]);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains(message), "{}", stderr(&o));
    }
    let file = dir.path().join("f");
    std::fs::write(&file, "mine").expect("write");
    let o = pendubot(&["simulate", "--duration", "0.01", "--csv", path_str(&file.join("x.csv"))]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.contains("f is a file, not a folder"), "{err}");
    assert!(!err.contains("does not exist"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).expect("f"), "mine");
}

/// A map of four short cells on the CPU: the outputs and streams are what such tests
/// look at, not the map.
const SMALL_MAP: &[&str] = &[
    "basin",
    "--backend",
    "cpu",
    "--grid",
    "2",
    "--duration",
    "0.1",
    "--x",
    "initial.q1:-1:1",
    "--y",
    "initial.q2:-1:1",
];

#[test]
fn one_file_for_two_outputs_or_for_input_and_output_is_refused() {
    let dir = tempfile::tempdir().expect("temp dir");
    let m = dir.path().join("m.png");
    let o = pendubot(&[SMALL_MAP, &["--csv", path_str(&m), "--out", path_str(&m)]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("are the same file"), "{}", stderr(&o));
    let jpg = dir.path().join("m.jpg");
    let o = pendubot(&[SMALL_MAP, &["--out", path_str(&jpg)]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("give a file name ending in .png"), "{}", stderr(&o));
    let scenario = dir.path().join("s.toml");
    std::fs::copy("assets/scenarios/book-sim.toml", &scenario).expect("copy");
    let before = std::fs::read(&scenario).expect("read");
    let o = pendubot(&[
        "simulate",
        "--duration",
        "0.01",
        "--scenario",
        path_str(&scenario),
        "--csv",
        path_str(&scenario),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("are the same file"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&scenario).expect("read"),
        before,
        "the scenario is untouched"
    );
    assert_eq!(names_in(dir.path()), ["s.toml"]);
}

/// Starts `args`, waits for `started` in `dir`, sends `signal`, and returns the output.
fn interrupted(args: &[&str], dir: &Path, started: impl Fn(&[String]) -> bool, signal: &str) -> Output {
    let child = command(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    assert!(
        wait_until(|| started(&names_everywhere(dir))),
        "never started: {:?}",
        names_everywhere(dir)
    );
    send_signal(child.id(), signal);
    child.wait_with_output().expect("wait")
}

/// Every name under `dir`, one level down too.
fn names_everywhere(dir: &Path) -> Vec<String> {
    let mut all = names_in(dir);
    for name in all.clone() {
        all.extend(names_in(&dir.join(&name)));
    }
    all
}

#[test]
fn sigint_and_sigterm_stop_simulate_and_leave_no_file() {
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let dir = tempfile::tempdir().expect("temp dir");
        let csv = dir.path().join("out.csv");
        let o = interrupted(
            &["simulate", "--duration", "1e6", "--csv", path_str(&csv)],
            dir.path(),
            |names| names.iter().any(|n| n.starts_with(".out.csv.tmp-")),
            signal,
        );
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{err}");
        assert!(err.contains("1000000000 steps"), "the size is stated first: {err}");
        assert!(err.contains("interrupted by SIG"), "{err}");
        assert!(names_in(dir.path()).is_empty(), "left {:?}", names_in(dir.path()));
    }
}

#[test]
fn sigint_stops_a_map_and_leaves_no_csv() {
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = dir.path().join("map.csv");
    let o = interrupted(
        &[
            "basin",
            "--backend",
            "cpu",
            "--x",
            "initial.q1:-3:3",
            "--y",
            "initial.q2:-3:3",
            "--grid",
            "64",
            "--duration",
            "300",
            "--csv",
            path_str(&csv),
        ],
        dir.path(),
        |names| names.iter().any(|n| n.starts_with(".map.csv.tmp-")),
        "INT",
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted by SIGINT"), "{err}");
    assert!(names_in(dir.path()).is_empty(), "left {:?}", names_in(dir.path()));
}

#[test]
fn sigint_stops_an_export_and_removes_its_frames_and_folders() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("clips").join("run1");
    let o = interrupted(
        &[
            "export",
            "--set",
            "sim.duration=600",
            "--to",
            "600",
            "--size",
            "64x48",
            "--out",
            path_str(&out),
        ],
        dir.path(),
        |names| names.iter().any(|n| n == "run1"),
        "INT",
    );
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        names_in(dir.path()).is_empty(),
        "left {:?}",
        names_everywhere(dir.path())
    );
    let gif = dir.path().join("c.gif");
    let o = interrupted(
        &[
            "export",
            "--set",
            "sim.duration=600",
            "--to",
            "600",
            "--size",
            "64x48",
            "--out",
            path_str(&gif),
        ],
        dir.path(),
        |names| names.iter().any(|n| n.starts_with(".c.gif.tmp-")),
        "INT",
    );
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(names_in(dir.path()).is_empty(), "left {:?}", names_in(dir.path()));
}

#[test]
fn a_second_ctrl_c_ends_a_blocked_run_at_once() {
    let dir = tempfile::tempdir().expect("temp dir");
    let fifo = dir.path().join("pipe");
    assert!(Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    // Nobody reads the FIFO: opening it blocks, and no poll is reached.
    let mut child = command(&["simulate", "--duration", "1", "--csv", path_str(&fifo)])
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // The handlers are in place once the signal thread runs beside the main one.
    let threads = |pid: u32| {
        std::fs::read_to_string(format!("/proc/{pid}/status"))
            .ok()
            .and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix("Threads:").map(|n| n.trim().to_string()))
            })
            .and_then(|n| n.parse::<u32>().ok())
            .unwrap_or(0)
    };
    assert!(
        wait_until(|| threads(child.id()) >= 2),
        "the handlers were never installed"
    );
    send_signal(child.id(), "INT");
    std::thread::sleep(std::time::Duration::from_millis(500));
    assert!(
        child.try_wait().expect("wait").is_none(),
        "still blocked after one Ctrl+C"
    );
    send_signal(child.id(), "INT");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(130));
}

#[test]
fn re_exporting_into_a_folder_of_frames_needs_force_and_parents_are_created() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("clips").join("run1");
    let export = |to: &str, force: bool| {
        let mut args = vec![
            "export",
            "--to",
            to,
            "--fps",
            "10",
            "--size",
            "32x24",
            "--out",
            path_str(&out),
        ];
        if force {
            args.push("--force");
        }
        pendubot(&args)
    };
    let o = export("0.5", false);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(names_in(&out).len(), 6, "the missing clips/ and run1/ were created");
    let o = export("0.2", false);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("holds 6 frames of an earlier export; add --force"),
        "{}",
        stderr(&o)
    );
    assert_eq!(names_in(&out).len(), 6, "nothing touched");
    let o = export("0.2", true);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        names_in(&out),
        ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    );
    let file = dir.path().join("f");
    std::fs::write(&file, "mine").expect("write");
    let o = pendubot(&[
        "export",
        "--to",
        "0.1",
        "--size",
        "32x24",
        "--out",
        path_str(&file.join("run")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("f is a file, not a folder"), "{}", stderr(&o));
}

/// Runs `args` with standard output given as `stdout`.
fn with_stdout(args: &[&str], stdout: impl Into<Stdio>) -> Output {
    command(args)
        .stdout(stdout)
        .stderr(Stdio::piped())
        .output()
        .expect("runs")
}

#[test]
fn a_closed_stdout_ends_quietly_and_a_full_one_is_exit_2() {
    for args in [
        &["scenarios"][..],
        &["simulate", "--duration", "1"],
        &["--help"],
        SMALL_MAP,
    ] {
        let (reader, writer) = std::io::pipe().expect("pipe");
        drop(reader);
        let o = with_stdout(args, writer);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
        assert!(!err.contains("panicked") && !err.contains("error"), "{args:?}: {err}");
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        let o = with_stdout(args, full);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("No space left on device"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn clips_with_too_many_frames_are_refused_before_any_work() {
    for speed in ["1e-9", "1e-300"] {
        assert_rejected_with(
            &[
                "export", "--to", "20", "--speed", speed, "--fps", "240", "--size", "16x16",
            ],
            &[("--out", "c.gif")],
            "more than the 10000000 a clip may have",
        );
    }
    assert_rejected_with(
        &["export", "--to", "20", "--speed", "1e-9", "--fps", "240"],
        &[("--out", "c.gif")],
        "4.800e12 frames",
    );
}

#[test]
fn runs_with_no_end_are_refused_with_the_figure() {
    assert_rejected(
        &["simulate", "--duration", "1e9", "--dt", "1e-6"],
        "is 1.000e15 steps, more than",
    );
    assert_rejected(
        &["simulate", "--duration", "1e308"],
        "--duration 1e308: out of range; sim.duration must be in [0, 1e12] s",
    );
    assert_rejected(&["simulate", "--dt", "5e-324"], "5e-324");
    assert_rejected_with(
        &["render", "--set", "sim.duration=1e12", "--at", "1e12"],
        &[("--out", "f.png")],
        "--at of 1e12 s at dt = 0.001 s is 1.000e15 steps",
    );
    assert_rejected_with(
        &[
            "basin",
            "--backend",
            "cpu",
            "--duration",
            "1e9",
            "--x",
            "initial.q1:-1:1",
            "--y",
            "initial.q2:-1:1",
        ],
        &[("--csv", "m.csv")],
        "4096 cells of 1000000000000 steps is 4.096e15 steps",
    );
}

#[test]
fn messages_say_what_is_wrong_once() {
    let o = pendubot(&["simulate", "--every", "10"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--every sets the rows of the CSV trace, and no --csv was given"));
    let dir = tempfile::tempdir().expect("temp dir");
    let o = pendubot(&["simulate", "--scenario", path_str(dir.path())]);
    let err = stderr(&o);
    assert_eq!(err.matches("Is a directory").count(), 1, "{err}");
    let o = command(&["render", "--out", path_str(&dir.path().join("f.png"))])
        .env("WGPU_BACKEND", "bogus")
        .output()
        .expect("runs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("WGPU_BACKEND=bogus: 'bogus' is not a backend; give one or more of vulkan"),
        "{err}"
    );
    assert!(!err.contains("Backends(0x0)"), "{err}");
    let o = command(&["app"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .expect("runs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("cannot open a window: no display (neither WAYLAND_DISPLAY"),
        "{err}"
    );
    assert!(!err.contains(".cargo") && !err.contains(".rs:"), "{err}");
}

#[test]
fn a_render_without_a_runtime_dir_prints_no_mesa_complaint() {
    let dir = tempfile::tempdir().expect("temp dir");
    let o = command(&[
        "render",
        "--size",
        "32x24",
        "--out",
        path_str(&dir.path().join("f.png")),
    ])
    .env_remove("XDG_RUNTIME_DIR")
    .output()
    .expect("runs");
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
}

#[test]
fn a_machine_without_an_adapter_is_exit_3() {
    let dir = tempfile::tempdir().expect("temp dir");
    let o = command(&["render", "--out", path_str(&dir.path().join("f.png"))])
        .env("WGPU_BACKEND", "vulkan")
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .output()
        .expect("runs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("no GPU adapter found"), "{err}");
    assert!(names_in(dir.path()).is_empty());
    // A name the user gave that matches no adapter is theirs to fix: 2.
    let o = pendubot(&[
        "render",
        "--adapter",
        "no-such-adapter",
        "--out",
        path_str(&dir.path().join("f.png")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn an_out_no_writer_knows_is_refused_not_made_a_folder_of_frames() {
    for name in ["clip.avi", "clip.PNG", "frames.v2"] {
        assert_rejected_with(
            &["export", "--to", "0.1", "--size", "32x24"],
            &[("--out", name)],
            &format!(
                "no writer makes .{} files; give FILE.gif, FILE.mp4 (H.264), FILE.webm (VP9), or a folder for PNG frames (a name without an extension, or one ending in /)",
                name.rsplit('.').next().expect("extension")
            ),
        );
    }
    let o = pendubot(&["export", "--to", "0.1", "--size", "32x24", "--out", "-"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--out -: a clip is not written to standard output"),
        "{}",
        stderr(&o)
    );
    assert!(!Path::new("-").exists(), "a folder named - was made");
    // A folder with a dot is still one when it says so, or exists.
    let dir = tempfile::tempdir().expect("temp dir");
    for out in [dir.path().join("run.v2/"), dir.path().to_path_buf()] {
        let o = pendubot(&[
            "export",
            "--to",
            "0.1",
            "--size",
            "32x24",
            "--force",
            "--out",
            path_str(&out),
        ]);
        assert!(o.status.success(), "{}: {}", out.display(), stderr(&o));
    }
    assert!(dir.path().join("run.v2").join("frame_00000.png").exists());
}

#[test]
fn text_from_a_scenario_file_is_checked_as_set_checks_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = dir.path().join("s.toml");
    let text = std::fs::read_to_string("assets/scenarios/book-sim.toml").expect("preset");
    std::fs::write(
        &scenario,
        format!(
            "name = \"two\\nlines\"\n{}",
            text.lines()
                .filter(|l| !l.starts_with("name"))
                .collect::<Vec<_>>()
                .join("\n")
        ),
    )
    .expect("write");
    let o = pendubot(&["simulate", "--duration", "0.01", "--scenario", path_str(&scenario)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("name = \"two\\nlines\": a value is one TOML value on one line"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}
