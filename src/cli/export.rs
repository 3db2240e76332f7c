//! `pendubot export`: a clip, as numbered PNG frames, an animated GIF, or an MP4 or
//! WebM video encoded by ffmpeg.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use super::{CompareArgs, FrameArgs, ScenarioArgs, check_output, check_steps, is_stdout};
use pendubot_app::headless::{
    ClipTarget, FrameMaker, FrameSpec, FrameTimes, GifWriter, Recording, check_time, frame_times,
};
use pendubot_core::cancel;
use pendubot_core::output::{write_atomic, write_frame_png, write_through};
use pendubot_render::PendingFrame;
use pendubot_render::video::{self, Ffmpeg, VideoSettings};

#[derive(Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub compare: CompareArgs,
    /// Simulated time of the first frame, seconds.
    #[arg(long, value_name = "S", default_value_t = 0.0, allow_negative_numbers = true)]
    pub from: f64,
    /// Simulated time of the last frame (default: the scenario's duration).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub to: Option<f64>,
    /// Frames per second of the clip.
    #[arg(long, value_name = "N", default_value_t = 30.0, allow_negative_numbers = true)]
    pub fps: f64,
    /// Simulated seconds per second of clip (time-lapse above 1).
    #[arg(long, value_name = "X", default_value_t = 1.0, allow_negative_numbers = true)]
    pub speed: f64,
    #[command(flatten)]
    pub frame: FrameArgs,
    /// A folder for frame_00000.png, ... (created, with its parents, if needed), FILE.gif,
    /// or FILE.mp4 (H.264) or FILE.webm (VP9), made by ffmpeg from PATH.
    #[arg(long, value_name = "DIR|FILE.gif|FILE.mp4|FILE.webm")]
    pub out: PathBuf,
    /// Export into a folder that holds frames already (they are removed first).
    #[arg(long)]
    pub force: bool,
}

/// `--out` names what a writer makes: a folder for PNG frames (a name without an
/// extension, one ending in /, or a folder that exists), FILE.gif, FILE.mp4 or
/// FILE.webm. Any other extension is refused, not taken for a folder.
fn check_clip_name(out: &Path) -> Result<()> {
    let kinds = "give FILE.gif, FILE.mp4 (H.264), FILE.webm (VP9), or a folder for PNG frames (a name without an extension, or one ending in /)";
    if is_stdout(out) {
        anyhow::bail!("--out -: a clip is not written to standard output; {kinds}");
    }
    let folder = out.as_os_str().as_encoded_bytes().ends_with(b"/") || out.is_dir();
    if let Some(ext) = out.extension()
        && !folder
        && video::VideoFormat::of(out).is_none()
        && !ext.eq_ignore_ascii_case("gif")
    {
        anyhow::bail!(
            "--out {}: no writer makes .{} files; {kinds}",
            out.display(),
            ext.to_string_lossy()
        );
    }
    Ok(())
}

/// The `frame_*.png` files in `dir` (none if it does not exist).
fn old_frames(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("--out {}: cannot read the folder", dir.display())),
    };
    let mut frames = Vec::new();
    for entry in entries {
        let path = entry
            .with_context(|| format!("--out {}: cannot read the folder", dir.display()))?
            .path();
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name.starts_with("frame_") && name.ends_with(".png") {
            frames.push(path);
        }
    }
    Ok(frames)
}

/// Checks the frames folder before any work: not a file, and no frames of an older
/// clip in it unless `force`.
fn check_frames_folder(dir: &Path, force: bool) -> Result<Vec<PathBuf>> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!(
            "--out {}: this is not a folder; give a folder for the frames or a name ending in .gif",
            dir.display()
        );
    }
    if let Some(file) = dir
        .ancestors()
        .skip(1)
        .find(|a| !a.as_os_str().is_empty() && a.exists() && !a.is_dir())
    {
        anyhow::bail!("--out {}: {} is a file, not a folder", dir.display(), file.display());
    }
    let old = old_frames(dir)?;
    if !old.is_empty() && !force {
        anyhow::bail!(
            "--out {}: the folder holds {} frames of an earlier export; add --force to replace them, or give another folder",
            dir.display(),
            old.len()
        );
    }
    Ok(old)
}

