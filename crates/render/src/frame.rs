//! The frame routine shared by the window and the headless path.

use crate::ArmResources;
use pendubot_gpu::{
    Gpu, GpuError, MapRequest, SizeError, copy_to_buffer, pack_rows, padded_row, read_mapped, readback_buffer,
    request_map,
};

/// egui's renderer with our arm pipeline installed in its callback resources.
pub struct FrameRenderer {
    pub renderer: egui_wgpu::Renderer,
    pub format: wgpu::TextureFormat,
}

/// The target format of the headless path (egui wants a non-sRGB target).
pub(crate) const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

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
        self.render_then(device, queue, Target { view, size_px }, ctx, output, |_| {})
    }

    /// As [`Self::render`], with `then` recording more commands after the frame's pass
    /// into the same submission (the headless path's copy to its readback buffer).
    pub(crate) fn render_then(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        target: Target<'_>,
        ctx: &egui::Context,
        mut output: egui::FullOutput,
        then: impl FnOnce(&mut wgpu::CommandEncoder),
    ) -> wgpu::SubmissionIndex {
        let Target { view, size_px } = target;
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

/// Where a frame is drawn: a view of a texture `size_px` big.
#[derive(Clone, Copy)]
pub struct Target<'a> {
    pub view: &'a wgpu::TextureView,
    pub size_px: [u32; 2],
}

/// An offscreen target: the frame routine draws into a texture, which is read back.
///
/// Two targets take turns, so that a caller can build and submit the next frame while
/// the adapter still draws this one ([`Offscreen::submit`], then [`Offscreen::read`]).
/// A third submit while two frames are pending is refused
/// ([`GpuError::FramesInFlight`]): its target would be the one still being read.
pub struct Offscreen {
    pub gpu: Gpu,
    pub frame: FrameRenderer,
    targets: [Option<Slot>; 2],
    /// Which targets have a frame submitted and not yet read back.
    in_flight: [bool; 2],
    /// Texture uploads of frames refused, for the next frame drawn (egui sends each
    /// upload once).
    textures: egui::TexturesDelta,
    next: usize,
}

impl Drop for Offscreen {
    fn drop(&mut self) {
        // Uploads of a refused frame that no frame took: nothing will draw them now.
        self.textures.clear();
    }
}

/// Frames that may be pending at once (one drawn while the other is read).
pub(crate) const MAX_FRAMES_IN_FLIGHT: usize = 2;

