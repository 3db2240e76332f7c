//! The portable math against the `libm` crate (fdlibm, itself within 1 ulp), and bit for
//! bit across lane widths and instruction sets; first, that the lane types these tests
//! use (plain arrays, and `f64`) do every operation as `f64` does.
//!
//! The normal suite sweeps 10^5 arguments per function; the full sweep of 10^7 runs in
//! release: `cargo test --release -p pendubot-core --test math -- --ignored`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

mod arrays;

use arrays::{F64x4, F64x8, Mask};
use pendubot_core::lane::Lane;
use pendubot_core::math;

/// SplitMix64: a seeded, reproducible stream of arguments.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    /// Random sign, exponent uniform in [e_lo, e_hi], random significand.
    fn log_uniform(&mut self, e_lo: i32, e_hi: i32) -> f64 {
        let e = e_lo + (self.next() % (e_hi - e_lo + 1) as u64) as i32;
        let m = 1.0 + (self.next() >> 12) as f64 / (1u64 << 52) as f64;
        let sign = if self.next() & 1 == 0 { 1.0 } else { -1.0 };
        sign * m * 2f64.powi(e)
    }
}

/// Distance in ulps (representable doubles between); NaN only matches NaN.
fn ulps(a: f64, b: f64) -> u64 {
    if a.is_nan() || b.is_nan() {
        return if a.is_nan() && b.is_nan() { 0 } else { u64::MAX };
    }
    let key = |v: f64| {
        let bits = v.to_bits() as i64;
        if bits < 0 { i64::MIN - bits } else { bits }
    };
    key(a).abs_diff(key(b))
}

fn neighbours(x: f64, out: &mut Vec<f64>) {
    out.push(x);
    out.push(x.next_up());
    out.push(x.next_down());
    out.push(-x);
}

fn common_edges() -> Vec<f64> {
    let mut v = vec![0.0, -0.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN];
    for x in [
        f64::MIN_POSITIVE,
        f64::MIN_POSITIVE / 3.0,
        5e-324,
        1e-310,
        1e-300,
        1e-20,
        2f64.powi(-27),
        2f64.powi(-26),
        1e-8,
        0.5,
        1.0,
        2.0,
        f64::MAX,
        1e300,
    ] {
        neighbours(x, &mut v);
    }
    v
}

fn sin_cos_arguments(count: usize, seed: u64) -> Vec<f64> {
    let mut v = common_edges();
    let limit = math::SIN_COS_REDUCTION_LIMIT;
    for x in [1e5, 1e10, 1e22, limit, 6_381_956_970_095_103.0 * 2f64.powi(797), 1e308] {
        neighbours(x, &mut v);
    }
    // Around multiples of pi/4 and pi/2, where the reduction cancels most.
    for k in 1..2000u32 {
        neighbours(f64::from(k) * std::f64::consts::FRAC_PI_4, &mut v);
    }
    let mut rng = Rng(seed);
    for k in [1u64 << 20, 1 << 25, 1 << 29] {
        for _ in 0..200 {
            let n = (rng.next() % k) as f64;
            neighbours(n * std::f64::consts::FRAC_PI_2, &mut v);
        }
    }
    while v.len() < count {
        let x = match v.len() % 4 {
            0 => rng.uniform(-10.0, 10.0),
            1 => rng.uniform(-4.0, 4.0) * 1e3,
            2 => rng.log_uniform(-1074, 30),
            _ => rng.log_uniform(-30, 1023),
        };
        v.push(x);
    }
    v
}

fn atan_arguments(count: usize, seed: u64) -> Vec<f64> {
    let mut v = common_edges();
    for x in [
        7.0 / 16.0,
        11.0 / 16.0,
        19.0 / 16.0,
        39.0 / 16.0,
        2f64.powi(66),
        1e17,
        1e-17,
    ] {
        neighbours(x, &mut v);
    }
    let mut rng = Rng(seed);
    while v.len() < count {
        let x = match v.len() % 3 {
            0 => rng.uniform(-3.0, 3.0),
            1 => rng.log_uniform(-60, 70),
            _ => rng.log_uniform(-1074, 1023),
        };
        v.push(x);
    }
    v
}

