//! `pendubot export`: a clip, as numbered PNG frames or an animated GIF.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::headless::{ClipTarget, FrameMaker, GifWriter, Recording, check_time, frame_times};
use super::{FrameArgs, ScenarioArgs, check_parent};
use crate::export::{write_atomic, write_png};
use crate::render::PendingFrame;

#[derive(Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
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
    /// A folder for frame_00000.png, ... (created if needed), or FILE.gif.
    #[arg(long, value_name = "DIR|FILE.gif")]
    pub out: PathBuf,
}

pub(crate) fn run(args: ExportArgs) -> Result<i32> {
    let scenario = args.scenario.load()?;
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
    let spec = args.frame.spec()?;
    check_parent("--out", &args.out)?;
    let mut maker = FrameMaker::new(args.frame.adapter.as_deref())?;
    maker.check(&spec)?;
    let times = frame_times(args.from, to, args.fps, args.speed);
    let target = ClipTarget::of(&args.out);
    let progress = indicatif::ProgressBar::new(times.len() as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {per_sec}, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut recording = Recording::new(scenario)?;
    let started = std::time::Instant::now();
    let mut sim_time = std::time::Duration::ZERO;
    let mut encode_time = std::time::Duration::ZERO;
    match target {
        ClipTarget::Frames(dir) => {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("--out: cannot create the folder {}", dir.display()))?;
            // PNG encoding runs on a second thread while the next frames render; the
            // bounded channels keep memory at a few frames whatever the clip's length,
            // and the writer hands each frame's buffer back for reuse.
            let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, Vec<u8>)>(1);
            let (give_back, recycled) = std::sync::mpsc::sync_channel::<Vec<u8>>(2);
            let size = spec.size;
            let bar = progress.clone();
            let writer = std::thread::spawn(move || -> Result<std::time::Duration> {
                let mut busy = std::time::Duration::ZERO;
                for (k, rgba) in rx {
                    let started = std::time::Instant::now();
                    write_png(&dir.join(format!("frame_{k:05}.png")), size[0], size[1], &rgba)?;
                    busy += started.elapsed();
                    bar.inc(1);
                    let _ = give_back.try_send(rgba);
                }
                Ok(busy)
            });
            // Reads frame `k` back and hands it to the writer; false when the writer
            // has stopped (on an error, which its result says).
            let deliver = |maker: &mut FrameMaker, k: usize, frame: PendingFrame| -> Result<bool> {
                let mut rgba = recycled.try_recv().unwrap_or_default();
                maker.finish(frame, &mut rgba)?;
                Ok(tx.send((k, rgba)).is_ok())
            };
            // Frame k is built and submitted before frame k - 1 is read back, so the UI
            // work of one frame overlaps the rasterizing of the one before.
            let rendered: Result<()> = (|| {
                let mut pending: Option<(usize, PendingFrame)> = None;
                for (k, &t) in times.iter().enumerate() {
                    let sim_started = std::time::Instant::now();
                    recording.advance_to(t);
                    sim_time += sim_started.elapsed();
                    let frame = maker.begin(&mut recording.app, &spec)?;
                    if let Some((done, previous)) = pending.replace((k, frame))
                        && !deliver(&mut maker, done, previous)?
                    {
                        return Ok(());
                    }
                }
                if let Some((done, last)) = pending {
                    deliver(&mut maker, done, last)?;
                }
                Ok(())
            })();
            drop(tx);
            let written = writer
                .join()
                .map_err(|_| anyhow::anyhow!("the PNG writer thread crashed"))?;
            rendered?;
            encode_time = written?;
        }
        ClipTarget::Gif(path) => {
            write_atomic(&path, |w| {
                let mut gif = GifWriter::new(w, spec.size, args.fps)?;
                for &t in &times {
                    let sim_started = std::time::Instant::now();
                    recording.advance_to(t);
                    sim_time += sim_started.elapsed();
                    let mut rgba = maker.render(&mut recording.app, &spec)?;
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
    progress.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "wrote {} frames to {} in {secs:.1} s ({:.1} frames/s, {})",
        times.len(),
        args.out.display(),
        times.len() as f64 / secs.max(1e-9),
        maker.adapter_name()
    );
    eprintln!(
        "time: simulation {:.1} s, UI build {:.1} s, render and readback {:.1} s, encoding {:.1} s{}",
        sim_time.as_secs_f64(),
        maker.timings.ui.as_secs_f64(),
        maker.timings.gpu.as_secs_f64(),
        encode_time.as_secs_f64(),
        if matches!(ClipTarget::of(&args.out), ClipTarget::Frames(_)) {
            " (PNG, on its own thread)"
        } else {
            " (GIF)"
        }
    );
    Ok(0)
}
