//! The buffer structs of the f64 batch shader (`crate::shader`, `Precision::F64`): the
//! f32 structs' fields in f64, with the padding WGSL's layout puts after a `vec4<u32>`
//! that is followed by a `vec4<f64>` (32-byte aligned) or ends a struct.

use bytemuck::{Pod, Zeroable};

use super::MAX_GPU_PULSES;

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
