//! The batch's buffers in f64, and the float types of the shader. The f64 structs are
//! the f32 structs' fields in f64 (`crate::shader`, `Precision::F64`), with the padding
//! WGSL's layout puts after a `vec4<u32>` that is followed by a `vec4<f64>` (32-byte
//! aligned) or ends a struct.

use bytemuck::{Pod, Zeroable};

use super::MAX_GPU_PULSES;
use super::Precision;
use super::gpu::{CellGpu, RunGpu};
use super::real::PlantGpu;

/// The shader's `Cell` in f64 (the f32 twin: `gpu::CellGpu`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct CellGpu64 {
    pub(crate) theta: [f64; 4],
    pub(crate) theta5_g_b: [f64; 4],
    pub(crate) gains: [f64; 4],
    pub(crate) k: [f64; 4],
    pub(crate) bounds: [f64; 4],
    pub(crate) p: [[f64; 4]; 4],
    pub(crate) misc: [f64; 4],
    pub(crate) flags: [u32; 4],
    pub(crate) pad_flags: [u32; 4],
    pub(crate) judge: [f64; 4],
    pub(crate) pfl: [f64; 4],
    pub(crate) judge_flags: [u32; 4],
    pub(crate) pad_end: [u32; 4],
}

/// The shader's `Run` in f64 (the f32 twin: `gpu::RunGpu`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct RunGpu64 {
    pub(crate) x: [f64; 4],
    pub(crate) comp: [f64; 4],
    pub(crate) stats: [f64; 4],
    pub(crate) flags: [u32; 4],
    pub(crate) verdict: [u32; 4],
}

/// The shader's `Plant` in f64 (the f32 twin: `real::PlantGpu`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct PlantGpu64 {
    pub(crate) theta: [f64; 4],
    pub(crate) theta5_g_k: [f64; 4],
    pub(crate) friction: [f64; 4],
    pub(crate) mass: [f64; 4],
    pub(crate) sensor: [f64; 4],
    pub(crate) noise: [f64; 4],
    pub(crate) motor: [f64; 4],
    pub(crate) lost: [f64; 4],
    pub(crate) lost_p: [[f64; 4]; 4],
    pub(crate) flags: [u32; 4],
    pub(crate) pad_flags: [u32; 4],
    pub(crate) pulses: [[f64; 4]; MAX_GPU_PULSES],
}

/// The shader's buffers in one of its float types. The batch packs every cell in f64
/// ([`CellGpu64`], [`PlantGpu64`], [`RunGpu64`]) and hands the shader the structs of
/// its float type; f32 rounds each value once, as it is uploaded.
pub(crate) trait ShaderFloat {
    const PRECISION: Precision;
    type Cell: Pod;
    type Run: Pod;
    type Plant: Pod;
    /// Bytes of one `vec4<F>` of the shader's memory.
    const VEC4_BYTES: u64;
    fn cell(c: &CellGpu64) -> Self::Cell;
    fn run(r: &RunGpu64) -> Self::Run;
    fn plant(p: &PlantGpu64) -> Self::Plant;
    /// A run read back, in f64 (exact from f32).
    fn widen(r: &Self::Run) -> RunGpu64;
}

/// The f32 shader: every adapter.
pub(crate) struct InF32;

/// The f64 shader: adapters with `SHADER_F64`.
pub(crate) struct InF64;

fn narrow(v: [f64; 4]) -> [f32; 4] {
    v.map(|a| a as f32)
}

impl ShaderFloat for InF32 {
    const PRECISION: Precision = Precision::F32;
    type Cell = CellGpu;
    type Run = RunGpu;
    type Plant = PlantGpu;
    const VEC4_BYTES: u64 = 16;

    fn cell(c: &CellGpu64) -> CellGpu {
        CellGpu {
            theta: narrow(c.theta),
            theta5_g_b: narrow(c.theta5_g_b),
            gains: narrow(c.gains),
            k: narrow(c.k),
            bounds: narrow(c.bounds),
            p: c.p.map(narrow),
            misc: narrow(c.misc),
            flags: c.flags,
            judge: narrow(c.judge),
            pfl: narrow(c.pfl),
            judge_flags: c.judge_flags,
        }
    }

    fn run(r: &RunGpu64) -> RunGpu {
        RunGpu {
            x: narrow(r.x),
            comp: narrow(r.comp),
            stats: narrow(r.stats),
            flags: r.flags,
            verdict: r.verdict,
        }
    }

    fn plant(p: &PlantGpu64) -> PlantGpu {
        PlantGpu {
            theta: narrow(p.theta),
            theta5_g_k: narrow(p.theta5_g_k),
            friction: narrow(p.friction),
            mass: narrow(p.mass),
            sensor: narrow(p.sensor),
            noise: narrow(p.noise),
            motor: narrow(p.motor),
            lost: narrow(p.lost),
            lost_p: p.lost_p.map(narrow),
            flags: p.flags,
            pulses: p.pulses.map(narrow),
        }
    }

    fn widen(r: &RunGpu) -> RunGpu64 {
        let wide = |v: [f32; 4]| v.map(f64::from);
        RunGpu64 {
            x: wide(r.x),
            comp: wide(r.comp),
            stats: wide(r.stats),
            flags: r.flags,
            verdict: r.verdict,
        }
    }
}

impl ShaderFloat for InF64 {
    const PRECISION: Precision = Precision::F64;
    type Cell = CellGpu64;
    type Run = RunGpu64;
    type Plant = PlantGpu64;
    const VEC4_BYTES: u64 = 32;

    fn cell(c: &CellGpu64) -> CellGpu64 {
        *c
    }

    fn run(r: &RunGpu64) -> RunGpu64 {
        *r
    }

    fn plant(p: &PlantGpu64) -> PlantGpu64 {
        *p
    }

    fn widen(r: &RunGpu64) -> RunGpu64 {
        *r
    }
}

impl PlantGpu64 {
    /// The sensor delay, in control periods.
    pub(super) fn delay_periods(&self) -> u32 {
        self.flags[1]
    }
}