/// Creates `dir` and its missing parents, each registered so that an interrupted or
/// failed export removes the folders it made.
fn create_folders(dir: &Path) -> Result<()> {
    let mut missing: Vec<&Path> = dir
        .ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .collect();
    missing.reverse();
    for folder in missing {
        std::fs::create_dir(folder).with_context(|| format!("--out: cannot create the folder {}", folder.display()))?;
        cancel::in_progress().track_folder(folder);
    }
    Ok(())
}

pub(crate) fn run(args: ExportArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
    let compare = args.compare.load(&args.scenario, &scenario)?;
    let duration = scenario.sim.duration;
    let to = args.to.unwrap_or(duration);
    check_time("--from", args.from, duration)?;
    check_time("--to", to, duration)?;
    if to < args.from {
        anyhow::bail!("--to {to} is before --from {}", args.from);
    }
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 240.0) {
        anyhow::bail!("--fps {}: give a frame rate from 1 to 240", args.fps);
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        anyhow::bail!(
            "--speed {}: give a positive number of simulated seconds per clip second",
            args.speed
        );
    }
    check_steps("--to", to, scenario.sim.dt)?;
    let spec = args.frame.spec()?;
    let times = frame_times(args.from, to, args.fps, args.speed)?;
    let frame_count = times.len();
    check_clip_name(&args.out)?;
    let target = ClipTarget::of(&args.out);
    let old = match &target {
        ClipTarget::Gif(path) => {
            check_output("--out", path)?;
            Vec::new()
        }
        ClipTarget::Frames(dir) => check_frames_folder(dir, args.force)?,
        ClipTarget::Video(path, format) => {
            check_output("--out", path)?;
            video::check(*format, spec.size)?;
            Vec::new()
        }
    };
    let mut maker = FrameMaker::new(args.frame.adapter.as_deref())?;
    maker.check(&spec)?;
    let progress = indicatif::ProgressBar::new(frame_count as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {per_sec}, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut recording = Recording::new(scenario)?;
    if let Some((other, names)) = compare {
        recording = recording.with_compare(other, names)?;
    }
    // The frame bar counts; the steps between two frames are too few for a bar of their own.
    let hidden = indicatif::ProgressBar::hidden();
    let started = std::time::Instant::now();
    let mut sim_time = std::time::Duration::ZERO;
    let mut encode_time = std::time::Duration::ZERO;
    let mut clip = Clip {
        times,
        recording: &mut recording,
        maker: &mut maker,
        spec: &spec,
        hidden: &hidden,
        sim_time: &mut sim_time,
    };
    match &target {
        ClipTarget::Frames(dir) => {
            for path in &old {
                std::fs::remove_file(path).with_context(|| format!("--force: cannot remove {}", path.display()))?;
            }
            create_folders(dir)?;
            let (dir, size) = (dir.clone(), spec.size);
            encode_time = clip.pipelined(None, &progress, move |k, rgba| {
                write_frame_png(&dir.join(format!("frame_{k:05}.png")), size[0], size[1], rgba)
            })?;
        }
        ClipTarget::Video(path, format) => {
            let settings = VideoSettings {
                format: *format,
                size: spec.size,
                fps: args.fps,
            };
            write_through(path, |sink| {
                let (ffmpeg, mut input) = Ffmpeg::start(&settings, sink)?;
                encode_time = clip.pipelined(Some(ffmpeg), &progress, move |_, rgba| Ok(input.frame(rgba)?))?;
                Ok(())
            })
            .context("--out")?;
        }
        ClipTarget::Gif(path) => {
            write_atomic(path, |w| {
                let mut gif = GifWriter::new(w, spec.size, args.fps)?;
                for t in clip.times.by_ref() {
                    cancel::check()?;
                    let sim_started = std::time::Instant::now();
                    clip.recording.advance_polling(t, &hidden)?;
                    *clip.sim_time += sim_started.elapsed();
                    let mut rgba = clip.maker.render(&mut clip.recording.app, &spec)?;
                    let started = std::time::Instant::now();
                    gif.frame(spec.size, &mut rgba)?;
                    encode_time += started.elapsed();
                    progress.inc(1);
                }
                Ok(())
            })
            .context("--out")?;
        }
    }
    // The clip is complete: its frames and folders are the user's now.
    cancel::in_progress().keep_all();
    progress.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    super::say(format_args!(
        "wrote {frame_count} frames to {} in {secs:.1} s ({:.1} frames/s, {})\n",
        args.out.display(),
        frame_count as f64 / secs.max(1e-9),
        maker.adapter_name()
    ));
    super::say(format_args!(
        "time: simulation {:.1} s, UI build {:.1} s, render and readback {:.1} s, encoding {:.1} s{}\n",
        sim_time.as_secs_f64(),
        maker.timings.ui.as_secs_f64(),
        maker.timings.gpu.as_secs_f64(),
        encode_time.as_secs_f64(),
        match target {
            ClipTarget::Frames(_) => " (PNG, on its own thread)".to_string(),
            ClipTarget::Gif(_) => " (GIF)".to_string(),
            ClipTarget::Video(_, format) => format!(
                " (handing frames to ffmpeg, which encodes {} in its own process)",
                format.encoder()
            ),
        }
    ));
    Ok(0)
}