fn exp_arguments(count: usize, seed: u64) -> Vec<f64> {
    let mut v = common_edges();
    for x in [709.782712893384, -745.1332191019411, -708.3964185322641, 709.0, -740.0] {
        neighbours(x, &mut v);
    }
    for k in -1080..1030 {
        neighbours(f64::from(k) * std::f64::consts::LN_2, &mut v);
    }
    let mut rng = Rng(seed);
    while v.len() < count {
        let x = match v.len() % 3 {
            0 => rng.uniform(-746.0, 710.0),
            1 => rng.uniform(-2.0, 2.0),
            _ => rng.log_uniform(-1074, 10),
        };
        v.push(x);
    }
    v
}

fn ln_arguments(count: usize, seed: u64) -> Vec<f64> {
    let mut v = common_edges();
    v.push(-1.0);
    v.push(-1e-300);
    for k in 1..200 {
        v.push(1.0 + f64::from(k) * f64::EPSILON);
        v.push(1.0 - f64::from(k) * f64::EPSILON / 2.0);
    }
    for x in [
        std::f64::consts::SQRT_2,
        f64::from_bits(0x3FF6_A09C_0000_0000),
        std::f64::consts::FRAC_1_SQRT_2,
    ] {
        neighbours(x, &mut v);
    }
    let mut rng = Rng(seed);
    while v.len() < count {
        let x = match v.len() % 4 {
            0 => rng.uniform(0.0, 2.0),
            // The noise's uniforms: 24-bit fractions in (0, 1).
            1 => ((rng.next() >> 40) as f64 + 0.5) / 16_777_216.0,
            2 => rng.uniform(0.5, 1.5),
            _ => rng.log_uniform(-1074, 1023).abs(),
        };
        v.push(x);
    }
    v
}

struct Sweep {
    name: &'static str,
    ours: fn(f64) -> f64,
    reference: fn(f64) -> f64,
    args: fn(usize, u64) -> Vec<f64>,
}

fn sweeps() -> [Sweep; 5] {
    [
        Sweep {
            name: "sin",
            ours: math::sin::<f64>,
            reference: libm::sin,
            args: sin_cos_arguments,
        },
        Sweep {
            name: "cos",
            ours: math::cos::<f64>,
            reference: libm::cos,
            args: sin_cos_arguments,
        },
        Sweep {
            name: "atan",
            ours: math::atan::<f64>,
            reference: libm::atan,
            args: atan_arguments,
        },
        Sweep {
            name: "exp",
            ours: math::exp::<f64>,
            reference: libm::exp,
            args: exp_arguments,
        },
        Sweep {
            name: "ln",
            ours: math::ln::<f64>,
            reference: libm::log,
            args: ln_arguments,
        },
    ]
}

/// Every function within 1 ulp of `libm` on `count` arguments; prints the largest
/// distance and how many arguments gave the same bits.
fn sweep(count: usize) {
    for s in sweeps() {
        let args = (s.args)(count, 0x5eed_0000 + count as u64);
        let (mut worst, mut worst_x, mut same) = (0, 0.0, 0usize);
        for &x in &args {
            let (ours, reference) = ((s.ours)(x), (s.reference)(x));
            let d = ulps(ours, reference);
            if d == 0 {
                same += 1;
            }
            if d > worst {
                (worst, worst_x) = (d, x);
            }
            if ours.is_nan() {
                assert_eq!(ours.to_bits(), f64::NAN.to_bits(), "{}({x:e}): one NaN", s.name);
            }
        }
        println!(
            "{}: {} arguments, max {} ulp from libm (at {worst_x:e}), {:.4}% the same bits",
            s.name,
            args.len(),
            worst,
            100.0 * same as f64 / args.len() as f64
        );
        assert!(worst <= 1, "{}({worst_x:e}) is {worst} ulp from libm", s.name);
    }
}

#[test]
fn within_one_ulp_of_libm_on_a_hundred_thousand_arguments() {
    sweep(100_000);
}

#[test]
#[ignore = "10^7 arguments per function: run in release"]
fn within_one_ulp_of_libm_on_ten_million_arguments() {
    sweep(10_000_000);
}

