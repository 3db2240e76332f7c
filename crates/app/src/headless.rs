//! The headless path: the app's own frames rendered offscreen, with no window, to PNG
//! files and GIF clips. The frame is `LabApp::ui` (or any egui UI, such as a map's
//! picture) through the same frame routine as the window, drawn into an offscreen
//! texture.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use thiserror::Error;

use crate::compare::check_pair;
use crate::ui::map_view::{MapPicture, map_frame_ui};
use crate::ui::{LabApp, ViewMode};
use pendubot_batch::Map;
use pendubot_core::cancel::Interrupted;
use pendubot_core::scenario::Scenario;
use pendubot_core::sim::{Divergence, Simulation};
use pendubot_gpu::{self as gpu, GpuError};
use pendubot_render::video::VideoFormat;
use pendubot_render::{Offscreen, PendingFrame};

/// A bad frame request: the user's to fix.
#[derive(Debug, Error, PartialEq)]
pub enum FrameError {
    #[error("--size {0}: expected WIDTHxHEIGHT in pixels, e.g. 1280x720")]
    MalformedSize(String),
    #[error("--size {0}x{1}: both sides must be at least 1 pixel")]
    ZeroSize(u32, u32),
    #[error("--size {w}x{h}: this adapter draws at most {max} pixels a side")]
    TooLarge { w: u32, h: u32, max: u32 },
    #[error("--scale {0}: the UI scale must be a number from 0.25 to 8")]
    BadScale(f32),
    #[error(
        "{count:.3e} frames ({seconds} simulated seconds at {per_frame:.3e} s a frame), more than the {MAX_FRAMES} a clip may have; raise --speed, lower --fps or shorten --from..--to"
    )]
    TooManyFrames { count: f64, seconds: f64, per_frame: f64 },
    #[error("the clip from --from to --to has no frame at {per_frame:.3e} s a frame; give --to after --from")]
    NoFrames { per_frame: f64 },
    #[error("--size: {0}")]
    Size(#[from] gpu::SizeError),
}

/// The most frames one clip may have (at 30 frames/s, about four days of clip).
pub(crate) const MAX_FRAMES: u64 = 10_000_000;

/// Parses `WxH`.
pub fn parse_size(text: &str) -> Result<[u32; 2], FrameError> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| FrameError::MalformedSize(text.to_string()))?;
    let parse = |s: &str| {
        s.trim()
            .parse::<u32>()
            .map_err(|_| FrameError::MalformedSize(text.to_string()))
    };
    let (w, h) = (parse(w)?, parse(h)?);
    if w == 0 || h == 0 {
        return Err(FrameError::ZeroSize(w, h));
    }
    Ok([w, h])
}

/// What a frame shows and how big.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameSpec {
    pub size: [u32; 2],
    /// Pixels per point: the UI scale.
    pub scale: f32,
    pub view: ViewMode,
    pub dark: bool,
}

/// An offscreen renderer of the app's frames, or of any egui UI. It keeps one egui
/// context, so fonts are rasterized and uploaded once per clip rather than once per
/// frame, and textures made in it ([`Self::context`]) reach the frame through its
/// textures delta.
pub struct FrameMaker {
    offscreen: Offscreen,
    ctx: egui::Context,
    /// Where the time went, summed over the frames made.
    pub timings: FrameTimings,
}

/// Time spent per phase of making frames.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameTimings {
    /// Building the UI (every pass), decimation and tessellation.
    pub ui: std::time::Duration,
    /// Drawing on the adapter and reading the pixels back.
    pub gpu: std::time::Duration,
}

impl FrameMaker {
    /// A software adapter first (for repeatable pixels), or the one named.
    pub fn new(adapter: Option<&str>) -> Result<Self, GpuError> {
        let ctx = egui::Context::default();
        // No animations: a frame shows the final state of every fade and slide.
        ctx.all_styles_mut(|s| s.animation_time = 0.0);
        Ok(Self {
            offscreen: Offscreen::new(gpu::headless(adapter)?),
            ctx,
            timings: FrameTimings::default(),
        })
    }

    /// The egui context frames are built in (textures made for a frame belong to it).
    pub fn context(&self) -> &egui::Context {
        &self.ctx
    }

    pub fn adapter_name(&self) -> String {
        gpu::describe(&self.offscreen.gpu.adapter.get_info())
    }

    pub fn check(&self, spec: &FrameSpec) -> Result<(), FrameError> {
        self.check_size(spec.size, spec.scale)
    }

