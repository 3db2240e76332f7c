//! `export --out clip.mp4 | clip.webm` through the real binary and the real ffmpeg
//! (Debian's package `ffmpeg`, which CI installs): frame counts and durations read back
//! with `ffprobe -count_frames`, the frames' pixels, and the failures: ffmpeg missing,
//! ffmpeg failing or closing its pipe, a disk that fills, an ffmpeg that exits with 0
//! after an error or with a broken file, `/dev/full`, odd sizes and sizes the encoders
//! refuse, Ctrl+C. Nothing is left on failure, and nothing is replaced.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

mod common;
use common::{assert_rejected_with, command, names_in, pendubot, send_signal, stderr, wait_until};

fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

/// Runs a tool of Debian's ffmpeg package; fails loudly if it is not installed.
fn tool(name: &str, args: &[&str]) -> Output {
    let o = Command::new(name)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("{name} does not run ({e}): install ffmpeg (apt-get install ffmpeg)"));
    assert!(o.status.success(), "{name} {args:?}: {}", stderr(&o));
    o
}

/// What ffprobe reads from a clip's video stream, frames counted by decoding them.
#[derive(Debug)]
struct Probe {
    codec: String,
    pix_fmt: String,
    size: (u32, u32),
    rate: String,
    frames: u64,
    duration: f64,
}

fn probe(clip: &Path) -> Probe {
    let o = tool(
        "ffprobe",
        &[
            "-v",
            "error",
            "-count_frames",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=codec_name,pix_fmt,width,height,r_frame_rate,nb_read_frames:format=duration",
            "-of",
            "default=noprint_wrappers=1",
            path_str(clip),
        ],
    );
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let field = |key: &str| -> String {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{key}=")))
            .unwrap_or_else(|| panic!("no {key} in {text}"))
            .to_string()
    };
    let number = |key: &str| -> f64 { field(key).parse().unwrap_or_else(|_| panic!("{key} in {text}")) };
    Probe {
        codec: field("codec_name"),
        pix_fmt: field("pix_fmt"),
        size: (number("width") as u32, number("height") as u32),
        rate: field("r_frame_rate"),
        frames: number("nb_read_frames") as u64,
        duration: number("duration"),
    }
}

/// `export` of the default scenario from 0 to `to` at `fps`, 64x48, into `out`.
fn export(to: &str, fps: &str, out: &Path) -> Output {
    pendubot(&[
        "export",
        "--to",
        to,
        "--fps",
        fps,
        "--size",
        "64x48",
        "--out",
        path_str(out),
    ])
}

