//! The arm view: our own wgpu pipeline (`shaders/arm.wgsl`), drawn inside the egui
//! layout through egui-wgpu's paint callback. Long-lived GPU objects live once in the
//! renderer's `callback_resources`; each frame only the list of shapes travels.

use bytemuck::{Pod, Zeroable};
use glam::Vec2;

/// One shape of the arm view, as the shader reads it (see `shaders/arm.wgsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ShapeInstance {
    pub kind: u32,
    pub a: [f32; 2],
    pub b: [f32; 2],
    pub r: f32,
    pub p: [f32; 4],
    pub color: [f32; 4],
}

const CAPSULE: u32 = 0;
const ARC: u32 = 1;
const ROUNDED_BOX: u32 = 2;

impl ShapeInstance {
    pub(crate) fn capsule(a: Vec2, b: Vec2, r: f32, color: [f32; 4]) -> Self {
        Self {
            kind: CAPSULE,
            a: a.into(),
            b: b.into(),
            r,
            p: [0.0; 4],
            color,
        }
    }

    pub(crate) fn disc(c: Vec2, r: f32, color: [f32; 4]) -> Self {
        Self::capsule(c, c, r, color)
    }

    /// An arc about `c`, `start` and `sweep` in radians, counter-clockwise on screen.
    pub(crate) fn arc(c: Vec2, radius: f32, thickness: f32, start: f32, sweep: f32, color: [f32; 4]) -> Self {
        Self {
            kind: ARC,
            a: c.into(),
            b: [0.0; 2],
            r: radius,
            p: [thickness, start, sweep, 0.0],
            color,
        }
    }

    pub(crate) fn rounded_box(c: Vec2, half: Vec2, corner: f32, color: [f32; 4]) -> Self {
        Self {
            kind: ROUNDED_BOX,
            a: c.into(),
            b: half.into(),
            r: corner,
            p: [0.0; 4],
            color,
        }
    }
}

/// Where the arm goes in a view of `size` points: the shoulder at the centre, and
/// both links together reaching 42% of the smaller side, whatever their lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmLayout {
    pub size: Vec2,
    pub shoulder: Vec2,
    /// Points per metre.
    pub scale: f32,
}

impl ArmLayout {
    pub fn new(size: Vec2, lengths: [f64; 2]) -> Self {
        let reach = (lengths[0] + lengths[1]).max(1e-6) as f32;
        Self {
            size,
            shoulder: size * 0.5,
            scale: 0.42 * size.x.min(size.y) / reach,
        }
    }

    /// A point of the arm's plane (metres, y up) in view points (y down).
    pub fn to_view(&self, x: f64, y: f64) -> Vec2 {
        self.shoulder + Vec2::new(x as f32, -(y as f32)) * self.scale
    }

    /// The elbow and the tip for angles `q1`, `q2` (forward kinematics).
    pub fn joints(&self, lengths: [f64; 2], q1: f64, q2: f64) -> (Vec2, Vec2) {
        let ([ex, ey], [tx, ty]) = pendubot_core::model::joints(lengths, q1, q2);
        (self.to_view(ex, ey), self.to_view(tx, ty))
    }

    /// Link thickness and joint radius, in points.
    pub fn link_radius(&self) -> f32 {
        (0.012 * self.size.x.min(self.size.y)).max(2.5)
    }
}

/// Colours of the arm view, sRGB with straight alpha.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPalette {
    pub link1: [f32; 4],
    pub link2: [f32; 4],
    pub joint: [f32; 4],
    pub base: [f32; 4],
    pub motor: [f32; 4],
    pub ghost: [f32; 4],
    pub trail: [f32; 4],
    pub torque_positive: [f32; 4],
    pub torque_negative: [f32; 4],
    /// The compared run's arm (`--compare`), drawn over the first.
    pub compare: [f32; 4],
}

/// The compared run's colour in the plots (sRGB): the arm view's `compare`, opaque.
pub const COMPARE_RGB: [u8; 3] = [40, 200, 190];

impl ArmPalette {
    pub fn new(dark: bool) -> Self {
        if dark {
            Self {
                link1: [0.36, 0.62, 0.96, 1.0],
                link2: [0.98, 0.70, 0.25, 1.0],
                joint: [0.93, 0.93, 0.95, 1.0],
                base: [0.42, 0.44, 0.50, 1.0],
                motor: [0.28, 0.30, 0.36, 1.0],
                ghost: [0.85, 0.85, 0.90, 0.16],
                trail: [0.98, 0.70, 0.25, 0.75],
                torque_positive: [0.95, 0.33, 0.30, 0.95],
                torque_negative: [0.30, 0.78, 0.95, 0.95],
                compare: compare_colour(0.8),
            }
        } else {
            Self {
                link1: [0.12, 0.38, 0.80, 1.0],
                link2: [0.88, 0.46, 0.05, 1.0],
                joint: [0.15, 0.15, 0.18, 1.0],
                base: [0.50, 0.52, 0.58, 1.0],
                motor: [0.32, 0.34, 0.40, 1.0],
                ghost: [0.10, 0.10, 0.20, 0.14],
                trail: [0.88, 0.46, 0.05, 0.7],
                torque_positive: [0.85, 0.15, 0.12, 0.95],
                torque_negative: [0.05, 0.50, 0.80, 0.95],
                compare: compare_colour(0.8),
            }
        }
    }
}

