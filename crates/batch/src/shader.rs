//! The batch shader's source in either float type. `shaders/batch.wgsl` is written over
//! `alias F = f32;`; the f32 module is it with `F` spelled `f32`, builtins and all. The
//! f64 module is made from it here: `F` becomes f64, the constants get their f64 values, and the
//! elementary functions Vulkan lacks in double precision (sin, cos, atan, exp, log)
//! become WGSL functions with the same fdlibm kernels as the CPU's
//! (`pendubot_core::math`), their coefficients written in from that one place.

use pendubot_core::math as m;

/// The float type the GPU batch computes in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Single precision, on every adapter.
    #[default]
    F32,
    /// Double precision, where the adapter has `SHADER_F64`.
    F64,
}

impl Precision {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// The shader as written: the f32 module.
pub const TEMPLATE: &str = include_str!("../../../shaders/batch.wgsl");

/// The batch shader's WGSL for `precision`.
pub fn source(precision: Precision) -> String {
    match precision {
        // The type named outright, no alias: the very module the f32 batch has always
        // compiled (naga keeps an alias as a type of its own).
        Precision::F32 => replace_word(&TEMPLATE.replace("alias F = f32;\n\n", ""), "F", "f32"),
        Precision::F64 => f64_source(),
    }
}

/// A WGSL literal that converts to exactly `v` as an f64 (Rust's shortest round trip).
fn lit(v: f64) -> String {
    format!("{v:e}")
}

/// Every whole-word `from` in `src` (not part of a longer identifier) becomes `to`.
fn replace_word(src: &str, from: &str, to: &str) -> String {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let mut out = String::with_capacity(src.len());
    let mut rest = src;
    while let Some(at) = rest.find(from) {
        let before = rest[..at].chars().next_back();
        let after = rest[at + from.len()..].chars().next();
        out.push_str(&rest[..at]);
        if before.is_some_and(ident) || after.is_some_and(ident) {
            out.push_str(from);
        } else {
            out.push_str(to);
        }
        rest = &rest[at + from.len()..];
    }
    out.push_str(rest);
    out
}

fn f64_source() -> String {
    use std::f64::consts::{FRAC_PI_2, PI, TAU};
    let mut s = TEMPLATE
        .replace("alias F = f32;", "alias F = f64;")
        .replace(
            "const PI: F = 3.14159265358979;",
            &format!("const PI: F = {};", lit(PI)),
        )
        .replace(
            "const TAU: F = 6.28318530717959;",
            &format!("const TAU: F = {};", lit(TAU)),
        )
        .replace(
            "const HALF_PI: F = 1.57079632679490;",
            &format!("const HALF_PI: F = {};", lit(FRAC_PI_2)),
        )
        // No f64 bitcast in WGSL: NaN fails every comparison, infinity the bound.
        .replace(
            "return (bitcast<u32>(v) & 0x7f800000u) == 0x7f800000u;",
            &format!("return !(abs(v) <= {});", lit(f64::MAX)),
        );
    for (builtin, ours) in [
        ("sin", "fd_sin"),
        ("cos", "fd_cos"),
        ("atan", "fd_atan"),
        ("exp", "fd_exp"),
        ("log", "fd_log"),
    ] {
        s = replace_word(&s, builtin, ours);
    }
    s.push_str(&f64_math());
    s
}

/// fdlibm's sin, cos, atan, exp and log in WGSL f64, operation for operation as
/// `pendubot_core::math` (its `mul_add` as `fma`), for `|x| <= 2^30` in sin and cos.
fn f64_math() -> String {
    let mut consts = String::new();
    let mut push = |name: &str, v: f64| consts.push_str(&format!("const {name}: f64 = {};\n", lit(v)));
    push("FD_TWO_OVER_PI", m::TWO_OVER_PI);
    push("FD_PIO2_1", m::PIO2_1);
    push("FD_PIO2_2", m::PIO2_2);
    push("FD_PIO2_3", m::PIO2_3);
    for (i, v) in [m::S1, m::S2, m::S3, m::S4, m::S5, m::S6].into_iter().enumerate() {
        push(&format!("FD_S{}", i + 1), v);
    }
    for (i, v) in [m::C1, m::C2, m::C3, m::C4, m::C5, m::C6].into_iter().enumerate() {
        push(&format!("FD_C{}", i + 1), v);
    }
    for (i, v) in m::ATAN_HI.into_iter().enumerate() {
        push(&format!("FD_ATAN_HI{i}"), v);
    }
    for (i, v) in m::ATAN_LO.into_iter().enumerate() {
        push(&format!("FD_ATAN_LO{i}"), v);
    }
    for (i, v) in m::AT.into_iter().enumerate() {
        push(&format!("FD_AT{i}"), v);
    }
    push("FD_LN2_HI", m::LN2_HI);
    push("FD_LN2_LO", m::LN2_LO);
    push("FD_INV_LN2", m::INV_LN2);
    for (i, v) in [m::P1, m::P2, m::P3, m::P4, m::P5].into_iter().enumerate() {
        push(&format!("FD_P{}", i + 1), v);
    }
    for (i, v) in [m::LG1, m::LG2, m::LG3, m::LG4, m::LG5, m::LG6, m::LG7]
        .into_iter()
        .enumerate()
    {
        push(&format!("FD_LG{}", i + 1), v);
    }
    push("FD_LN_SPLIT", m::LN_SPLIT);
    format!("\n// ---- fdlibm in f64 (src/math.rs of the core, the same kernels) ----\n\n{consts}{FD_FUNCTIONS}")
}

const FD_FUNCTIONS: &str = r#"
fn fd_kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let v = z * x;
    let r = fma(z * w, fma(z, FD_S6, FD_S5), fma(z, fma(z, FD_S4, FD_S3), FD_S2));
    let inner = fma(-v, r, 0.5 * y);
    return x - fma(-v, FD_S1, fma(z, inner, -y));
}