#[test]
fn mp4_and_webm_hold_the_clips_frames_at_its_rate() {
    let dir = tempfile::tempdir().expect("temp dir");
    // Frames at 0, 1/30, ..., 0.5 s: 16 of them, 16/30 s of video.
    for (name, codec) in [("clip.mp4", "h264"), ("clip.webm", "vp9")] {
        let out = dir.path().join(name);
        let o = export("0.5", "30", &out);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains("wrote 16 frames"), "{}", stderr(&o));
        let p = probe(&out);
        assert_eq!(p.codec, codec, "{p:?}");
        assert_eq!(p.pix_fmt, "yuv420p", "{p:?}");
        assert_eq!(p.size, (64, 48), "{p:?}");
        assert_eq!(p.rate, "30/1", "{p:?}");
        assert_eq!(p.frames, 16, "{name}: {p:?}");
        // A frame more or less would be 1/30 s off.
        assert!((p.duration - 16.0 / 30.0).abs() < 0.5 / 30.0, "{name}: {p:?}");
    }
    // The same command gives the same bytes (as the PNG frames do).
    let again = dir.path().join("again.webm");
    let o = export("0.5", "30", &again);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |p: &Path| std::fs::read(p).expect("read");
    assert!(
        read(&again) == read(&dir.path().join("clip.webm")),
        "two exports differ"
    );
    std::fs::remove_file(&again).expect("remove");
    // A second export replaces the first; no temporary is left beside either.
    let o = export("0.2", "10", &dir.path().join("clip.mp4"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(probe(&dir.path().join("clip.mp4")).frames, 3);
    assert_eq!(names_in(dir.path()), ["clip.mp4", "clip.webm"]);
}

/// The pixels of frame `index` of `clip`, decoded as RGBA.
fn decoded_frame(clip: &Path, index: usize) -> Vec<u8> {
    let select = format!("select=eq(n\\,{index})");
    let o = tool(
        "ffmpeg",
        &[
            "-v",
            "error",
            "-i",
            path_str(clip),
            "-vf",
            &select,
            "-frames:v",
            "1",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgba",
            "pipe:1",
        ],
    );
    o.stdout
}

fn png_pixels(png: &Path) -> Vec<u8> {
    tool(
        "ffmpeg",
        &[
            "-v",
            "error",
            "-i",
            path_str(png),
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgba",
            "pipe:1",
        ],
    )
    .stdout
}

fn mean_difference(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    let sum: u64 = a.iter().zip(b).map(|(x, y)| u64::from(x.abs_diff(*y))).sum();
    sum as f64 / a.len() as f64
}

#[test]
fn a_video_frame_is_the_render_of_its_time() {
    let dir = tempfile::tempdir().expect("temp dir");
    let clip = dir.path().join("c.mp4");
    // The arm alone, large: frame k shows t = k * speed / fps = 2k s.
    let o = pendubot(&[
        "export",
        "--to",
        "20",
        "--fps",
        "1",
        "--speed",
        "2",
        "--view",
        "arm",
        "--size",
        "96x96",
        "--out",
        path_str(&clip),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let render = |at: &str| -> Vec<u8> {
        let png = dir.path().join(format!("at{at}.png"));
        let o = pendubot(&[
            "render",
            "--at",
            at,
            "--view",
            "arm",
            "--size",
            "96x96",
            "--out",
            path_str(&png),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        png_pixels(&png)
    };
    let frame = decoded_frame(&clip, 3);
    let (same, other) = (render("6"), render("14"));
    let (near, far) = (mean_difference(&frame, &same), mean_difference(&frame, &other));
    // Lossy, but close: about one level from the PNG of its own time (the frame of
    // t = 4 is 4.5 away), far from another's.
    assert!(near < 2.0, "frame 3 differs from render --at 6 by {near:.2} on average");
    assert!(
        far > 2.0 * near,
        "frame 3 is as near t = 14 ({far:.2}) as t = 6 ({near:.2})"
    );
}

#[test]
fn without_ffmpeg_on_path_the_export_names_the_package_before_any_work() {
    let empty = tempfile::tempdir().expect("temp dir");
    let dir = tempfile::tempdir().expect("temp dir");
    for name in ["c.mp4", "c.webm"] {
        let o = command(&[
            "export",
            "--to",
            "0.5",
            "--size",
            "64x48",
            "--out",
            path_str(&dir.path().join(name)),
        ])
        .env("PATH", empty.path())
        .output()
        .expect("runs");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("ffmpeg is not on PATH; install it (Debian's package ffmpeg: apt-get install ffmpeg)"),
            "{err}"
        );
        assert!(!err.contains("adapter"), "no adapter is opened first: {err}");
        assert!(names_in(dir.path()).is_empty(), "left {:?}", names_in(dir.path()));
    }
}

#[test]
fn odd_sizes_are_refused_for_video() {
    assert_rejected_with(
        &["export", "--to", "0.5", "--size", "65x48"],
        &[("--out", "c.mp4")],
        "--size 65x48: an MP4 or WebM clip needs an even width and height",
    );
    assert_rejected_with(
        &["export", "--to", "0.5", "--size", "64x47"],
        &[("--out", "c.webm")],
        "give e.g. --size 64x48",
    );
}

/// A folder holding a stand-in `ffmpeg`: a shell script that lists `encoders` for
/// `-encoders` and otherwise runs `body`.
fn fake_ffmpeg(encoders: &str, body: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    let script =
        format!("#!/bin/sh\ncase \"$2\" in -encoders) echo ' V....D {encoders} the encoder'; exit 0;; esac\n{body}\n");
    let path = dir.path().join("ffmpeg");
    std::fs::write(&path, script).expect("script");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    dir
}

fn export_with_path(path_dir: &Path, out: &Path, size: &str) -> Output {
    command(&["export", "--to", "0.5", "--size", size, "--out", path_str(out)])
        .env("PATH", path_dir)
        .output()
        .expect("runs")
}

#[test]
fn an_ffmpeg_that_fails_or_closes_its_pipe_is_exit_3_with_its_words() {
    // It says why and ends without reading a byte: the frames (1.2 MB each) meet a
    // closed pipe, which must not panic; its own words are the message.
    let bin = fake_ffmpeg(
        "libx264",
        "echo 'first line' >&2; echo 'Error: the encoder exploded' >&2; exit 1",
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let o = export_with_path(bin.path(), &dir.path().join("c.mp4"), "640x480");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("ffmpeg failed (exit status: 1): first line; Error: the encoder exploded"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(names_in(dir.path()).is_empty(), "left {:?}", names_in(dir.path()));
    // One without the encoder the format needs: the user's to fix, before any work.
    let o = export_with_path(bin.path(), &dir.path().join("c.webm"), "64x48");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("the ffmpeg on PATH has no libvpx-vp9 encoder"), "{err}");
    assert!(names_in(dir.path()).is_empty(), "left {:?}", names_in(dir.path()));
}

/// The processes whose parent is `pid`, with their names.
fn children(pid: u32) -> Vec<(u32, String)> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // "PID (NAME) STATE PPID ...": the name may hold spaces, so split at its ')'.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let ppid = stat[close + 1..]
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(pid)
            && let Ok(child) = stat[..open].trim().parse::<u32>()
        {
            found.push((child, stat[open + 1..close].to_string()));
        }
    }
    found
}

#[test]
fn sigint_during_a_video_export_kills_ffmpeg_and_leaves_no_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out: PathBuf = dir.path().join("c.mp4");
    let mut child = command(&[
        "export",
        "--set",
        "sim.duration=600",
        "--to",
        "600",
        "--size",
        "64x48",
        "--out",
        path_str(&out),
    ])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .expect("spawn");
    let mut ffmpeg = None;
    assert!(
        wait_until(|| {
            ffmpeg = children(child.id()).into_iter().find(|(_, name)| name == "ffmpeg");
            ffmpeg.is_some() && names_in(dir.path()).iter().any(|n| n.starts_with(".c.mp4.tmp-"))
        }),
        "ffmpeg never started: {:?}",
        names_in(dir.path())
    );
    send_signal(child.id(), "INT");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(130));
    assert!(names_in(dir.path()).is_empty(), "left {:?}", names_in(dir.path()));
    let (pid, _) = ffmpeg.expect("seen");
    assert!(
        !Path::new(&format!("/proc/{pid}")).exists(),
        "ffmpeg ({pid}) still runs after the export ended"
    );
}

#[test]
fn a_video_into_a_fifo_is_written_in_place_and_plays() {
    let dir = tempfile::tempdir().expect("temp dir");
    let fifo = dir.path().join("pipe.mp4");
    assert!(Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(fifo).expect("read fifo"))
    };
    let o = export("0.5", "30", &fifo);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = reader.join().expect("reader");
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::metadata(&fifo).expect("fifo").file_type().is_fifo(),
        "the FIFO stays"
    );
    // Fragmented MP4 (a FIFO cannot seek back to write the index): still 16 frames.
    let copy = dir.path().join("copy.mp4");
    std::fs::write(&copy, bytes).expect("copy");
    let p = probe(&copy);
    assert_eq!((p.codec.as_str(), p.frames), ("h264", 16), "{p:?}");
}