fn compare_colour(alpha: f32) -> [f32; 4] {
    let [r, g, b] = COMPARE_RGB.map(|c| f32::from(c) / 255.0);
    [r, g, b, alpha]
}

/// Everything the arm view shows: a plain description, no GPU.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmScene {
    pub lengths: [f64; 2],
    pub q1: f64,
    pub q2: f64,
    pub tau: f64,
    /// The torque that fills the arc to its longest (N m).
    pub tau_full_scale: f64,
    /// Link 2's tip in the arm's plane (metres), oldest first.
    pub trail: Vec<[f64; 2]>,
    pub palette: ArmPalette,
    pub show_ghost: bool,
    /// The compared run's (q1, q2), drawn over this arm in its own colour.
    pub compare: Option<[f64; 2]>,
    /// Arms drawn translucent over this one (a trajectory law's reference, a robot's
    /// record), each at its own angles in its own colour.
    pub ghosts: Vec<GhostArm>,
}

/// An arm drawn translucent at given angles beside the simulated one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GhostArm {
    /// (q1, q2), rad: link 1 from the horizontal, link 2 relative to link 1.
    pub q: [f64; 2],
    /// Its colour, the alpha its translucency.
    pub colour: [f32; 4],
}

fn with_alpha(c: [f32; 4], a: f32) -> [f32; 4] {
    [c[0], c[1], c[2], c[3] * a]
}

impl ArmScene {
    /// The shapes, back to front, for a view of `size` points.
    pub fn shapes(&self, size: Vec2) -> Vec<ShapeInstance> {
        let layout = ArmLayout::new(size, self.lengths);
        let r = layout.link_radius();
        let pal = &self.palette;
        let mut out = Vec::with_capacity(self.trail.len() + 16);
        let o = layout.shoulder;
        // Base: a stand under the shoulder.
        let stand_h = 0.18 * size.y.min(size.x);
        out.push(ShapeInstance::capsule(
            o,
            o + Vec2::new(0.0, stand_h),
            0.6 * r,
            pal.base,
        ));
        out.push(ShapeInstance::rounded_box(
            o + Vec2::new(0.0, stand_h),
            Vec2::new(4.0 * r, 1.0 * r),
            0.6 * r,
            pal.base,
        ));
        if self.show_ghost {
            let (e, t) = layout.joints(self.lengths, std::f64::consts::FRAC_PI_2, 0.0);
            out.push(ShapeInstance::capsule(o, e, r, pal.ghost));
            out.push(ShapeInstance::capsule(e, t, 0.8 * r, pal.ghost));
        }
        // The fading trail of link 2's tip.
        let n = self.trail.len();
        for (i, w) in self.trail.windows(2).enumerate() {
            let age = 1.0 - (i as f32 + 1.0) / n.max(1) as f32;
            let a = layout.to_view(w[0][0], w[0][1]);
            let b = layout.to_view(w[1][0], w[1][1]);
            let fade = (1.0 - age).powf(1.5);
            out.push(ShapeInstance::capsule(a, b, 0.28 * r, with_alpha(pal.trail, fade)));
        }
        // The motor at the shoulder, and the torque as an arc whose length and colour
        // follow tau (counter-clockwise for positive tau, which drives q1 up).
        out.push(ShapeInstance::rounded_box(o, Vec2::splat(2.0 * r), 0.7 * r, pal.motor));
        let frac = (self.tau / self.tau_full_scale.max(1e-9)).clamp(-1.0, 1.0) as f32;
        if frac.abs() > 1e-3 {
            let color = if frac > 0.0 {
                pal.torque_positive
            } else {
                pal.torque_negative
            };
            let strength = 0.35 + 0.65 * frac.abs();
            out.push(ShapeInstance::arc(
                o,
                4.2 * r,
                1.1 * r,
                self.q1 as f32,
                frac * 1.75 * std::f32::consts::PI,
                with_alpha(color, strength),
            ));
        }
        let (e, t) = layout.joints(self.lengths, self.q1, self.q2);
        out.push(ShapeInstance::capsule(o, e, r, pal.link1));
        out.push(ShapeInstance::capsule(e, t, 0.8 * r, pal.link2));
        out.push(ShapeInstance::disc(o, 0.75 * r, pal.joint));
        out.push(ShapeInstance::disc(e, 0.65 * r, pal.joint));
        out.push(ShapeInstance::disc(t, 0.45 * r, pal.link2));
        if let Some([q1, q2]) = self.compare {
            // Thinner than the first arm, so that where both lie, both show.
            let (e, t) = layout.joints(self.lengths, q1, q2);
            out.push(ShapeInstance::capsule(o, e, 0.55 * r, pal.compare));
            out.push(ShapeInstance::capsule(e, t, 0.45 * r, pal.compare));
            out.push(ShapeInstance::disc(e, 0.5 * r, pal.compare));
            out.push(ShapeInstance::disc(t, 0.4 * r, pal.compare));
        }
        for ghost in &self.ghosts {
            // As wide as the simulated arm but translucent: where the two agree the
            // ghost only tints it, where they part both show whole.
            let (e, t) = layout.joints(self.lengths, ghost.q[0], ghost.q[1]);
            out.push(ShapeInstance::capsule(o, e, 0.9 * r, ghost.colour));
            out.push(ShapeInstance::capsule(e, t, 0.7 * r, ghost.colour));
            out.push(ShapeInstance::disc(t, 0.45 * r, ghost.colour));
        }
        out
    }
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Globals {
    size_points: [f32; 2],
    ppp: f32,
    _pad: f32,
}

/// The arm pipeline and its buffers, made once per target format.
pub struct ArmResources {
    pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    instances: wgpu::Buffer,
    capacity: usize,
    count: u32,
}

const ATTRIBUTES: [wgpu::VertexAttribute; 6] = wgpu::vertex_attr_array![
    0 => Uint32, 1 => Float32x2, 2 => Float32x2, 3 => Float32, 4 => Float32x4, 5 => Float32x4
];

fn instance_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("arm shapes"),
        size: (capacity * std::mem::size_of::<ShapeInstance>()) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

impl ArmResources {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat, samples: u32) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("arm.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../shaders/arm.wgsl").into()),
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("arm globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("arm"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("arm"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("arm"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("arm"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<ShapeInstance>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &ATTRIBUTES,
                })],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState {
                count: samples.max(1),
                ..Default::default()
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: Some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let capacity = 1024;
        Self {
            pipeline,
            globals,
            bind_group,
            instances: instance_buffer(device, capacity),
            capacity,
            count: 0,
        }
    }
}