struct Slot {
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
            in_flight: [false; MAX_FRAMES_IN_FLIGHT],
            textures: egui::TexturesDelta::default(),
            next: 0,
        }
    }

    /// The largest side a frame may have on this adapter.
    pub fn max_side(&self) -> u32 {
        self.gpu.device.limits().max_texture_dimension_2d
    }

    /// Checks that a frame of `size_px` fits this adapter: each side within
    /// [`Self::max_side`], and its readback buffer within the device's
    /// `max_buffer_size` (checked before anything is allocated).
    pub fn check_size(&self, size_px: [u32; 2]) -> Result<(), SizeError> {
        let [w, h] = size_px;
        let max = self.max_side();
        if w > max || h > max {
            return Err(SizeError::TooLarge { w, h, max });
        }
        let bytes = readback_bytes(size_px);
        let max_bytes = self.gpu.device.limits().max_buffer_size;
        if bytes > max_bytes {
            return Err(SizeError::ReadbackTooLarge {
                w,
                h,
                bytes,
                max: max_bytes,
            });
        }
        Ok(())
    }

    /// Target `slot`, made again only when the size changes.
    fn target(&mut self, slot: usize, size_px: [u32; 2]) -> &Slot {
        let device = &self.gpu.device;
        let target = self.targets[slot]
            .take()
            .filter(|t| t.size == size_px)
            .unwrap_or_else(|| Slot {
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
    /// pending: a third is refused until one is read back; so is a frame too large
    /// for the adapter ([`Self::check_size`]).
    pub fn submit(
        &mut self,
        ctx: &egui::Context,
        mut output: egui::FullOutput,
        size_px: [u32; 2],
    ) -> Result<PendingFrame, GpuError> {
        let slot = self.next;
        let refused = if self.in_flight[slot] {
            Some(GpuError::FramesInFlight(MAX_FRAMES_IN_FLIGHT))
        } else {
            self.check_size(size_px).err().map(GpuError::from)
        };
        let delta = std::mem::take(&mut output.textures_delta);
        self.textures.append(delta);
        if let Some(e) = refused {
            return Err(e);
        }
        output.textures_delta = std::mem::take(&mut self.textures);
        self.next = (slot + 1) % MAX_FRAMES_IN_FLIGHT;
        let (texture, buffer) = {
            let t = self.target(slot, size_px);
            (t.texture.clone(), t.buffer.clone())
        };
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let submission = self.frame.render_then(
            &self.gpu.device,
            &self.gpu.queue,
            Target { view: &view, size_px },
            ctx,
            output,
            |encoder| copy_to_buffer(encoder, &texture, &buffer),
        );
        self.in_flight[slot] = true;
        Ok(PendingFrame {
            slot,
            submission,
            mapped: request_map(&buffer),
        })
    }

    /// Frames submitted and not yet read back.
    pub fn frames_in_flight(&self) -> usize {
        self.in_flight.iter().filter(|&&f| f).count()
    }

    /// Waits for `pending` and puts its RGBA8 pixels, rows packed, into `out` (whose
    /// allocation is reused: a clip does not ask the system for fresh pages per frame).
    pub fn read(&mut self, pending: PendingFrame, out: &mut Vec<u8>) -> Result<(), GpuError> {
        // Whatever the read gives, the slot is free again (a failed map leaves the
        // buffer unmapped).
        self.in_flight[pending.slot] = false;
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
        let pending = self.submit(ctx, output, size_px)?;
        let mut out = Vec::new();
        self.read(pending, &mut out)?;
        Ok(out)
    }
}

/// Bytes of the readback buffer for a frame of `size_px` (rows padded to 256 bytes).
pub(crate) fn readback_bytes(size_px: [u32; 2]) -> u64 {
    u64::from(padded_row(size_px[0])) * u64::from(size_px[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The headless adapter with a device whose largest buffer is `max_buffer_size`.
    fn offscreen(max_buffer_size: Option<u64>) -> Offscreen {
        let gpu = pendubot_gpu::headless(None).expect("a software adapter (install mesa-vulkan-drivers)");
        let Some(max) = max_buffer_size else {
            return Offscreen::new(gpu);
        };
        let limits = wgpu::Limits {
            max_buffer_size: max,
            ..gpu.adapter.limits()
        };
        let (device, queue) = pollster::block_on(gpu.adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("small buffers"),
            required_limits: limits,
            ..Default::default()
        }))
        .expect("a device with lower limits");
        Offscreen::new(Gpu { device, queue, ..gpu })
    }

    fn empty_frame() -> (egui::Context, egui::FullOutput) {
        let ctx = egui::Context::default();
        let output = ctx.run_ui(egui::RawInput::default(), |ui| {
            ui.label("x");
        });
        (ctx, output)
    }

    #[test]
    fn a_third_frame_in_flight_is_refused_until_one_is_read() {
        let mut off = offscreen(None);
        let (ctx, output) = empty_frame();
        let a = off.submit(&ctx, output.clone(), [16, 8]).expect("first");
        let b = off.submit(&ctx, output.clone(), [16, 8]).expect("second");
        assert_eq!(off.frames_in_flight(), 2);
        assert!(matches!(
            off.submit(&ctx, output.clone(), [16, 8]),
            Err(GpuError::FramesInFlight(2))
        ));
        let mut pixels = Vec::new();
        off.read(a, &mut pixels).expect("read");
        assert_eq!(pixels.len(), 16 * 8 * 4);
        let c = off.submit(&ctx, output, [16, 8]).expect("a slot is free again");
        off.read(b, &mut pixels).expect("read");
        off.read(c, &mut pixels).expect("read");
        assert_eq!(off.frames_in_flight(), 0);
    }

    #[test]
    fn the_readback_buffer_is_checked_against_the_device_before_allocating() {
        let off = offscreen(Some(1 << 20));
        // 512 x 512 RGBA is exactly 1 MiB (rows of 2048 bytes need no padding).
        assert_eq!(off.check_size([512, 512]), Ok(()));
        assert_eq!(
            off.check_size([512, 513]),
            Err(SizeError::ReadbackTooLarge {
                w: 512,
                h: 513,
                bytes: 512 * 4 * 513,
                max: 1 << 20
            })
        );
        let side = off.max_side();
        assert!(matches!(off.check_size([side + 1, 1]), Err(SizeError::TooLarge { .. })));
    }
}