#[test]
fn a_linked_video_is_written_at_its_target_and_keeps_its_mode() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (link, target) = (dir.path().join("link.webm"), dir.path().join("target.webm"));
    std::os::unix::fs::symlink("target.webm", &link).expect("symlink");
    std::fs::write(&target, "old").expect("write");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).expect("chmod");
    let o = export("0.2", "10", &link);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link).expect("link").file_type().is_symlink());
    assert_eq!(probe(&target).frames, 3);
    let mode = std::fs::metadata(&target).expect("meta").permissions().mode();
    assert_eq!(mode & 0o777, 0o600, "the replaced file keeps its permissions");
    assert_eq!(names_in(dir.path()), ["link.webm", "target.webm"]);
}

#[test]
fn ctrl_c_with_ffmpeg_stuck_kills_it_after_the_grace_and_leaves_no_file() {
    // It never reads: the writer blocks on the full pipe, the render loop on the
    // writer, and no poll is reached; the signal's own clean-up must kill it.
    let bin = fake_ffmpeg("libx264", "exec sleep 60");
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("c.mp4");
    let mut child = command(&["export", "--to", "0.5", "--size", "640x480", "--out", path_str(&out)])
        .env("PATH", format!("{}:/usr/bin:/bin", bin.path().display()))
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut stuck = None;
    assert!(
        wait_until(|| {
            stuck = children(child.id()).into_iter().find(|(_, name)| name == "sleep");
            stuck.is_some()
        }),
        "the stand-in never started"
    );
    // Let the pipe fill up and the writer block.
    std::thread::sleep(std::time::Duration::from_millis(500));
    send_signal(child.id(), "INT");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(130));
    assert!(names_in(dir.path()).is_empty(), "left {:?}", names_in(dir.path()));
    let (pid, _) = stuck.expect("seen");
    assert!(
        !Path::new(&format!("/proc/{pid}")).exists(),
        "the stand-in ({pid}) still runs"
    );
}