/// The per-frame part: the shapes, in points relative to the callback's rect.
pub struct ArmCallback {
    pub shapes: Vec<ShapeInstance>,
    pub size_points: Vec2,
}

impl egui_wgpu::CallbackTrait for ArmCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        screen: &egui_wgpu::ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        // Without our resources (a renderer we did not set up) the view stays empty.
        let Some(res) = resources.get_mut::<ArmResources>() else {
            return Vec::new();
        };
        if self.shapes.len() > res.capacity {
            res.capacity = self.shapes.len().next_power_of_two();
            res.instances = instance_buffer(device, res.capacity);
        }
        let globals = Globals {
            size_points: self.size_points.into(),
            ppp: screen.pixels_per_point,
            _pad: 0.0,
        };
        queue.write_buffer(&res.globals, 0, bytemuck::bytes_of(&globals));
        queue.write_buffer(&res.instances, 0, bytemuck::cast_slice(&self.shapes));
        res.count = self.shapes.len() as u32;
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(res) = resources.get::<ArmResources>() else {
            return;
        };
        pass.set_pipeline(&res.pipeline);
        pass.set_bind_group(0, &res.bind_group, &[]);
        pass.set_vertex_buffer(0, res.instances.slice(..));
        pass.draw(0..6, 0..res.count);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(ghosts: Vec<GhostArm>) -> ArmScene {
        ArmScene {
            lengths: [0.3, 0.2],
            q1: 0.3,
            q2: -0.2,
            tau: 1.0,
            tau_full_scale: 5.0,
            trail: Vec::new(),
            palette: ArmPalette::new(false),
            show_ghost: true,
            compare: None,
            ghosts,
        }
    }

    #[test]
    fn a_ghost_arm_is_drawn_over_the_arm_at_its_own_angles_and_nothing_else_moves() {
        let size = Vec2::new(400.0, 300.0);
        let plain = scene(Vec::new()).shapes(size);
        let colour = [0.9, 0.1, 0.6, 0.45];
        let q = [std::f64::consts::FRAC_PI_2, 0.4];
        let with = scene(vec![GhostArm { q, colour }]);
        let shapes = with.shapes(size);
        // The arm's own shapes are the same, bit for bit, with three more on top.
        assert_eq!(shapes[..plain.len()], plain[..]);
        assert_eq!(shapes.len(), plain.len() + 3);
        let layout = ArmLayout::new(size, with.lengths);
        let (elbow, tip) = layout.joints(with.lengths, q[0], q[1]);
        let added = &shapes[plain.len()..];
        assert!(added.iter().all(|s| s.color == colour));
        assert_eq!(added[0].b, <[f32; 2]>::from(elbow));
        assert_eq!(added[1].b, <[f32; 2]>::from(tip));
    }
}