fn fd_kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = fma(w * w, fma(z, fma(z, FD_C6, FD_C5), FD_C4), z * fma(z, fma(z, FD_C3, FD_C2), FD_C1));
    let one = f64(1.0);
    let hz = 0.5 * z;
    let v = one - hz;
    return v + (((one - v) - hz) + fma(z, r, -(x * y)));
}

// (sin x, cos x): Cody-Waite reduction by pi/2 in double-double, the quadrant n mod 4.
fn fd_sin_cos(x: f64) -> vec2<f64> {
    let ax = abs(x);
    let n = round(ax * FD_TWO_OVER_PI);
    let r1 = fma(-n, FD_PIO2_1, ax);
    let p = n * FD_PIO2_2;
    let p_err = fma(n, FD_PIO2_2, -p);
    let rh = r1 - p;
    let bb = rh - r1;
    let sum_err = (r1 - (rh - bb)) + (-p - bb);
    let rl = fma(-n, FD_PIO2_3, sum_err - p_err);
    let y0 = rh + rl;
    let y1 = (rh - y0) + rl;
    let s = fd_kernel_sin(y0, y1);
    let c = fd_kernel_cos(y0, y1);
    let q = n - 4.0 * floor(n * 0.25);
    let swap = q == 1.0 || q == 3.0;
    var sn = select(s, c, swap);
    var cs = select(c, s, swap);
    sn = select(sn, -sn, q >= 2.0);
    cs = select(cs, -cs, q == 1.0 || q == 2.0);
    sn = select(sn, -sn, x < 0.0);
    return vec2<f64>(sn, cs);
}

fn fd_sin(x: f64) -> f64 {
    return fd_sin_cos(x).x;
}

fn fd_cos(x: f64) -> f64 {
    return fd_sin_cos(x).y;
}

