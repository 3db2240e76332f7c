//! The desktop window: winit event loop, a wgpu surface, egui through egui-winit, and
//! the shared frame routine. The simulation runs on the worker thread.

use std::sync::Arc;

use anyhow::{Context as _, Result};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Fullscreen, Window, WindowId};

use super::LabApp;
use super::x11;
use crate::worker::Worker;
use pendubot_core::scenario::Scenario;
use pendubot_gpu::{self as gpu, AdapterPolicy, Gpu};
use pendubot_render::FrameRenderer;

/// How the window starts.
pub struct Options {
    pub scenario: Scenario,
    /// A scenario run beside it (`--compare`), and the legend's names of the two.
    pub compare: Option<(Scenario, [String; 2])>,
    pub time_scale: f64,
    /// Log pace and memory every 10 s and close after this long (a benchmark).
    pub bench_seconds: Option<f64>,
    /// A lesson to give from its first step (`--lesson`); it replaces `scenario`.
    pub lesson: Option<pendubot_core::scenario::lesson::Lesson>,
    /// A robot's record played beside the run (`--record`): a ghost arm and the error.
    pub record: Option<super::reference::Reference>,
}

/// Resident memory of this process in bytes (Linux), for the benchmark log.
fn resident_bytes() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

/// Opens the window and runs until it is closed.
pub fn run(options: Options) -> Result<()> {
    let event_loop = EventLoop::new().map_err(|e| {
        // winit's text starts "os error at <its source file>:<line>: "; the reason follows.
        let text = e.to_string();
        let reason = text
            .split_once(".rs:")
            .and_then(|(_, rest)| rest.split_once(": "))
            .map_or(text.as_str(), |(_, reason)| reason)
            .trim_end_matches('.');
        anyhow::anyhow!(
            "cannot open a window: no display ({reason}). Run it on a desktop (or under xvfb-run), or use the headless commands: `pendubot simulate`, `pendubot render --out frame.png`, `pendubot export --out clip/`"
        )
    })?;
    event_loop.set_control_flow(ControlFlow::Wait);
    x11::on_display_lost_exit(&event_loop);
    let mut app = WindowApp {
        options: Some(options),
        running: None,
        error: None,
    };
    event_loop.run_app(&mut app).context("the window's event loop failed")?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

struct WindowApp {
    options: Option<Options>,
    running: Option<Running>,
    error: Option<anyhow::Error>,
}

struct Running {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    gpu: Gpu,
    config: wgpu::SurfaceConfiguration,
    frame: FrameRenderer,
    egui_state: egui_winit::State,
    lab: LabApp,
    visible: bool,
    bench: Option<Bench>,
    /// Texture uploads of frames that could not be drawn, for the next one.
    textures: TextureBacklog,
    /// Screenshots saved so far (each gets its own file).
    screenshots: u32,
    /// The window's surface is gone (destroyed from outside): the app ends.
    gone: bool,
}

/// egui sends each texture upload once: a frame that cannot be drawn (no surface
/// texture) must hand its uploads and frees on to the next, or glyphs and images go
/// missing for good.
#[derive(Default)]
struct TextureBacklog(egui::TexturesDelta);

impl Drop for TextureBacklog {
    fn drop(&mut self) {
        // The window is going: no frame will take these.
        self.0.clear();
    }
}

impl TextureBacklog {
    /// Keeps the deltas of a frame that was not drawn.
    fn keep(&mut self, delta: egui::TexturesDelta) {
        self.0.append(delta);
    }

    /// The deltas of the frame about to be drawn, after every one kept.
    fn with(&mut self, delta: egui::TexturesDelta) -> egui::TexturesDelta {
        let mut all = std::mem::take(&mut self.0);
        all.append(delta);
        all
    }
}

/// The `--bench-seconds` log: pace, frame times and memory.
struct Bench {
    started: std::time::Instant,
    until: f64,
    next_log: f64,
    frames: Vec<f64>,
}

impl Running {
    fn new(event_loop: &ActiveEventLoop, options: Options) -> Result<Running> {
        let scenario = options.scenario;
        let attributes = Window::default_attributes()
            .with_title("Pendubot Lab")
            .with_inner_size(winit::dpi::LogicalSize::new(1280.0, 800.0));
        let window = Arc::new(
            event_loop
                .create_window(attributes)
                .context("cannot create the window")?,
        );
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
            event_loop.owned_display_handle(),
        )));
        let surface = instance
            .create_surface(window.clone())
            .context("cannot create a drawing surface for the window")?;
        let gpu = gpu::request(instance, AdapterPolicy::HardwareFirst, None, Some(&surface))?;
        let size = window.inner_size();
        let caps = surface.get_capabilities(&gpu.adapter);
        // egui wants a non-sRGB target.
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| !f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .context("the surface offers no texture format")?;
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            color_space: Default::default(),
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps
                .alpha_modes
                .first()
                .copied()
                .unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
        };
        surface.configure(&gpu.device, &config);
        let frame = FrameRenderer::new(&gpu.device, format, egui_wgpu::RendererOptions::default());
        let ctx = egui::Context::default();
        let egui_state = egui_winit::State::new(
            ctx,
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(gpu.device.limits().max_texture_dimension_2d as usize),
        );
        let settings = super::Settings {
            time_scale: options.time_scale,
            ..Default::default()
        };
        let worker = Worker::spawn(scenario.clone(), settings.time_scale(), true)?;
        let mut lab = LabApp::new(scenario, Some(worker));
        *lab.settings_mut() = settings;
        if let Some((other, names)) = options.compare {
            lab.set_compare(other, names);
        }
        if let Some(lesson) = options.lesson {
            lab.start_lesson(lesson);
        }
        lab.data_mut().set_record(options.record);
        let bench = options.bench_seconds.map(|until| Bench {
            started: std::time::Instant::now(),
            until,
            next_log: 10.0,
            frames: Vec::new(),
        });
        Ok(Running {
            window,
            surface,
            gpu,
            config,
            frame,
            egui_state,
            lab,
            visible: true,
            bench,
            textures: TextureBacklog::default(),
            screenshots: 0,
            gone: false,
        })
    }

    fn resize(&mut self, width: u32, height: u32) {
        if width == 0 || height == 0 {
            // Minimized: draw nothing until it comes back.
            self.visible = false;
            return;
        }
        self.visible = true;
        self.config.width = width;
        self.config.height = height;
        self.configure();
    }

    /// (Re)configures the surface. A surface that refuses (its X window destroyed
    /// from outside, say) marks the window gone instead of failing as a panic in
    /// wgpu's default error handler.
    fn configure(&mut self) {
        let scope = self.gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        self.surface.configure(&self.gpu.device, &self.config);
        if let Some(e) = pollster::block_on(scope.pop()) {
            log::debug!("the surface cannot be configured: {e}");
            self.gone = true;
        }
    }

    fn redraw(&mut self) {
        if !self.visible {
            return;
        }
        let frame_start = std::time::Instant::now();
        let raw = self.egui_state.take_egui_input(&self.window);
        let ctx = self.egui_state.egui_ctx().clone();
        let lab = &mut self.lab;
        let mut output = ctx.run_ui(raw, |ui| lab.ui(ui));
        self.egui_state
            .handle_platform_output(&self.window, std::mem::take(&mut output.platform_output));
        let requests = self.lab.take_requests();
        if requests.toggle_fullscreen {
            let full = self.window.fullscreen().is_some();
            self.window
                .set_fullscreen(if full { None } else { Some(Fullscreen::Borderless(None)) });
        }
        let texture = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            other => {
                // No frame this time: keep the uploads for the next one.
                self.textures.keep(std::mem::take(&mut output.textures_delta));
                match other {
                    wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                        // Reconfigure and try again on the next frame.
                        self.configure();
                        self.window.request_redraw();
                    }
                    // Try again, as wgpu's examples do.
                    wgpu::CurrentSurfaceTexture::Timeout => self.window.request_redraw(),
                    // Drawn again when the window shows (WindowEvent::Occluded(false)).
                    wgpu::CurrentSurfaceTexture::Occluded => {}
                    _ => log::warn!("the window's surface gave no frame (a validation error)"),
                }
                return;
            }
        };
        output.textures_delta = self.textures.with(std::mem::take(&mut output.textures_delta));
        let size = [self.config.width, self.config.height];
        let repaint = output
            .viewport_output
            .get(&egui::ViewportId::ROOT)
            .is_some_and(|v| v.repaint_delay.is_zero());
        let shot = (requests.screenshots > 0).then(|| {
            let mut copy = output.clone();
            // The frame itself uploads the textures; the copy only draws.
            copy.textures_delta.clear();
            copy
        });
        let view = texture.texture.create_view(&wgpu::TextureViewDescriptor::default());
        self.frame
            .render(&self.gpu.device, &self.gpu.queue, &view, &ctx, output, size);
        self.window.pre_present_notify();
        self.gpu.queue.present(texture);
        if let Some(copy) = shot {
            let status = match self.screenshot(&ctx, copy, size, requests.screenshots) {
                Ok(paths) => match paths.as_slice() {
                    [one] => format!("Screenshot saved to {one}."),
                    [first, .., last] => format!("{} screenshots saved, {first} to {last}.", paths.len()),
                    [] => String::new(),
                },
                Err(e) => format!("Screenshot failed: {e:#}"),
            };
            self.lab.set_status(status);
        }
        if let Some(b) = &mut self.bench {
            b.frames.push(frame_start.elapsed().as_secs_f64());
        }
        if repaint || self.lab.running() || self.bench.is_some() {
            self.window.request_redraw();
        }
    }

    /// Logs the benchmark's numbers; true when it is time to close.
    fn bench_tick(&mut self) -> bool {
        let Some(b) = &mut self.bench else {
            return false;
        };
        let elapsed = b.started.elapsed().as_secs_f64();
        if elapsed >= b.next_log {
            b.next_log += 10.0;
            let mut frames = std::mem::take(&mut b.frames);
            frames.sort_by(f64::total_cmp);
            let median = frames.get(frames.len() / 2).copied().unwrap_or(0.0);
            let snap = self.lab.data().snapshot.as_ref();
            log::info!(
                "bench t_wall = {elapsed:.0} s: simulated {:.1} s, real-time factor {:.1}x{}, {} frames (median {:.2} ms), resident {:.1} MiB",
                snap.map(|s| s.sample.t).unwrap_or(0.0),
                snap.map(|s| s.real_time_factor).unwrap_or(0.0),
                if snap.is_some_and(|s| s.behind) {
                    " (behind)"
                } else {
                    ""
                },
                frames.len(),
                median * 1e3,
                resident_bytes().unwrap_or(0) as f64 / (1024.0 * 1024.0),
            );
        }
        elapsed >= b.until
    }

    /// Renders the same frame once more into a texture and saves it as PNG, once per
    /// press of the key this frame (each press its own file).
    fn screenshot(
        &mut self,
        ctx: &egui::Context,
        output: egui::FullOutput,
        size: [u32; 2],
        presses: u32,
    ) -> Result<Vec<String>> {
        let texture = self.gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("screenshot"),
            size: wgpu::Extent3d {
                width: size[0],
                height: size[1],
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: self.config.format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let submission = self
            .frame
            .render(&self.gpu.device, &self.gpu.queue, &view, ctx, output, size);
        gpu::wait(&self.gpu.device, submission)?;
        let mut rgba = gpu::read_rgba(&self.gpu.device, &self.gpu.queue, &texture)?;
        if matches!(
            self.config.format,
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
        ) {
            for px in rgba.chunks_exact_mut(4) {
                px.swap(0, 2);
            }
        }
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let mut paths = Vec::new();
        for _ in 0..presses {
            let path = claim_screenshot_name(std::path::Path::new("."), stamp, &mut self.screenshots)?;
            if let Err(e) = pendubot_core::output::write_png(&path, size[0], size[1], &rgba) {
                // Leave no empty file behind under the claimed name, or say it is there.
                return Err(match std::fs::remove_file(&path) {
                    Ok(()) => e,
                    Err(gone) if gone.kind() == std::io::ErrorKind::NotFound => e,
                    Err(kept) => e.context(format!("the empty {} is left behind ({kept})", path.display())),
                });
            }
            paths.push(path.display().to_string());
        }
        Ok(paths)
    }
}

