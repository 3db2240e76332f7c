//! The Rust buffer structs against the shader's declarations: every field at the offset
//! and with the size that WGSL's layout rules give it (as naga lays the module out), so
//! a field added on one side only fails here, not as garbage on the GPU.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::mem::{offset_of, size_of};

use naga::proc::Layouter;
use naga::{Module, TypeInner};

use super::MAX_GPU_PULSES;
use super::gpu::{CellGpu, DispatchGpu, RunGpu};
use super::gpu64::{CellGpu64, PlantGpu64, RunGpu64};
use super::real::PlantGpu;
use super::shader::{self, Precision};

/// A field: its WGSL name (nested members as `outer.inner`), offset and size in bytes.
type Field = (String, usize, usize);

fn shader(precision: Precision) -> Module {
    match naga::front::wgsl::parse_str(&shader::source(precision)) {
        Ok(module) => module,
        Err(e) => panic!("shaders/batch.wgsl in {}: {e}", precision.name()),
    }
}

/// The struct `name`'s size and its leaf fields, nested structs flattened.
fn wgsl_layout(module: &Module, name: &str) -> (usize, Vec<Field>) {
    let mut layouter = Layouter::default();
    layouter.update(module.to_ctx()).expect("the shader's types lay out");
    let handle = module
        .types
        .iter()
        .find(|(_, ty)| ty.name.as_deref() == Some(name))
        .map(|(h, _)| h)
        .unwrap_or_else(|| panic!("no struct {name} in shaders/batch.wgsl"));
    fn flatten(
        module: &Module,
        layouter: &Layouter,
        ty: naga::Handle<naga::Type>,
        prefix: &str,
        base: usize,
        out: &mut Vec<Field>,
    ) {
        let TypeInner::Struct { members, .. } = &module.types[ty].inner else {
            panic!("{prefix} is not a struct");
        };
        for m in members {
            let name = format!("{prefix}{}", m.name.as_deref().unwrap_or("?"));
            let offset = base + m.offset as usize;
            if matches!(module.types[m.ty].inner, TypeInner::Struct { .. }) {
                flatten(module, layouter, m.ty, &format!("{name}."), offset, out);
            } else {
                out.push((name, offset, layouter[m.ty].size as usize));
            }
        }
    }
    let mut fields = Vec::new();
    flatten(module, &layouter, handle, "", 0, &mut fields);
    (layouter[handle].size as usize, fields)
}

fn vec4s(name: &str, offset: usize, count: usize) -> Vec<Field> {
    (0..count)
        .map(|i| (format!("{name}{i}"), offset + 16 * i, 16))
        .collect()
}

fn one(name: &str, offset: usize, size: usize) -> Vec<Field> {
    vec![(name.to_string(), offset, size)]
}

fn check(name: &str, rust_size: usize, rust: Vec<Vec<Field>>) {
    check_in(Precision::F32, name, rust_size, rust);
}

fn check_in(precision: Precision, name: &str, rust_size: usize, rust: Vec<Vec<Field>>) {
    let (size, wgsl) = wgsl_layout(&shader(precision), name);
    let rust: Vec<Field> = rust.into_iter().flatten().collect();
    assert_eq!(
        rust,
        wgsl,
        "{name} in {}: the Rust fields (left) against the shader's (right)",
        precision.name()
    );
    assert_eq!(
        rust_size,
        size,
        "{name} in {}: size in Rust against the shader",
        precision.name()
    );
}