fn fd_atan(x: f64) -> f64 {
    let ax = abs(x);
    let one = f64(1.0);
    let c0 = ax >= 0.4375;
    let c1 = ax >= 0.6875;
    let c2 = ax >= 1.1875;
    let c3 = ax >= 2.4375;
    var num = select(ax, 2.0 * ax - one, c0);
    num = select(num, ax - one, c1);
    num = select(num, ax - 1.5, c2);
    num = select(num, -one, c3);
    var den = select(one, 2.0 + ax, c0);
    den = select(den, ax + one, c1);
    den = select(den, one + 1.5 * ax, c2);
    den = select(den, ax, c3);
    let t = num / den;
    var hi = select(f64(0.0), FD_ATAN_HI0, c0);
    hi = select(hi, FD_ATAN_HI1, c1);
    hi = select(hi, FD_ATAN_HI2, c2);
    hi = select(hi, FD_ATAN_HI3, c3);
    var lo = select(f64(0.0), FD_ATAN_LO0, c0);
    lo = select(lo, FD_ATAN_LO1, c1);
    lo = select(lo, FD_ATAN_LO2, c2);
    lo = select(lo, FD_ATAN_LO3, c3);
    let z = t * t;
    let w = z * z;
    let s1 = z * fma(w, fma(w, fma(w, fma(w, fma(w, FD_AT10, FD_AT8), FD_AT6), FD_AT4), FD_AT2), FD_AT0);
    let s2 = w * fma(w, fma(w, fma(w, fma(w, FD_AT9, FD_AT7), FD_AT5), FD_AT3), FD_AT1);
    let r = hi - (fma(t, s1 + s2, -lo) - t);
    return select(r, -r, x < 0.0);
}

fn fd_exp(x: f64) -> f64 {
    let xc = min(max(x, -746.0), 710.0);
    let k = round(xc * FD_INV_LN2);
    let hi = fma(-k, FD_LN2_HI, xc);
    let lo = k * FD_LN2_LO;
    let r = hi - lo;
    let t = r * r;
    let poly = fma(t, fma(t, fma(t, fma(t, FD_P5, FD_P4), FD_P3), FD_P2), FD_P1);
    let c = fma(-t, poly, r);
    let y = 1.0 + (((r * c) / (2.0 - c) - lo) + hi);
    let k1 = floor(k * 0.5);
    let k2 = k - k1;
    var e = ldexp(ldexp(y, i32(k1)), i32(k2));
    e = select(e, f64(0.0), x < -745.1332191019411);
    return e;
}