/// A new file for a screenshot in `dir`: `pendubot-screenshot-STAMP-N.png` with the
/// first N (from `*count`) whose file does not exist, created empty at once so that no
/// other press, nor another instance of the app, can take it; never an existing file.
fn claim_screenshot_name(dir: &std::path::Path, stamp: u64, count: &mut u32) -> Result<std::path::PathBuf> {
    loop {
        *count += 1;
        let path = dir.join(format!("pendubot-screenshot-{stamp}-{count}.png"));
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(_) => return Ok(path),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("cannot create {}", path.display())),
        }
    }
}

impl WindowApp {
    /// The window was destroyed from outside: stop the worker and end, as a close.
    /// A surface also goes when the X server ends: then the connection is checked
    /// first, and its loss ends the app as [`x11::on_display_lost_exit`] says.
    fn closed_from_outside(&mut self, event_loop: &ActiveEventLoop) {
        x11::check_display();
        #[expect(
            clippy::let_underscore_must_use,
            reason = "standard output may be closed: the exit code tells all the same"
        )]
        let _ = std::io::Write::write_all(
            &mut std::io::stdout(),
            b"The window was closed from outside; the app ends.\n",
        );
        self.running = None;
        event_loop.exit();
    }
}

impl ApplicationHandler for WindowApp {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        let Some(options) = self.options.take() else {
            return;
        };
        match Running::new(event_loop, options) {
            Ok(r) => {
                r.window.request_redraw();
                self.running = Some(r);
            }
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(r) = self.running.as_mut() else {
            return;
        };
        match event {
            WindowEvent::CloseRequested => {
                // Dropping the app stops the worker cleanly (it joins the thread).
                self.running = None;
                event_loop.exit();
                return;
            }
            // Destroyed from outside (not through CloseRequested): nothing of the
            // window may be asked any more (winit unwraps its geometry).
            WindowEvent::Destroyed => return self.closed_from_outside(event_loop),
            _ => {}
        }
        let response = r.egui_state.on_window_event(&r.window, &event);
        match event {
            WindowEvent::Resized(size) => r.resize(size.width, size.height),
            WindowEvent::Occluded(occluded) => {
                r.visible = !occluded && r.config.width > 0;
                if r.visible {
                    r.window.request_redraw();
                }
            }
            WindowEvent::ScaleFactorChanged { .. } => r.window.request_redraw(),
            WindowEvent::RedrawRequested => {
                r.redraw();
                if r.bench_tick() {
                    self.running = None;
                    event_loop.exit();
                    return;
                }
            }
            _ => {}
        }
        if r.gone {
            return self.closed_from_outside(event_loop);
        }
        if response.repaint {
            r.window.request_redraw();
        }
    }

