//! The frame routine shared by the window and the headless path.

use crate::gpu::{Gpu, GpuError, MapRequest, copy_to_buffer, pack_rows, read_mapped, readback_buffer, request_map};
use crate::render::ArmResources;

/// egui's renderer with our arm pipeline installed in its callback resources.
pub struct FrameRenderer {
    pub renderer: egui_wgpu::Renderer,
    pub format: wgpu::TextureFormat,
}

/// The target format of the headless path (egui wants a non-sRGB target).
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

impl FrameRenderer {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat, options: egui_wgpu::RendererOptions) -> Self {
        let mut renderer = egui_wgpu::Renderer::new(device, format, options);
        renderer
            .callback_resources
            .insert(ArmResources::new(device, format, options.msaa_samples));
        Self { renderer, format }
    }

    /// Draws one egui frame (`output` from `Context::run_ui`) into `view` of
    /// `size_px`, clearing it first; returns the submission to wait on.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        view: &wgpu::TextureView,
        ctx: &egui::Context,
        output: egui::FullOutput,
        size_px: [u32; 2],
    ) -> wgpu::SubmissionIndex {
        self.render_then(device, queue, view, ctx, output, size_px, |_| {})
    }

    /// As [`Self::render`], with `then` recording more commands after the frame's pass
    /// into the same submission (the headless path's copy to its readback buffer).
    #[allow(clippy::too_many_arguments)]
    pub fn render_then(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        view: &wgpu::TextureView,
        ctx: &egui::Context,
        mut output: egui::FullOutput,
        size_px: [u32; 2],
        then: impl FnOnce(&mut wgpu::CommandEncoder),
    ) -> wgpu::SubmissionIndex {
        let ppp = output.pixels_per_point;
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: size_px,
            pixels_per_point: ppp,
        };
        let shapes = std::mem::take(&mut output.shapes);
        let primitives = ctx.tessellate(shapes, ppp);
        for (id, deltas) in output.textures_delta.set.drain() {
            for delta in &deltas {
                self.renderer.update_texture(device, queue, id, delta);
            }
        }
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        let user = self
            .renderer
            .update_buffers(device, queue, &mut encoder, &primitives, &screen);
        let clear = ctx.global_style().visuals.panel_fill;
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("frame"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color {
                                r: f64::from(clear.r()) / 255.0,
                                g: f64::from(clear.g()) / 255.0,
                                b: f64::from(clear.b()) / 255.0,
                                a: 1.0,
                            }),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    ..Default::default()
                })
                .forget_lifetime();
            self.renderer.render(&mut pass, &primitives, &screen);
        }
        then(&mut encoder);
        let submission = queue.submit(user.into_iter().chain([encoder.finish()]));
        for id in output.textures_delta.free.drain() {
            self.renderer.free_texture(&id);
        }
        submission
    }
}

/// An offscreen target: the frame routine draws into a texture, which is read back.
///
/// Two targets take turns, so that a caller can build and submit the next frame while
/// the adapter still draws this one ([`Offscreen::submit`], then [`Offscreen::read`]).
pub struct Offscreen {
    pub gpu: Gpu,
    pub frame: FrameRenderer,
    targets: [Option<Target>; 2],
    next: usize,
}

struct Target {
    texture: wgpu::Texture,
    buffer: wgpu::Buffer,
    size: [u32; 2],
}

/// A frame submitted to the adapter, its pixels on their way to a mapped buffer.
#[must_use = "read the frame back with Offscreen::read"]
pub struct PendingFrame {
    slot: usize,
    submission: wgpu::SubmissionIndex,
    mapped: MapRequest,
}

impl Offscreen {
    pub fn new(gpu: Gpu) -> Self {
        let frame = FrameRenderer::new(&gpu.device, OFFSCREEN_FORMAT, egui_wgpu::RendererOptions::PREDICTABLE);
        Self {
            gpu,
            frame,
            targets: [None, None],
            next: 0,
        }
    }

    /// The largest side a frame may have on this adapter.
    pub fn max_side(&self) -> u32 {
        self.gpu.device.limits().max_texture_dimension_2d
    }

    /// Target `slot`, made again only when the size changes.
    fn target(&mut self, slot: usize, size_px: [u32; 2]) -> &Target {
        let device = &self.gpu.device;
        let target = self.targets[slot]
            .take()
            .filter(|t| t.size == size_px)
            .unwrap_or_else(|| Target {
                texture: device.create_texture(&wgpu::TextureDescriptor {
                    label: Some("offscreen frame"),
                    size: wgpu::Extent3d {
                        width: size_px[0],
                        height: size_px[1],
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format: OFFSCREEN_FORMAT,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                    view_formats: &[],
                }),
                buffer: readback_buffer(device, size_px[0], size_px[1]),
                size: size_px,
            });
        self.targets[slot].insert(target)
    }

    /// Draws `output` into the next free target and copies it to that target's
    /// readback buffer, in one submission; returns at once. At most two frames may be
    /// pending: read one back before submitting a third.
    pub fn submit(&mut self, ctx: &egui::Context, output: egui::FullOutput, size_px: [u32; 2]) -> PendingFrame {
        let slot = self.next;
        self.next = 1 - slot;
        let (texture, buffer) = {
            let t = self.target(slot, size_px);
            (t.texture.clone(), t.buffer.clone())
        };
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let submission = self.frame.render_then(
            &self.gpu.device,
            &self.gpu.queue,
            &view,
            ctx,
            output,
            size_px,
            |encoder| copy_to_buffer(encoder, &texture, &buffer),
        );
        PendingFrame {
            slot,
            submission,
            mapped: request_map(&buffer),
        }
    }

    /// Waits for `pending` and puts its RGBA8 pixels, rows packed, into `out` (whose
    /// allocation is reused: a clip does not ask the system for fresh pages per frame).
    pub fn read(&mut self, pending: PendingFrame, out: &mut Vec<u8>) -> Result<(), GpuError> {
        let Some(target) = &self.targets[pending.slot] else {
            return Err(GpuError::Readback("the frame's target is gone".into()));
        };
        read_mapped(
            &self.gpu.device,
            &target.buffer,
            pending.submission,
            pending.mapped,
            |bytes| pack_rows(bytes, target.size[0], out),
        )
    }

    /// Renders `output` and returns its RGBA8 pixels, rows packed.
    pub fn render(
        &mut self,
        ctx: &egui::Context,
        output: egui::FullOutput,
        size_px: [u32; 2],
    ) -> Result<Vec<u8>, GpuError> {
        let pending = self.submit(ctx, output, size_px);
        let mut out = Vec::new();
        self.read(pending, &mut out)?;
        Ok(out)
    }
}