    /// A frame of `size` pixels at `scale` pixels per point fits this adapter.
    pub fn check_size(&self, size: [u32; 2], scale: f32) -> Result<(), FrameError> {
        let max = self.offscreen.max_side();
        let [w, h] = size;
        if w > max || h > max {
            return Err(FrameError::TooLarge { w, h, max });
        }
        if !(scale.is_finite() && (0.25..=8.0).contains(&scale)) {
            return Err(FrameError::BadScale(scale));
        }
        self.offscreen.check_size(size)?;
        Ok(())
    }

    /// Renders `app` as it stands; RGBA8, rows packed.
    pub fn render(&mut self, app: &mut LabApp, spec: &FrameSpec) -> Result<Vec<u8>> {
        let pending = self.begin(app, spec)?;
        let mut pixels = Vec::new();
        self.finish(pending, &mut pixels)?;
        Ok(pixels)
    }

    /// Waits for a frame from [`Self::begin`] and puts its pixels (RGBA8, rows packed)
    /// into `pixels`, reusing its allocation.
    pub fn finish(&mut self, pending: PendingFrame, pixels: &mut Vec<u8>) -> Result<()> {
        let started = std::time::Instant::now();
        self.offscreen.read(pending, pixels)?;
        self.timings.gpu += started.elapsed();
        Ok(())
    }

    /// Builds the frame of `app` as it stands and submits it to the adapter, returning
    /// at once: the caller may prepare the next frame while this one is drawn (at most
    /// two pending), then collect it with [`Self::finish`].
    pub fn begin(&mut self, app: &mut LabApp, spec: &FrameSpec) -> Result<PendingFrame> {
        self.check(spec)?;
        app.set_view(spec.view);
        app.settings_mut().dark = spec.dark;
        self.begin_ui(spec.size, spec.scale, |ui| app.ui(ui))
    }

    /// Renders the UI `build` makes (it runs once per layout pass) in a frame of `size`
    /// pixels at `scale` pixels per point; RGBA8, rows packed.
    pub fn render_ui(&mut self, size: [u32; 2], scale: f32, build: impl FnMut(&mut egui::Ui)) -> Result<Vec<u8>> {
        let pending = self.begin_ui(size, scale, build)?;
        let mut pixels = Vec::new();
        self.finish(pending, &mut pixels)?;
        Ok(pixels)
    }

    /// As [`Self::begin`], for the UI `build` makes (it runs once per layout pass).
    pub(crate) fn begin_ui(
        &mut self,
        size: [u32; 2],
        scale: f32,
        mut build: impl FnMut(&mut egui::Ui),
    ) -> Result<PendingFrame> {
        self.check_size(size, scale)?;
        // A few passes so that the layout settles: the same inputs give the same pixels.
        let ctx = self.ctx.clone();
        let input = || {
            // The frame in points as egui-winit gives a window's: its pixels over the
            // native scale and over the zoom the UI asks for (presentation mode's, the
            // UI scale), which egui multiplies back in when it paints.
            let points = egui::vec2(size[0] as f32, size[1] as f32) / (scale * ctx.zoom_factor());
            let mut raw = egui::RawInput {
                screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, points)),
                time: Some(0.0),
                predicted_dt: 1.0 / 60.0,
                ..Default::default()
            };
            if let Some(v) = raw.viewports.get_mut(&egui::ViewportId::ROOT) {
                v.native_pixels_per_point = Some(scale);
            }
            raw
        };
        let started = std::time::Instant::now();
        let mut output = ctx.run_ui(input(), &mut build);
        for _ in 0..2 {
            let mut next = ctx.run_ui(input(), &mut build);
            // Keep every texture upload: later passes only send what changed.
            let mut deltas = std::mem::take(&mut output.textures_delta);
            deltas.append(std::mem::take(&mut next.textures_delta));
            next.textures_delta = deltas;
            output = next;
        }
        let built = std::time::Instant::now();
        self.timings.ui += built - started;
        let pending = self.offscreen.submit(&ctx, output, size)?;
        self.timings.gpu += built.elapsed();
        Ok(pending)
    }

    /// The picture of `map` (made from `scenario` on `backend`) as a frame of `size`
    /// pixels, on white as a figure: what `basin --out` writes, drawn by the routine
    /// that draws the app's Maps window.
    pub fn render_map(&mut self, map: &Map, scenario: &Scenario, backend: &str, size: [u32; 2]) -> Result<MapFrame> {
        let scale = map_frame_scale(size);
        self.check_size(size, scale)?;
        let picture = MapPicture::new(&self.ctx, map, scenario, backend)?;
        // Light for the figure, then the theme as it was (an app's frames set theirs
        // only when it changes).
        let theme = self.ctx.options(|o| o.theme_preference);
        self.ctx.set_theme(egui::Theme::Light);
        let mut cells = egui::Rect::NOTHING;
        let rgba = self.render_ui(size, scale, |ui| cells = map_frame_ui(ui, &picture).response.rect);
        self.ctx.set_theme(theme);
        let rgba = rgba?;
        Ok(MapFrame {
            rgba,
            size,
            cells: egui::Rect::from_min_max(
                (cells.min.to_vec2() * scale).to_pos2(),
                (cells.max.to_vec2() * scale).to_pos2(),
            ),
        })
    }
}