    /// Between events: a hidden window draws nothing, so take in the worker's output
    /// here (every 100 ms) rather than let it pile up until the window shows again.
    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let Some(r) = self.running.as_mut() else {
            return;
        };
        if r.visible {
            event_loop.set_control_flow(ControlFlow::Wait);
        } else {
            r.lab.poll_worker();
            event_loop.set_control_flow(ControlFlow::WaitUntil(
                std::time::Instant::now() + std::time::Duration::from_millis(100),
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image() -> egui::ImageData {
        egui::ImageData::Color(std::sync::Arc::new(egui::ColorImage::filled(
            [1, 1],
            egui::Color32::WHITE,
        )))
    }

    /// A whole upload of texture `id`, or a patch of it.
    fn upload(id: u64, whole: bool) -> egui::TexturesDelta {
        let options = egui::TextureOptions::LINEAR;
        let delta = if whole {
            egui::epaint::ImageDelta::full(image(), options)
        } else {
            egui::epaint::ImageDelta::partial([0, 0], image(), options)
        };
        let mut d = egui::TexturesDelta::default();
        d.push(egui::TextureId::Managed(id), delta);
        d
    }

    #[test]
    fn uploads_of_frames_not_drawn_reach_the_next_frame_in_order() {
        let mut backlog = TextureBacklog::default();
        // Frame 1 (not drawn) uploads the font atlas; frame 2 (not drawn) patches it
        // with new glyphs and frees an image; frame 3 is drawn and uploads another.
        backlog.keep(upload(0, true));
        let mut second = upload(0, false);
        second.free(egui::TextureId::Managed(7));
        backlog.keep(second);
        let drawn = backlog.with(upload(2, true));
        let atlas = &drawn.set[&egui::TextureId::Managed(0)];
        assert_eq!(atlas.len(), 2, "the whole upload, then its patch");
        assert!(atlas[0].is_whole() && !atlas[1].is_whole());
        assert!(drawn.set.contains_key(&egui::TextureId::Managed(2)));
        assert!(drawn.free.contains(&egui::TextureId::Managed(7)));
        // Handed on once: the frame after gets only its own.
        let mut next = backlog.with(upload(3, true));
        assert_eq!(next.set.len(), 1);
        assert!(next.free.is_empty());
        // Handled (as the frame routine would).
        let mut drawn = drawn;
        drawn.clear();
        next.clear();
    }

    #[test]
    fn screenshots_never_take_an_existing_file() {
        let dir = std::env::temp_dir().join(format!("pendubot-shots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        std::fs::write(dir.join("pendubot-screenshot-5-2.png"), b"keep").expect("existing");
        let mut count = 0;
        let names: Vec<_> = (0..4)
            .map(|_| claim_screenshot_name(&dir, 5, &mut count).expect("a name"))
            .collect();
        let names: Vec<_> = names.iter().filter_map(|p| p.file_name()?.to_str()).collect();
        assert_eq!(
            names,
            [
                "pendubot-screenshot-5-1.png",
                "pendubot-screenshot-5-3.png",
                "pendubot-screenshot-5-4.png",
                "pendubot-screenshot-5-5.png"
            ]
        );
        assert_eq!(
            std::fs::read(dir.join("pendubot-screenshot-5-2.png")).expect("kept"),
            b"keep"
        );
        std::fs::remove_dir_all(&dir).expect("cleaned up");
    }
}