#[test]
fn special_values() {
    assert_eq!(math::sin(-0.0f64).to_bits(), (-0.0f64).to_bits());
    assert_eq!(math::sin(0.0f64).to_bits(), 0.0f64.to_bits());
    assert_eq!(math::cos(-0.0f64), 1.0);
    assert_eq!(math::atan(-0.0f64).to_bits(), (-0.0f64).to_bits());
    assert_eq!(math::atan(f64::INFINITY), std::f64::consts::FRAC_PI_2);
    assert_eq!(math::atan(f64::NEG_INFINITY), -std::f64::consts::FRAC_PI_2);
    assert_eq!(math::exp(0.0f64), 1.0);
    assert_eq!(math::exp(-0.0f64), 1.0);
    assert_eq!(math::exp(f64::INFINITY), f64::INFINITY);
    assert_eq!(math::exp(f64::NEG_INFINITY).to_bits(), 0.0f64.to_bits());
    assert_eq!(math::exp(709.79f64), f64::INFINITY);
    assert_eq!(math::exp(-745.2f64), 0.0);
    assert_eq!(math::exp(-745.1f64), 5e-324);
    assert!(math::exp(709.78f64).is_finite());
    assert_eq!(math::ln(1.0f64).to_bits(), 0.0f64.to_bits());
    assert_eq!(math::ln(0.0f64), f64::NEG_INFINITY);
    assert_eq!(math::ln(-0.0f64), f64::NEG_INFINITY);
    assert_eq!(math::ln(f64::INFINITY), f64::INFINITY);
    assert_eq!(math::ln(5e-324), -744.4400719213812);
    for f in [
        math::sin::<f64>,
        math::cos::<f64>,
        math::atan::<f64>,
        math::exp::<f64>,
        math::ln::<f64>,
    ] {
        assert_eq!(f(f64::NAN).to_bits(), f64::NAN.to_bits());
        assert_eq!(f(-f64::NAN).to_bits(), f64::NAN.to_bits());
    }
    for x in [f64::INFINITY, f64::NEG_INFINITY, -1.0, -1e-300, f64::NEG_INFINITY] {
        let f = if x < 0.0 { math::ln::<f64> } else { math::sin::<f64> };
        assert_eq!(f(x).to_bits(), f64::NAN.to_bits(), "{x}");
    }
    assert_eq!(math::cos(f64::INFINITY).to_bits(), f64::NAN.to_bits());
}

/// Every argument list, one after another: for the bit-for-bit comparisons.
fn all_arguments(count: usize) -> Vec<f64> {
    let mut v = sin_cos_arguments(count, 1);
    v.extend(atan_arguments(count, 2));
    // Sorted, so that whole groups of lanes fall in one range of atan's reduction (it
    // takes those without its selects) and others straddle two.
    let mut sorted = atan_arguments(count, 5);
    sorted.sort_by(f64::total_cmp);
    v.extend(sorted);
    v.extend(exp_arguments(count, 3));
    v.extend(ln_arguments(count, 4));
    v
}

type Results<L> = [L; 6];

fn evaluate<L: Lane>(x: L) -> Results<L> {
    let (s, c) = math::sin_cos(x);
    [s, c, math::atan(x), math::exp(x), math::ln(x), math::sin(x)]
}

fn check_lanes<L: Lane>(args: &[f64], eval: impl Fn(L) -> Results<L>, what: &str) {
    for chunk in args.chunks(L::WIDTH) {
        let x = L::from_fn(|i| chunk[i % chunk.len()]);
        let wide = eval(x);
        for i in 0..L::WIDTH {
            let one = evaluate(x.lane(i));
            for (f, (w, o)) in wide.iter().zip(one).enumerate() {
                assert_eq!(
                    w.lane(i).to_bits(),
                    o.to_bits(),
                    "{what}, function {f}, lane {i}, x = {:e}",
                    x.lane(i)
                );
            }
        }
    }
}

#[test]
fn every_lane_width_gives_the_bits_of_f64() {
    let args = all_arguments(20_000);
    check_lanes::<F64x4>(&args, evaluate, "F64x4");
    check_lanes::<F64x8>(&args, evaluate, "F64x8");
}