/// A map's picture from [`FrameMaker::render_map`].
pub struct MapFrame {
    /// RGBA8, rows packed.
    pub rgba: Vec<u8>,
    pub size: [u32; 2],
    /// Where the cells lie, in pixels: `x.min` at the left edge, `y.min` at the bottom.
    pub cells: egui::Rect,
}

/// The UI scale of a map frame: text and lines grow with the picture (a 960 x 720
/// frame at 1 pixel per point), legible from about 480 pixels wide up.
pub fn map_frame_scale([w, h]: [u32; 2]) -> f32 {
    (w.min(h * 4 / 3) as f32 / 960.0).clamp(0.5, 4.0)
}

/// A simulation whose every sample goes into an offline app's traces as it runs, so
/// a frame at any time shows the history up to it; and the run compared with it, if
/// any, stepped to the same times.
pub struct Recording {
    pub sim: Simulation,
    pub app: LabApp,
    /// The compared run (`--compare`): the same clock, its samples in the app's overlay.
    pub compare: Option<Simulation>,
}

impl Recording {
    pub fn new(scenario: Scenario) -> Result<Self> {
        let sim = scenario.setup()?.simulation();
        let app = LabApp::offline(scenario, [sim.sample()], &sim);
        Ok(Self {
            sim,
            app,
            compare: None,
        })
    }

    /// Runs `scenario` beside the main run (which must not have started), named in the
    /// legends by `names` (the main run's first). It must step at the same `sim.dt`.
    pub fn with_compare(mut self, scenario: Scenario, names: [String; 2]) -> Result<Self> {
        let setup = check_pair(self.sim.config.dt, &scenario).context("--compare")?;
        let sim = setup.simulation();
        self.app.set_compare(scenario, names);
        if let Some(data) = self.app.compare_data_mut() {
            data.push(&sim.sample());
        }
        self.app.show_compare_finished(&sim);
        self.compare = Some(sim);
        Ok(self)
    }

    /// Runs to time `t`. A divergence stops its run where it happened (the frame
    /// shows it there) and is returned: the main run's, else the compared run's.
    pub fn advance_to(&mut self, t: f64) -> Result<(), Divergence> {
        let data = self.app.data_mut();
        let main = self.sim.run_until(t, |sim, _| data.push(&sim.sample()));
        self.app.show_finished(&self.sim);
        let mut compared = Ok(());
        if let (Some(sim), Some(data)) = (&mut self.compare, self.app.compare_data_mut()) {
            compared = sim.run_until(t, |sim, _| data.push(&sim.sample()));
        }
        self.show_compare();
        main.and(compared)
    }

    /// As [`Self::advance_to`], in chunks: stops when a signal asks, and moves
    /// `progress` on by the steps taken (of the main run).
    pub fn advance_polling(&mut self, t: f64, progress: &indicatif::ProgressBar) -> Result<(), Interrupted> {
        let data = self.app.data_mut();
        let result = self
            .sim
            .run_polling(t, &mut |n| progress.inc(n), |sim| data.push(&sim.sample()));
        self.app.show_finished(&self.sim);
        result?;
        if let (Some(sim), Some(data)) = (&mut self.compare, self.app.compare_data_mut()) {
            let result = sim.run_polling(t, &mut |_| {}, |sim| data.push(&sim.sample()));
            self.show_compare();
            result?;
        }
        Ok(())
    }

    fn show_compare(&mut self) {
        if let Some(sim) = &self.compare {
            self.app.show_compare_finished(sim);
        }
    }
}

/// Checks a time against the scenario's duration.
pub fn check_time(flag: &str, t: f64, duration: f64) -> Result<()> {
    if !t.is_finite() || t < 0.0 {
        bail!("{flag} {t}: a time must be zero or positive (seconds)");
    }
    if t > duration + 1e-9 {
        bail!(
            "{flag} {t}: beyond the scenario's duration of {duration} s; raise it with --set sim.duration={}",
            t.ceil()
        );
    }
    Ok(())
}

/// Where an export goes.
pub enum ClipTarget {
    Frames(PathBuf),
    Gif(PathBuf),
    /// An MP4 or WebM file, made by ffmpeg.
    Video(PathBuf, VideoFormat),
}