/// The largest allocation glibc serves from its heaps, and the free memory it keeps
/// at a heap's top before it gives it back to the system.
const KEPT_FREE_BYTES: libc::c_int = 32 << 20;

/// Keeps memory freed between frames in the process. Lavapipe allocates and frees
/// several megabytes on its own thread every frame; glibc otherwise hands them back
/// (`madvise`) and the next frame faults them in again, 4 KB at a time: a quarter of
/// a second of a 120-frame export went to the kernel. The cost is at most
/// [`KEPT_FREE_BYTES`] of unused memory per heap. Only the allocator's tuning
/// changes, so a failure (another C library) changes nothing else. Call it before any
/// other thread is started (`cli::main` does, for `export`): malloc reads these
/// settings without a lock.
pub(crate) fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: `mallopt` only sets the allocator's tuning parameters; it is called
        // while this is the only thread (see above), and both values are in the
        // documented ranges (the mmap threshold at most 32 MiB on 64-bit systems).
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, KEPT_FREE_BYTES) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, KEPT_FREE_BYTES) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

/// A clip being made: its frame times, the run they show, and where the time goes.
struct Clip<'a> {
    times: FrameTimes,
    recording: &'a mut Recording,
    maker: &'a mut FrameMaker,
    spec: &'a FrameSpec,
    hidden: &'a indicatif::ProgressBar,
    sim_time: &'a mut std::time::Duration,
}