#[test]
fn every_operation_of_the_test_lanes_and_of_f64_is_f64s_own_in_every_lane() {
    // Pairs that are equal (0 and -0 among them), ordered either way, or with NaN.
    let xs = [-2.5, -0.0, 0.0, 0.5, 1.5, 2.5, f64::INFINITY, f64::NAN];
    let ys = [f64::NAN, f64::INFINITY, -0.0, 0.5, 0.5, -3.0, -0.0, -2.5];
    let (a, b) = (F64x8::from_fn(|i| xs[i]), F64x8::from_fn(|i| ys[i]));
    let one = |v: f64| v.to_bits();
    for i in 0..8 {
        let (x, y) = (xs[i], ys[i]);
        let values: [(&str, F64x8, f64, f64); 6] = [
            ("abs", a.abs(), Lane::abs(x), x.abs()),
            ("floor", a.floor(), Lane::floor(x), x.floor()),
            ("sqrt", a.sqrt(), Lane::sqrt(x), x.sqrt()),
            ("min", a.min(b), Lane::min(x, y), x.min(y)),
            ("max", a.max(b), Lane::max(x, y), x.max(y)),
            ("copysign", a.copysign(b), Lane::copysign(x, y), x.copysign(y)),
        ];
        for (name, lanes, lane, own) in values {
            // Of 0 and -0, min and max may give either sign: the value is what counts.
            let tie = matches!(name, "min" | "max") && x == 0.0 && y == 0.0;
            let one = |v: f64| if tie { v.abs().to_bits() } else { one(v) };
            assert_eq!(
                (one(lanes.lane(i)), one(lane)),
                (one(own), one(own)),
                "{name} at {x}, {y}"
            );
        }
        let tests: [(&str, Mask<8>, bool, bool); 8] = [
            ("is_finite", a.is_finite(), Lane::is_finite(x), x.is_finite()),
            ("is_nan", a.is_nan(), Lane::is_nan(x), x.is_nan()),
            (
                "is_sign_negative",
                a.is_sign_negative(),
                Lane::is_sign_negative(x),
                x.is_sign_negative(),
            ),
            ("lt", a.lt(b), Lane::lt(x, y), x < y),
            ("le", a.le(b), Lane::le(x, y), x <= y),
            ("gt", a.gt(b), Lane::gt(x, y), x > y),
            ("ge", a.ge(b), Lane::ge(x, y), x >= y),
            ("eq", a.eq(b), Lane::eq(x, y), x == y),
        ];
        for (name, lanes, lane, own) in tests {
            assert_eq!((F64x8::mask_lane(lanes, i), lane), (own, own), "{name} at {x}, {y}");
        }
    }
}

#[test]
fn the_test_lanes_are_element_wise() {
    let a = F64x4::from_fn(|i| i as f64 - 1.5);
    let b = F64x4::splat(0.25);
    let c = a.mul_add(b, a) / b - a;
    for i in 0..4 {
        let x = a.lane(i);
        assert_eq!(c.lane(i).to_bits(), (x.mul_add(0.25, x) / 0.25 - x).to_bits());
    }
    let m = a.lt(F64x4::splat(0.0));
    assert_eq!(m, Mask([true, true, false, false]));
    assert!(F64x4::any(m) && !F64x4::all(m));
    assert_eq!(F64x4::bits(m), 0b0011);
    assert_eq!(F64x4::bits(!m), 0b1100);
    assert!(F64x4::all(m | !m) && !F64x4::any(m & !m));
    assert_eq!(<f64 as Lane>::bits(true), 1);
    assert_eq!(F64x4::select(m, -a, a), a.abs());
    assert_eq!(<F64x4 as Lane>::WIDTH, 4);
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;

    #[target_feature(enable = "avx2,fma")]
    fn evaluate_x4(x: F64x4) -> Results<F64x4> {
        evaluate(x)
    }

    #[target_feature(enable = "avx2,fma")]
    fn evaluate_x8(x: F64x8) -> Results<F64x8> {
        evaluate(x)
    }

    #[target_feature(enable = "avx2,fma")]
    fn evaluate_one(x: f64) -> Results<f64> {
        evaluate(x)
    }

    #[test]
    fn avx2_and_fma_code_gives_the_bits_of_baseline_code() {
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            eprintln!("no AVX2 and FMA here: nothing to compare");
            return;
        }
        let args = all_arguments(20_000);
        // SAFETY: the features were detected above.
        check_lanes::<F64x4>(&args, |x| unsafe { evaluate_x4(x) }, "F64x4, avx2+fma");
        check_lanes::<F64x8>(&args, |x| unsafe { evaluate_x8(x) }, "F64x8, avx2+fma");
        check_lanes::<f64>(&args, |x| unsafe { evaluate_one(x) }, "f64, avx2+fma");
    }
}