impl ClipTarget {
    pub fn of(path: &Path) -> ClipTarget {
        if let Some(format) = VideoFormat::of(path) {
            return ClipTarget::Video(path.to_path_buf(), format);
        }
        let gif = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("gif"));
        if gif {
            ClipTarget::Gif(path.to_path_buf())
        } else {
            ClipTarget::Frames(path.to_path_buf())
        }
    }
}

/// The simulated times of a clip's frames, made as they are needed.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTimes {
    from: f64,
    step: f64,
    next: u64,
    count: u64,
}

impl Iterator for FrameTimes {
    type Item = f64;

    fn next(&mut self) -> Option<f64> {
        (self.next < self.count).then(|| {
            let t = self.from + self.next as f64 * self.step;
            self.next += 1;
            t
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = usize::try_from(self.count - self.next).unwrap_or(usize::MAX);
        (left, Some(left))
    }
}

impl ExactSizeIterator for FrameTimes {}

/// The simulated time of every frame: frame k shows `from + k * speed / fps`. The
/// count is checked before anything is made: at least one frame, at most
/// `MAX_FRAMES`.
pub fn frame_times(from: f64, to: f64, fps: f64, speed: f64) -> Result<FrameTimes, FrameError> {
    let step = speed / fps;
    let count = ((to - from) / step + 1e-9).floor() + 1.0;
    if count.is_nan() || count < 1.0 {
        return Err(FrameError::NoFrames { per_frame: step });
    }
    if count > MAX_FRAMES as f64 {
        return Err(FrameError::TooManyFrames {
            count,
            seconds: to - from,
            per_frame: step,
        });
    }
    Ok(FrameTimes {
        from,
        step,
        next: 0,
        count: count as u64,
    })
}

/// Encodes frames into a GIF as they come (memory does not grow with the clip).
pub struct GifWriter<W: std::io::Write> {
    encoder: gif::Encoder<W>,
    delay_cs: u16,
}

impl<W: std::io::Write> GifWriter<W> {
    pub fn new(w: W, size: [u32; 2], fps: f64) -> Result<Self> {
        let width = u16::try_from(size[0]).context("a GIF is at most 65535 pixels wide")?;
        let height = u16::try_from(size[1]).context("a GIF is at most 65535 pixels high")?;
        let mut encoder = gif::Encoder::new(w, width, height, &[])?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        Ok(Self {
            encoder,
            delay_cs: (100.0 / fps).round().clamp(1.0, 65535.0) as u16,
        })
    }

    pub fn frame(&mut self, size: [u32; 2], rgba: &mut [u8]) -> Result<()> {
        let mut frame = gif::Frame::from_rgba_speed(size[0] as u16, size[1] as u16, rgba, 20);
        frame.delay = self.delay_cs;
        self.encoder.write_frame(&frame)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_times_are_counted_before_any_is_made() {
        let t = frame_times(0.0, 1.0, 10.0, 1.0).expect("a clip");
        assert_eq!(t.len(), 11);
        assert_eq!(t.last(), Some(1.0));
        assert!(matches!(
            frame_times(0.0, 200.0, 240.0, 1e-9),
            Err(FrameError::TooManyFrames { count, .. }) if count == 4.8e13 + 1.0
        ));
        assert!(matches!(
            frame_times(0.0, 200.0, 240.0, 1e-300),
            Err(FrameError::TooManyFrames { .. })
        ));
        assert!(matches!(
            frame_times(1.0, 0.0, 30.0, 1.0),
            Err(FrameError::NoFrames { .. })
        ));
    }

    #[test]
    fn a_divergence_stops_its_run_and_is_returned() {
        let book = Scenario::preset("book-sim").expect("preset");
        let mut runaway = book.clone();
        runaway.set("initial.dq2=2000").expect("dq2");
        let mut rec = Recording::new(runaway.clone()).expect("valid");
        let diverged = rec.advance_to(1.0).expect_err("a runaway");
        assert!(matches!(diverged, Divergence::Runaway { .. }), "{diverged}");
        assert_eq!(rec.sim.diverged(), Some(&diverged));
        assert!(rec.sim.time() < 1.0, "stopped where it happened: {}", rec.sim.time());
        // The compared run's divergence is returned when the main run's is not.
        let names = ["book".to_string(), "runaway".to_string()];
        let mut rec = Recording::new(book)
            .expect("valid")
            .with_compare(runaway, names)
            .expect("one clock");
        assert_eq!(rec.advance_to(1.0), Err(diverged));
        assert!(
            (rec.sim.time() - 1.0).abs() < 1e-9,
            "the main run went on: {}",
            rec.sim.time()
        );
    }
}