// For positive normal x within f32's range (the batch takes it of numbers in (0, 1)).
fn fd_log(x: f64) -> f64 {
    // x = mant 2^e, 1 <= mant < 2: the exponent guessed in f32, then put right
    // (ldexp and the halving and doubling are exact).
    let e0 = floor(log2(f32(x)));
    var e = f64(e0);
    var mant = ldexp(x, -i32(e0));
    if mant >= 2.0 {
        mant = mant * 0.5;
        e = e + 1.0;
    }
    if mant < 1.0 {
        mant = mant * 2.0;
        e = e - 1.0;
    }
    let upper = mant >= FD_LN_SPLIT;
    mant = select(mant, mant * 0.5, upper);
    let k = select(e, e + 1.0, upper);
    let f = mant - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * fma(w, fma(w, FD_LG6, FD_LG4), FD_LG2);
    let t2 = z * fma(w, fma(w, fma(w, FD_LG7, FD_LG5), FD_LG3), FD_LG1);
    let big_r = t2 + t1;
    return ((fma(s, hfsq + big_r, k * FD_LN2_LO) - hfsq) + f) + k * FD_LN2_HI;
}
"#;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

    use super::*;
    use naga::valid::{Capabilities, ValidationFlags, Validator};

    fn validate(src: &str, caps: Capabilities) -> Result<(), String> {
        let module = naga::front::wgsl::parse_str(src).map_err(|e| e.emit_to_string(src))?;
        Validator::new(ValidationFlags::all(), caps)
            .validate(&module)
            .map(|_| ())
            .map_err(|e| format!("{e:?}"))
    }

    #[test]
    fn the_f32_module_names_f32_outright() {
        let src = source(Precision::F32);
        assert!(!src.contains("alias F"));
        assert!(src.contains("fn wrap(a: f32) -> f32 {"));
        assert!(src.contains("t.s1 = sin(x.x); t.c1 = cos(x.x);"));
        validate(&src, Capabilities::empty()).unwrap();
    }

    #[test]
    fn the_f64_module_parses_and_validates_with_float64() {
        let src = source(Precision::F64);
        if let Err(e) = validate(&src, Capabilities::FLOAT64) {
            panic!("the f64 shader: {e}");
        }
        // Without the capability the validator refuses it: it really is in f64.
        assert!(validate(&src, Capabilities::empty()).is_err());
        // No f32 and no builtin elementary function is left in it.
        assert!(src.contains("alias F = f64;"));
        let physics = src.split("// ---- fdlibm in f64").next().unwrap();
        for f32_use in ["<f32>", ": f32", "-> f32", "f32("] {
            assert!(!physics.contains(f32_use), "{f32_use} is left in the f64 shader");
        }
        for builtin in ["sin(", "cos(", "atan(", "exp(", "log("] {
            let bare = physics.match_indices(builtin).any(|(at, _)| {
                physics[..at]
                    .chars()
                    .next_back()
                    .is_none_or(|c| !(c.is_ascii_alphanumeric() || c == '_'))
            });
            assert!(!bare, "the builtin {builtin} is left in the f64 shader");
        }
    }

    #[test]
    fn the_f64_module_carries_the_cores_coefficients() {
        let src = source(Precision::F64);
        for (name, v) in [
            ("FD_S1", m::S1),
            ("FD_AT10", m::AT[10]),
            ("FD_LG7", m::LG7),
            ("FD_P5", m::P5),
        ] {
            let line = format!("const {name}: f64 = {};", lit(v));
            assert!(src.contains(&line), "{line} not in the f64 shader");
            // The literal reads back as exactly the core's constant.
            assert_eq!(lit(v).parse::<f64>().unwrap().to_bits(), v.to_bits());
        }
    }

    #[test]
    fn whole_words_only_are_replaced() {
        assert_eq!(
            replace_word("sin(a) + asin(b) + sin_x", "sin", "fd_sin"),
            "fd_sin(a) + asin(b) + sin_x"
        );
    }
}

#[cfg(all(test, feature = "gpu"))]
mod on_the_adapter {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

    use super::{Precision, source};

    /// The software adapter the tests run on (lavapipe) has SHADER_F64, and its driver
    /// compiles both entry points of the f64 module.
    #[test]
    fn the_software_adapter_compiles_the_f64_module() {
        let gpu = pendubot_gpu::headless(None)
            .unwrap_or_else(|e| panic!("the GPU tests need a software adapter (lavapipe or llvmpipe): {e}"));
        let info = gpu.adapter.get_info();
        assert_eq!(
            info.device_type,
            wgpu::DeviceType::Cpu,
            "{}",
            pendubot_gpu::describe(&info)
        );
        assert!(
            gpu.adapter.features().contains(wgpu::Features::SHADER_F64),
            "{} lacks SHADER_F64",
            pendubot_gpu::describe(&info)
        );
        let (device, _queue) = pollster::block_on(gpu.adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("f64"),
            required_features: wgpu::Features::SHADER_F64,
            required_limits: gpu.adapter.limits(),
            ..Default::default()
        }))
        .unwrap();
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("batch f64"),
            source: wgpu::ShaderSource::Wgsl(source(Precision::F64).into()),
        });
        for entry_point in ["main", "noise"] {
            let _pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry_point),
                layout: None,
                module: &module,
                entry_point: Some(entry_point),
                compilation_options: Default::default(),
                cache: None,
            });
        }
        if let Some(e) = pollster::block_on(scope.pop()) {
            panic!("the f64 module on {}: {e}", pendubot_gpu::describe(&info));
        }
    }
}