#[test]
fn the_buffer_structs_have_the_shaders_layout() {
    check(
        "Dispatch",
        size_of::<DispatchGpu>(),
        vec![
            one("cell_count", offset_of!(DispatchGpu, cell_count), 4),
            one("step_begin", offset_of!(DispatchGpu, step_begin), 4),
            one("step_end", offset_of!(DispatchGpu, step_end), 4),
            one("memory_stride", offset_of!(DispatchGpu, memory_stride), 4),
        ],
    );
    check(
        "Cell",
        size_of::<CellGpu>(),
        vec![
            one("theta", offset_of!(CellGpu, theta), 16),
            one("theta5_g_b", offset_of!(CellGpu, theta5_g_b), 16),
            one("gains", offset_of!(CellGpu, gains), 16),
            one("k", offset_of!(CellGpu, k), 16),
            one("bounds", offset_of!(CellGpu, bounds), 16),
            vec4s("p", offset_of!(CellGpu, p), 4),
            one("misc", offset_of!(CellGpu, misc), 16),
            one("flags", offset_of!(CellGpu, flags), 16),
            one("judge", offset_of!(CellGpu, judge), 16),
            one("pfl", offset_of!(CellGpu, pfl), 16),
            one("judge_flags", offset_of!(CellGpu, judge_flags), 16),
        ],
    );
    check(
        "Run",
        size_of::<RunGpu>(),
        vec![
            one("x", offset_of!(RunGpu, x), 16),
            one("comp", offset_of!(RunGpu, comp), 16),
            one("stats", offset_of!(RunGpu, stats), 16),
            one("flags", offset_of!(RunGpu, flags), 16),
            one("verdict", offset_of!(RunGpu, verdict), 16),
        ],
    );
    check(
        "Plant",
        size_of::<PlantGpu>(),
        vec![
            one("head.theta", offset_of!(PlantGpu, theta), 16),
            one("head.theta5_g_k", offset_of!(PlantGpu, theta5_g_k), 16),
            one("head.friction", offset_of!(PlantGpu, friction), 16),
            one("head.mass", offset_of!(PlantGpu, mass), 16),
            one("head.sensor", offset_of!(PlantGpu, sensor), 16),
            one("head.noise", offset_of!(PlantGpu, noise), 16),
            one("head.motor", offset_of!(PlantGpu, motor), 16),
            one("head.lost", offset_of!(PlantGpu, lost), 16),
            vec4s("head.lost_p", offset_of!(PlantGpu, lost_p), 4),
            one("head.flags", offset_of!(PlantGpu, flags), 16),
            one("pulses", offset_of!(PlantGpu, pulses), 16 * MAX_GPU_PULSES),
        ],
    );
}

fn vec4s64(name: &str, offset: usize, count: usize) -> Vec<Field> {
    (0..count)
        .map(|i| (format!("{name}{i}"), offset + 32 * i, 32))
        .collect()
}

#[test]
fn the_f64_buffer_structs_have_the_f64_shaders_layout() {
    let f64s = Precision::F64;
    check_in(
        f64s,
        "Dispatch",
        size_of::<DispatchGpu>(),
        vec![
            one("cell_count", offset_of!(DispatchGpu, cell_count), 4),
            one("step_begin", offset_of!(DispatchGpu, step_begin), 4),
            one("step_end", offset_of!(DispatchGpu, step_end), 4),
            one("memory_stride", offset_of!(DispatchGpu, memory_stride), 4),
        ],
    );
    check_in(
        f64s,
        "Cell",
        size_of::<CellGpu64>(),
        vec![
            one("theta", offset_of!(CellGpu64, theta), 32),
            one("theta5_g_b", offset_of!(CellGpu64, theta5_g_b), 32),
            one("gains", offset_of!(CellGpu64, gains), 32),
            one("k", offset_of!(CellGpu64, k), 32),
            one("bounds", offset_of!(CellGpu64, bounds), 32),
            vec4s64("p", offset_of!(CellGpu64, p), 4),
            one("misc", offset_of!(CellGpu64, misc), 32),
            one("flags", offset_of!(CellGpu64, flags), 16),
            one("judge", offset_of!(CellGpu64, judge), 32),
            one("pfl", offset_of!(CellGpu64, pfl), 32),
            one("judge_flags", offset_of!(CellGpu64, judge_flags), 16),
        ],
    );
    check_in(
        f64s,
        "Run",
        size_of::<RunGpu64>(),
        vec![
            one("x", offset_of!(RunGpu64, x), 32),
            one("comp", offset_of!(RunGpu64, comp), 32),
            one("stats", offset_of!(RunGpu64, stats), 32),
            one("flags", offset_of!(RunGpu64, flags), 16),
            one("verdict", offset_of!(RunGpu64, verdict), 16),
        ],
    );
    check_in(
        f64s,
        "Plant",
        size_of::<PlantGpu64>(),
        vec![
            one("head.theta", offset_of!(PlantGpu64, theta), 32),
            one("head.theta5_g_k", offset_of!(PlantGpu64, theta5_g_k), 32),
            one("head.friction", offset_of!(PlantGpu64, friction), 32),
            one("head.mass", offset_of!(PlantGpu64, mass), 32),
            one("head.sensor", offset_of!(PlantGpu64, sensor), 32),
            one("head.noise", offset_of!(PlantGpu64, noise), 32),
            one("head.motor", offset_of!(PlantGpu64, motor), 32),
            one("head.lost", offset_of!(PlantGpu64, lost), 32),
            vec4s64("head.lost_p", offset_of!(PlantGpu64, lost_p), 4),
            one("head.flags", offset_of!(PlantGpu64, flags), 16),
            one("pulses", offset_of!(PlantGpu64, pulses), 32 * MAX_GPU_PULSES),
        ],
    );
}