/// A small tmpfs mounted for one test, unmounted when dropped: a disk that fills.
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    /// Mounts `size` (e.g. "256k") of tmpfs. Mounting needs root, which CI has; it
    /// fails loudly rather than skip.
    fn mount(size: &str) -> SmallDisk {
        let dir = tempfile::tempdir().expect("temp dir");
        let o = Command::new("mount")
            .args([
                "-t",
                "tmpfs",
                "-o",
                &format!("size={size}"),
                "tmpfs",
                path_str(dir.path()),
            ])
            .output()
            .expect("mount runs");
        assert!(
            o.status.success(),
            "this test mounts a {size} tmpfs as a disk that fills, which needs root (CI runs as root): {}",
            stderr(&o)
        );
        SmallDisk { dir }
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Fills the disk but for about `left` bytes.
    fn fill_but(&self, left: u64) {
        let free = {
            let o = tool("df", &["--output=avail", "-B1", path_str(self.path())]);
            let text = String::from_utf8_lossy(&o.stdout).into_owned();
            text.lines()
                .nth(1)
                .and_then(|l| l.trim().parse::<u64>().ok())
                .expect("df")
        };
        let filler = vec![0u8; free.saturating_sub(left) as usize];
        // A short write on the last block is fine (the disk is as full as it gets);
        // any other failure is not.
        if let Err(e) = std::fs::write(self.path().join("filler"), filler) {
            assert_eq!(e.kind(), std::io::ErrorKind::StorageFull, "filling the disk: {e}");
        }
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        // A disk left mounted would hide the temporary folder's removal; say so.
        match Command::new("umount").arg(self.dir.path()).status() {
            Ok(s) if s.success() => {}
            other => eprintln!("umount {}: {other:?}", self.dir.path().display()),
        }
    }
}

/// A clip on a disk that fills while ffmpeg writes it: ffmpeg prints "Error writing
/// trailer ... No space left on device" and exits with 0, and its file has no index.
/// The export must see that, exit 2 (the user's disk), and leave the old clip, and a
/// link's target, byte for byte as they were, with no temporary. A real full disk:
/// a small tmpfs mounted by the test (root; CI runs as root).
#[test]
fn a_video_on_a_disk_that_fills_is_exit_2_and_the_old_clip_stays() {
    for name in ["clip.mp4", "clip.webm"] {
        let disk = SmallDisk::mount("512k");
        let old = disk.path().join(name);
        let o = export("0.1", "10", &old);
        assert!(o.status.success(), "{}", stderr(&o));
        let before = std::fs::read(&old).expect("the old clip");
        // A link beside it, outside the disk, to the same clip.
        let outside = tempfile::tempdir().expect("temp dir");
        let link = outside.path().join(name);
        std::os::unix::fs::symlink(&old, &link).expect("symlink");
        disk.fill_but(48 << 10);
        for out in [&old, &link] {
            let o = pendubot(&[
                "export",
                "--to",
                "3",
                "--fps",
                "30",
                "--size",
                "320x240",
                "--out",
                path_str(out),
            ]);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{name}: {err}");
            assert!(err.contains("No space left on device"), "{name}: {err}");
            assert!(!err.contains("wrote"), "{name}: {err}");
            assert_eq!(
                std::fs::read(&old).expect("the old clip"),
                before,
                "{name}: the old clip changed"
            );
            assert_eq!(
                names_in(disk.path()),
                [name.to_string(), "filler".to_string()],
                "{name}"
            );
            assert!(std::fs::symlink_metadata(&link).expect("link").file_type().is_symlink());
        }
        assert_eq!(probe(&old).frames, 2, "{name}: the old clip still plays");
    }
}

