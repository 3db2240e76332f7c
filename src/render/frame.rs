//! The frame routine shared by the window and the headless path.

use crate::gpu::{Gpu, GpuError, read_rgba_into, readback_buffer};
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
        mut output: egui::FullOutput,
        size_px: [u32; 2],
    ) -> wgpu::SubmissionIndex {
        let ppp = output.pixels_per_point;
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: size_px,
            pixels_per_point: ppp,
        };
        let shapes = std::mem::take(&mut output.shapes);
        let primitives = ctx.tessellate(shapes, ppp);
        if std::env::var_os("DEBUG_AREA").is_some() {
            let mut total = 0.0f64;
            let mut tris = 0usize;
            for p in &primitives {
                if let egui::epaint::Primitive::Mesh(m) = &p.primitive {
                    let mut area = 0.0f64;
                    for t in m.indices.chunks(3) {
                        let [a, b, c] = [t[0], t[1], t[2]].map(|i| m.vertices[i as usize].pos);
                        area += (((b - a).x * (c - a).y - (b - a).y * (c - a).x) as f64).abs() * 0.5;
                    }
                    tris += m.indices.len() / 3;
                    total += area;
                    if area * (ppp as f64).powi(2) > 20000.0 || m.indices.len() > 3000 {
                        eprintln!("mesh clip {:?} tris {} area_px {:.0}", p.clip_rect, m.indices.len() / 3, area * (ppp as f64).powi(2));
                    }
                } else {
                    eprintln!("callback {:?}", p.clip_rect);
                }
            }
            eprintln!("TOTAL tris {tris} area_px {:.0} (frame {} px)", total * (ppp as f64).powi(2), size_px[0] * size_px[1]);
        }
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
        let submission = queue.submit(user.into_iter().chain([encoder.finish()]));
        for id in output.textures_delta.free.drain() {
            self.renderer.free_texture(&id);
        }
        submission
    }
}

/// An offscreen target: the frame routine draws into a texture, which is read back.
pub struct Offscreen {
    pub gpu: Gpu,
    pub frame: FrameRenderer,
    target: Option<(wgpu::Texture, wgpu::Buffer, [u32; 2])>,
}

impl Offscreen {
    pub fn new(gpu: Gpu) -> Self {
        let frame = FrameRenderer::new(&gpu.device, OFFSCREEN_FORMAT, egui_wgpu::RendererOptions::PREDICTABLE);
        Self {
            gpu,
            frame,
            target: None,
        }
    }

    /// The largest side a frame may have on this adapter.
    pub fn max_side(&self) -> u32 {
        self.gpu.device.limits().max_texture_dimension_2d
    }

    /// The target texture and its readback buffer, made again only when the size changes.
    fn target(&mut self, size_px: [u32; 2]) -> (wgpu::Texture, wgpu::Buffer) {
        if let Some((t, b, s)) = &self.target
            && *s == size_px
        {
            return (t.clone(), b.clone());
        }
        let texture = self.gpu.device.create_texture(&wgpu::TextureDescriptor {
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
        });
        let buffer = readback_buffer(&self.gpu.device, size_px[0], size_px[1]);
        self.target = Some((texture.clone(), buffer.clone(), size_px));
        (texture, buffer)
    }

    /// Renders `output` and returns its RGBA8 pixels, rows packed.
    pub fn render(
        &mut self,
        ctx: &egui::Context,
        output: egui::FullOutput,
        size_px: [u32; 2],
    ) -> Result<Vec<u8>, GpuError> {
        let (texture, buffer) = self.target(size_px);
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let submission = self
            .frame
            .render(&self.gpu.device, &self.gpu.queue, &view, ctx, output, size_px);
        crate::gpu::wait(&self.gpu.device, submission)?;
        read_rgba_into(&self.gpu.device, &self.gpu.queue, &texture, &buffer)
    }
}