impl Clip<'_> {
    /// Renders every frame and hands each, in order, to `write` on a thread of its own
    /// while the next frames render; returns the time `write` was busy. The bounded
    /// channels keep memory at a few frames whatever the clip's length, and the writer
    /// hands each frame's buffer back for reuse. With `ffmpeg`, `write` feeds it and the
    /// clip is complete only when ffmpeg then exited with 0; on any failure ffmpeg is
    /// killed first, which also frees a writer blocked on its pipe.
    fn pipelined(
        &mut self,
        ffmpeg: Option<Ffmpeg>,
        bar: &indicatif::ProgressBar,
        write: impl FnMut(usize, &[u8]) -> Result<()> + Send + 'static,
    ) -> Result<std::time::Duration> {
        let (tx, writer, recycled) = spawn_writer(bar, write);
        let rendered = self.render_into(&tx, &recycled);
        drop(tx);
        if let Err(e) = rendered {
            drop(ffmpeg);
            // The writer's own error, if any, follows from the one that stopped the clip
            // (ffmpeg killed under it): that one is the news. A crash is news of its own.
            match writer.join() {
                Ok(Ok(_)) => {}
                Ok(Err(w)) => log::debug!("the frame writer stopped too: {w:#}"),
                Err(_) => log::error!("the frame writer thread crashed"),
            }
            return Err(e);
        }
        // The writer ends when the channel is drained, or at once if ffmpeg is gone;
        // either way its input to ffmpeg is closed then, so ffmpeg can end too.
        let written = writer
            .join()
            .map_err(|_| anyhow::anyhow!("the frame writer thread crashed"))?;
        // When ffmpeg stopped reading, why it ended is the news, if it says.
        if let Some(ffmpeg) = ffmpeg {
            ffmpeg.finish()?;
        }
        written
    }

    /// Renders the frames into `tx`: frame k is built and submitted before frame
    /// k - 1 is read back, so the UI work of one frame overlaps the rasterizing of the
    /// one before. Stops early, with `Ok`, when the writer has stopped (on an error,
    /// which its result says).
    fn render_into(
        &mut self,
        tx: &std::sync::mpsc::SyncSender<(usize, Vec<u8>)>,
        recycled: &std::sync::mpsc::Receiver<Vec<u8>>,
    ) -> Result<()> {
        // Reads frame `k` back and hands it to the writer; false when the writer has stopped.
        let deliver = |maker: &mut FrameMaker, k: usize, frame: PendingFrame| -> Result<bool> {
            let mut rgba = recycled.try_recv().unwrap_or_default();
            maker.finish(frame, &mut rgba)?;
            Ok(tx.send((k, rgba)).is_ok())
        };
        let mut pending: Option<(usize, PendingFrame)> = None;
        for (k, t) in self.times.by_ref().enumerate() {
            cancel::check()?;
            let sim_started = std::time::Instant::now();
            self.recording.advance_polling(t, self.hidden)?;
            *self.sim_time += sim_started.elapsed();
            let frame = self.maker.begin(&mut self.recording.app, self.spec)?;
            if let Some((done, previous)) = pending.replace((k, frame))
                && !deliver(self.maker, done, previous)?
            {
                return Ok(());
            }
        }
        if let Some((done, last)) = pending {
            deliver(self.maker, done, last)?;
        }
        Ok(())
    }
}

type Writer = (
    std::sync::mpsc::SyncSender<(usize, Vec<u8>)>,
    std::thread::JoinHandle<Result<std::time::Duration>>,
    std::sync::mpsc::Receiver<Vec<u8>>,
);

/// A thread that hands each frame sent to it to `write`, moves `bar` on, and sends
/// the buffer back; it stops at the first error, which its result is.
fn spawn_writer(
    bar: &indicatif::ProgressBar,
    mut write: impl FnMut(usize, &[u8]) -> Result<()> + Send + 'static,
) -> Writer {
    let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, Vec<u8>)>(1);
    let (give_back, recycled) = std::sync::mpsc::sync_channel::<Vec<u8>>(2);
    let bar = bar.clone();
    let writer = std::thread::spawn(move || -> Result<std::time::Duration> {
        let mut busy = std::time::Duration::ZERO;
        for (k, rgba) in rx {
            let started = std::time::Instant::now();
            write(k, &rgba)?;
            busy += started.elapsed();
            bar.inc(1);
            // The buffer goes back for reuse; when the renderer has two spare already, or
            // has stopped, it is dropped (the renderer allocates one when it has none).
            use std::sync::mpsc::TrySendError::{Disconnected, Full};
            match give_back.try_send(rgba) {
                Ok(()) | Err(Full(_) | Disconnected(_)) => {}
            }
        }
        Ok(busy)
    });
    (tx, writer, recycled)
}