/// A stand-in ffmpeg that reads the frames, writes `bytes` into the file it is
/// given, prints `said` on standard error and exits with 0: an encoder that fails and
/// says success.
fn lying_ffmpeg(bytes: &str, said: &str) -> tempfile::TempDir {
    fake_ffmpeg(
        "libx264",
        &format!("for a; do last=\"$a\"; done; cat > /dev/null; printf '{bytes}' > \"${{last#file:}}\"; {said} exit 0"),
    )
}

/// `export` of 0.5 s at 64x48 into `out` with `bin`'s stand-in first on `PATH`, the
/// system's tools after it.
fn export_with_stand_in(bin: &Path, out: &Path) -> Output {
    command(&["export", "--to", "0.5", "--size", "64x48", "--out", path_str(out)])
        .env("PATH", format!("{}:/usr/bin:/bin", bin.display()))
        .output()
        .expect("runs")
}

#[test]
fn an_ffmpeg_that_exits_0_after_an_error_or_with_a_broken_file_replaces_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("c.mp4");
    std::fs::write(&out, "old").expect("write");
    // It says so: the disk's words make it the user's to fix.
    let bin = lying_ffmpeg(
        "\\000\\000\\000\\030ftypisom",
        "echo 'Error writing trailer of file:x: No space left on device' >&2;",
    );
    let o = export_with_stand_in(bin.path(), &out);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("ffmpeg could not write the clip: Error writing trailer of file:x: No space left on device"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&out).expect("old"), "old");
    assert_eq!(names_in(dir.path()), ["c.mp4"]);
    // It says nothing, and its file has a box that runs past the end: no index.
    let bin = lying_ffmpeg("\\000\\000\\000\\014ftypisom\\000\\000\\020\\000mdat", "");
    let o = export_with_stand_in(bin.path(), &out);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("ffmpeg ended without an error, but the clip it wrote is incomplete (its box 'mdat' at byte 12 claims 4096 bytes, 8 are left)"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&out).expect("old"), "old");
    assert_eq!(names_in(dir.path()), ["c.mp4"]);
}

#[test]
fn a_video_onto_dev_full_through_a_link_is_the_users_output_exit_2() {
    let dir = tempfile::tempdir().expect("temp dir");
    let link = dir.path().join("full.mp4");
    std::os::unix::fs::symlink("/dev/full", &link).expect("symlink");
    let o = export("0.5", "30", &link);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert!(err.contains("ffmpeg could not write the clip"), "{err}");
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::metadata("/dev/full")
            .expect("/dev/full")
            .file_type()
            .is_char_device()
    );
    assert!(std::fs::symlink_metadata(&link).expect("link").file_type().is_symlink());
}

#[test]
fn a_size_the_encoders_refuse_is_refused_before_any_work() {
    for (size, name) in [("16384x16384", "c.mp4"), ("16386x16", "c.webm"), ("16x20000", "c.mp4")] {
        let started = std::time::Instant::now();
        assert_rejected_with(
            &["export", "--to", "0.5", "--size", size],
            &[("--out", name)],
            &format!("--size {size}: ffmpeg's encoders take at most 16384 pixels a side"),
        );
        // No frame of a gigabyte was rendered first.
        assert!(started.elapsed().as_secs() < 10, "{size}: refused only after work");
    }
}
