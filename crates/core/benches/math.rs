//! The portable math over four and eight lanes (plain arrays, the tests' lane type) in
//! AVX2+FMA code (and eight in AVX-512 code), and the sensor noise's draws, against the
//! C library's functions one element at a time: `cargo bench -p pendubot-core --bench
//! math`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    reason = "benchmarks fail loudly"
)]
#![cfg_attr(not(target_arch = "x86_64"), allow(unused, reason = "the wide kernels are x86-64's"))]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
#[path = "../tests/arrays/mod.rs"]
mod arrays;

use arrays::{F64x4, F64x8};
use pendubot_core::lane::Lane;
use pendubot_core::math;
use pendubot_core::sim::{self, Channel};
use std::hint::black_box;

const COUNT: usize = 4096;

/// Angles as the simulator meets them: a few turns either way.
fn arguments() -> Vec<f64> {
    (0..COUNT)
        .map(|i| ((i as f64 * 0.618_033_988_749_895) % 1.0 - 0.5) * 40.0)
        .collect()
}

macro_rules! wide_kernel {
    ($name:ident, $lane:ty, $body:expr) => {
        wide_kernel!($name, "avx2,fma", $lane, $body);
    };
    // Eight lanes in code compiled for AVX-512, as the batch's AVX-512 lanes are.
    (avx512 $name:ident, $body:expr) => {
        wide_kernel!($name, "avx2,fma,avx512f,avx512dq,avx512vl", F64x8, $body);
    };
    ($name:ident, $features:literal, $lane:ty, $body:expr) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $name(xs: &[f64], out: &mut [f64]) {
            const W: usize = <$lane as Lane>::WIDTH;
            for (x, o) in xs.chunks_exact(W).zip(out.chunks_exact_mut(W)) {
                let v = <$lane>::from_fn(|i| x[i]);
                let r: $lane = $body(v);
                for i in 0..W {
                    o[i] = r.lane(i);
                }
            }
        }
    };
}

#[inline(always)]
fn sum_sin_cos<L: Lane>(x: L) -> L {
    let (s, c) = math::sin_cos(x);
    s + c
}

/// The noise's work at one control instant: a sensor's four normal numbers (the hash,
/// two Box-Muller pairs) per lane, the instant made of the argument's bits, summed.
#[inline(always)]
fn sensor_noise<L: Lane>(x: L) -> L {
    let [a, b, c, d] = sim::gaussians_in::<L>(|i| (7, x.lane(i).to_bits()), Channel::Sensor);
    (a + b) + (c + d)
}

wide_kernel!(sin_cos_x1, f64, sum_sin_cos::<f64>);
wide_kernel!(sensor_noise_x4, F64x4, sensor_noise::<F64x4>);
wide_kernel!(avx512 sensor_noise_x8_512, sensor_noise::<F64x8>);
wide_kernel!(atan_x1, f64, math::atan::<f64>);
wide_kernel!(sin_cos_x4, F64x4, sum_sin_cos::<F64x4>);
wide_kernel!(sin_cos_x8, F64x8, sum_sin_cos::<F64x8>);
wide_kernel!(atan_x4, F64x4, math::atan::<F64x4>);
wide_kernel!(atan_x8, F64x8, math::atan::<F64x8>);
wide_kernel!(exp_x4, F64x4, |x: F64x4| math::exp(x * F64x4::splat(0.1)));
wide_kernel!(ln_x4, F64x4, |x: F64x4| math::ln(x.abs()));
wide_kernel!(ln_x8, F64x8, |x: F64x8| math::ln(x.abs()));
wide_kernel!(avx512 sin_cos_x8_512, sum_sin_cos::<F64x8>);
wide_kernel!(avx512 atan_x8_512, math::atan::<F64x8>);
wide_kernel!(avx512 ln_x8_512, |x: F64x8| math::ln(x.abs()));

fn scalar(xs: &[f64], out: &mut [f64], f: impl Fn(f64) -> f64) {
    for (x, o) in xs.iter().zip(out.iter_mut()) {
        *o = f(*x);
    }
}

fn bench(c: &mut Criterion) {
    let xs = arguments();
    let mut out = vec![0.0; COUNT];
    #[cfg(target_arch = "x86_64")]
    let avx2 = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
    let mut group = c.benchmark_group("math");
    group.throughput(Throughput::Elements(COUNT as u64));
    type Kernel = fn(&[f64], &mut [f64]);
    type Scalar = fn(f64) -> f64;
    let scalars: [(&str, Scalar); 8] = [
        ("sin_cos, std f64::sin_cos", |x| {
            let (s, c) = x.sin_cos();
            s + c
        }),
        ("sin_cos, math::<f64>", sum_sin_cos::<f64>),
        ("atan, std f64::atan", f64::atan),
        ("atan, math::<f64>", math::atan::<f64>),
        ("exp, std f64::exp", |x| (x * 0.1).exp()),
        ("exp, math::<f64>", |x| math::exp(x * 0.1)),
        ("ln, std f64::ln", |x| x.abs().ln()),
        ("ln, math::<f64>", |x| math::ln(x.abs())),
    ];
    for (name, f) in scalars {
        group.bench_function(name, |b| b.iter(|| scalar(black_box(&xs), &mut out, f)));
    }
    let mut wide: Vec<(&str, Kernel)> = Vec::new();
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        wide.extend([
            ("sensor noise, sim::gaussians_in::<F64x4> avx2+fma", |x, o| unsafe {
                sensor_noise_x4(x, o)
            }),
            ("sin_cos, math::<f64> avx2+fma", |x, o| unsafe { sin_cos_x1(x, o) }),
            ("atan, math::<f64> avx2+fma", |x, o| unsafe { atan_x1(x, o) }),
            ("sin_cos, math::<F64x4> avx2+fma", |x, o| unsafe { sin_cos_x4(x, o) }),
            ("sin_cos, math::<F64x8> avx2+fma", |x, o| unsafe { sin_cos_x8(x, o) }),
            ("atan, math::<F64x4> avx2+fma", |x, o| unsafe { atan_x4(x, o) }),
            ("atan, math::<F64x8> avx2+fma", |x, o| unsafe { atan_x8(x, o) }),
            ("exp, math::<F64x4> avx2+fma", |x, o| unsafe { exp_x4(x, o) }),
            ("ln, math::<F64x4> avx2+fma", |x, o| unsafe { ln_x4(x, o) }),
            ("ln, math::<F64x8> avx2+fma", |x, o| unsafe { ln_x8(x, o) }),
        ] as [(&str, Kernel); 10]);
    }
    #[cfg(target_arch = "x86_64")]
    if avx2
        && is_x86_feature_detected!("avx512f")
        && is_x86_feature_detected!("avx512dq")
        && is_x86_feature_detected!("avx512vl")
    {
        wide.extend([
            ("sensor noise, sim::gaussians_in::<F64x8> avx512", |x, o| unsafe {
                sensor_noise_x8_512(x, o)
            }),
            ("sin_cos, math::<F64x8> avx512", |x, o| unsafe { sin_cos_x8_512(x, o) }),
            ("atan, math::<F64x8> avx512", |x, o| unsafe { atan_x8_512(x, o) }),
            ("ln, math::<F64x8> avx512", |x, o| unsafe { ln_x8_512(x, o) }),
        ] as [(&str, Kernel); 4]);
    }
    for (name, f) in wide {
        group.bench_function(name, |b| b.iter(|| f(black_box(&xs), &mut out)));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
