//! sin, cos, atan, exp and ln over any [`Lane`] type, with the same bits on every
//! machine, operating system and lane width.
//!
//! The C library's functions differ between platforms in the last bit, so a closed
//! loop run on two machines would drift apart. Here every function is a fixed sequence
//! of IEEE basic operations (each fused multiply-add written out with
//! [`Lane::mul_add`]) and selects, with no branch on a lane's value on the way: lane `i`
//! of `sin` over eight lanes is bit for bit `sin::<f64>` of lane `i`, wherever it runs.
//!
//! The polynomials are the minimax kernels of fdlibm (Sun Microsystems, 1993; "Permission
//! to use, copy, modify, and distribute this software is freely granted, provided that
//! this notice is preserved"), as carried by FreeBSD msun, musl and the Rust `libm` crate:
//! `__kernel_sin`/`__kernel_cos` (k_sin.c, k_cos.c), `atan` (s_atan.c), `exp` (e_exp.c),
//! `log` (e_log.c). Their published bound is below 1 ulp; the tests measure it.
//!
//! A NaN result is always [`f64::NAN`] (one bit pattern, whatever the input's payload).

use crate::lane::Lane;

/// `|x|` up to which [`sin_cos`] reduces by `pi/2` itself; larger or non-finite lanes
/// take the `libm` crate's reduction (Payne-Hanek), computed lane by lane.
pub const SIN_COS_REDUCTION_LIMIT: f64 = 1_073_741_824.0; // 2^30

/// `1.5 * 2^52`: `(v + M) - M` rounds `|v| < 2^51` to an integer, ties to even, with two
/// additions (no rounding instruction needed on baseline x86-64).
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

#[inline(always)]
fn round_to_integer<L: Lane>(v: L) -> L {
    let m = L::splat(ROUND_MAGIC);
    (v + m) - m
}

/// Every NaN lane of `v` becomes [`f64::NAN`].
#[inline(always)]
fn canonical_nan<L: Lane>(v: L) -> L {
    L::select(v.is_nan(), L::splat(f64::NAN), v)
}

// Cody-Waite reduction by pi/2: 2/pi and pi/2 = P1 + P2 + P3 + (5.6e-50), each part the
// nearest double to what the parts before it leave (checked to 400 bits with mpmath).
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const TWO_OVER_PI: f64 = f64::from_bits(0x3FE4_5F30_6DC9_C883); // 6.366197723675814e-1
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const PIO2_1: f64 = f64::from_bits(0x3FF9_21FB_5444_2D18); // 1.5707963267948966
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const PIO2_2: f64 = f64::from_bits(0x3C91_A626_3314_5C07); // 6.123233995736766e-17
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const PIO2_3: f64 = f64::from_bits(0xB91F_1976_B7ED_8FBC); // -1.4973849048591698e-33

// fdlibm k_sin.c: sin(x) ~ x + S1*x^3 + ... + S6*x^13 on [-pi/4, pi/4], error < 2^-58.
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const S1: f64 = f64::from_bits(0xBFC5_5555_5555_5549); // -1.66666666666666324348e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const S2: f64 = f64::from_bits(0x3F81_1111_1110_F8A6); // 8.33333333332248946124e-03
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const S3: f64 = f64::from_bits(0xBF2A_01A0_19C1_61D5); // -1.98412698298579493134e-04
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const S4: f64 = f64::from_bits(0x3EC7_1DE3_57B1_FE7D); // 2.75573137070700676789e-06
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const S5: f64 = f64::from_bits(0xBE5A_E5E6_8A2B_9CEB); // -2.50507602534068634195e-08
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const S6: f64 = f64::from_bits(0x3DE5_D93A_5ACF_D57C); // 1.58969099521155010221e-10

// fdlibm k_cos.c: cos(x) ~ 1 - x^2/2 + C1*x^4 + ... + C6*x^14, error < 2^-58.
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const C1: f64 = f64::from_bits(0x3FA5_5555_5555_554C); // 4.16666666666666019037e-02
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const C2: f64 = f64::from_bits(0xBF56_C16C_16C1_5177); // -1.38888888888741095749e-03
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const C3: f64 = f64::from_bits(0x3EFA_01A0_19CB_1590); // 2.48015872894767294178e-05
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const C4: f64 = f64::from_bits(0xBE92_7E4F_809C_52AD); // -2.75573143513906633035e-07
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const C5: f64 = f64::from_bits(0x3E21_EE9E_BDB4_B1C4); // 2.08757232129817482790e-09
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const C6: f64 = f64::from_bits(0xBDA8_FAE9_BE88_38D4); // -1.13596475577881948265e-11

/// sin(x + y) for `|x| <= pi/4` and `|y| <= ulp(x)/2` (fdlibm `__kernel_sin`, iy = 1).
#[inline(always)]
fn kernel_sin<L: Lane>(x: L, y: L) -> L {
    let z = x * x;
    let w = z * z;
    let v = z * x;
    let r = (z * w).mul_add(
        z.mul_add(L::splat(S6), L::splat(S5)),
        z.mul_add(z.mul_add(L::splat(S4), L::splat(S3)), L::splat(S2)),
    );
    // x - ((z*(y/2 - v*r) - y) - v*S1)
    let inner = (-v).mul_add(r, L::splat(0.5) * y);
    x - (-v).mul_add(L::splat(S1), z.mul_add(inner, -y))
}

/// cos(x + y) for `|x| <= pi/4` and `|y| <= ulp(x)/2` (fdlibm `__kernel_cos`).
#[inline(always)]
fn kernel_cos<L: Lane>(x: L, y: L) -> L {
    let z = x * x;
    let w = z * z;
    let r = (w * w).mul_add(
        z.mul_add(z.mul_add(L::splat(C6), L::splat(C5)), L::splat(C4)),
        z * z.mul_add(z.mul_add(L::splat(C3), L::splat(C2)), L::splat(C1)),
    );
    let one = L::splat(1.0);
    let hz = L::splat(0.5) * z;
    let w = one - hz;
    // w + (((1 - w) - hz) + (z*r - x*y)): 1 - z/2 split so that its rounding is kept.
    w + (((one - w) - hz) + z.mul_add(r, -(x * y)))
}

/// sin(x) and cos(x), each within 1 ulp.
///
/// `|x| <= 2^30` ([`SIN_COS_REDUCTION_LIMIT`]): `n = round(x * 2/pi)` and
/// `r = x - n*P1 - n*P2 - n*P3` in double-double (the first product by one exact fused
/// multiply-add, the second with its exact rounding error, the third rounded): below
/// the limit its absolute error stays under `2^-128`, and no double at all lies closer
/// than about `2^-61` to a multiple of pi/2 (the worst case of Kahan and McDonald's
/// search, in Muller's Elementary Functions), so `r` is good to `2^-67` relative. Then
/// the fdlibm kernels on `r` and the quadrant `n mod 4`. Larger lanes go through
/// `libm::sincos`. NaN and infinities give NaN; `sin(-0) = -0`.
#[inline(always)]
pub fn sin_cos<L: Lane>(x: L) -> (L, L) {
    // sin is odd and cos even: reduce |x|, give sin the sign of x at the end.
    let ax = x.abs();
    let n = round_to_integer(ax * L::splat(TWO_OVER_PI));
    // ax - n*P1 is exact: a multiple of 2^-53 below 2 in magnitude.
    let r1 = (-n).mul_add(L::splat(PIO2_1), ax);
    let p = n * L::splat(PIO2_2);
    let p_err = n.mul_add(L::splat(PIO2_2), -p);
    // Two-sum r1 - p: neither operand is known to be the larger.
    let rh = r1 - p;
    let bb = rh - r1;
    let sum_err = (r1 - (rh - bb)) + (-p - bb);
    let rl = (-n).mul_add(L::splat(PIO2_3), sum_err - p_err);
    let y0 = rh + rl;
    let y1 = (rh - y0) + rl;

    let s = kernel_sin(y0, y1);
    let c = kernel_cos(y0, y1);
    // Quadrant n mod 4, exactly, in floating point.
    let q = n - L::splat(4.0) * (n * L::splat(0.25)).floor();
    let one = L::splat(1.0);
    let two = L::splat(2.0);
    let three = L::splat(3.0);
    let swap = q.eq(one) | q.eq(three);
    let mut sin = L::select(swap, c, s);
    let mut cos = L::select(swap, s, c);
    sin = L::select(q.ge(two), -sin, sin);
    cos = L::select(q.eq(one) | q.eq(two), -cos, cos);
    sin = L::select(x.is_sign_negative(), -sin, sin);

    let far = !ax.le(L::splat(SIN_COS_REDUCTION_LIMIT));
    if L::any(far) {
        for i in 0..L::WIDTH {
            if L::mask_lane(far, i) {
                let (fs, fc) = libm::sincos(x.lane(i));
                sin.set_lane(i, fs);
                cos.set_lane(i, fc);
            }
        }
    }
    (canonical_nan(sin), canonical_nan(cos))
}

/// sin(x) within 1 ulp; see [`sin_cos`].
#[inline(always)]
pub fn sin<L: Lane>(x: L) -> L {
    sin_cos(x).0
}

/// cos(x) within 1 ulp; see [`sin_cos`].
#[inline(always)]
pub fn cos<L: Lane>(x: L) -> L {
    sin_cos(x).1
}

// fdlibm s_atan.c: atan(0.5), atan(1), atan(1.5), atan(inf) as hi + lo.
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const ATAN_HI: [f64; 4] = [
    f64::from_bits(0x3FDD_AC67_0561_BB4F), // 4.63647609000806093515e-01
    f64::from_bits(0x3FE9_21FB_5444_2D18), // 7.85398163397448278999e-01
    f64::from_bits(0x3FEF_730B_D281_F69B), // 9.82793723247329054082e-01
    f64::from_bits(0x3FF9_21FB_5444_2D18), // 1.57079632679489655800e+00
];
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const ATAN_LO: [f64; 4] = [
    f64::from_bits(0x3C7A_2B7F_222F_65E2), // 2.26987774529616870924e-17
    f64::from_bits(0x3C81_A626_3314_5C07), // 3.06161699786838301793e-17
    f64::from_bits(0x3C70_0788_7AF0_CBBD), // 1.39033110312309984516e-17
    f64::from_bits(0x3C91_A626_3314_5C07), // 6.12323399573676603587e-17
];
// atan(t) ~ t - t*(AT0*t^2 + AT1*t^4 + ... + AT10*t^22) on |t| <= 7/16.
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const AT: [f64; 11] = [
    f64::from_bits(0x3FD5_5555_5555_550D), // 3.33333333333329318027e-01
    f64::from_bits(0xBFC9_9999_9998_EBC4), // -1.99999999998764832476e-01
    f64::from_bits(0x3FC2_4924_9200_83FF), // 1.42857142725034663711e-01
    f64::from_bits(0xBFBC_71C6_FE23_1671), // -1.11111104054623557880e-01
    f64::from_bits(0x3FB7_45CD_C54C_206E), // 9.09088713343650656196e-02
    f64::from_bits(0xBFB3_B0F2_AF74_9A6D), // -7.69187620504482999495e-02
    f64::from_bits(0x3FB1_0D66_A0D0_3D51), // 6.66107313738753120669e-02
    f64::from_bits(0xBFAD_DE2D_52DE_FD9A), // -5.83357013379057348645e-02
    f64::from_bits(0x3FA9_7B4B_2476_0DEB), // 4.97687799461593236017e-02
    f64::from_bits(0xBFA2_B444_2C6A_6C2F), // -3.65315727442169155270e-02
    f64::from_bits(0x3F90_AD3A_E322_DA11), // 1.62858201153657823623e-02
];

/// atan(x) within 1 ulp, odd, `atan(+-inf) = +-pi/2`.
///
/// fdlibm's reduction of `|x|` to `|t| <= 7/16`, all five ranges computed as one
/// quotient whose numerator, denominator and offset `atan(c)` are selected per lane:
/// `[0, 7/16)`: t = x; `[7/16, 11/16)`: c = 1/2, t = (2x-1)/(2+x); `[11/16, 19/16)`: c = 1,
/// t = (x-1)/(x+1); `[19/16, 39/16)`: c = 3/2, t = (x-3/2)/(1+3x/2); beyond: c = inf,
/// t = -1/x. A group whose lanes all lie in the first range or all beyond the last
/// takes its own range's quotient without the selects.
#[inline(always)]
pub fn atan<L: Lane>(x: L) -> L {
    let ax = x.abs();
    let one = L::splat(1.0);
    let zero = L::splat(0.0);
    let c3 = ax.ge(L::splat(2.4375));
    let c0 = ax.ge(L::splat(0.4375));
    // Where every lane lies in the outermost range (a fast joint under a steep Coulomb
    // law) or the innermost (one nearly at rest), its quotient and offset are taken
    // without the selects: the same operations on the same values, so the same bits.
    let (t, hi, lo) = if L::all(c3) {
        (-one / ax, L::splat(ATAN_HI[3]), L::splat(ATAN_LO[3]))
    } else if !L::any(c0) {
        // t = x / 1 = x exactly.
        (ax, zero, zero)
    } else {
        let c1 = ax.ge(L::splat(0.6875));
        let c2 = ax.ge(L::splat(1.1875));
        let pick = |v: [f64; 4], none: L| {
            let mut r = L::select(c0, L::splat(v[0]), none);
            r = L::select(c1, L::splat(v[1]), r);
            r = L::select(c2, L::splat(v[2]), r);
            L::select(c3, L::splat(v[3]), r)
        };
        let mut num = L::select(c0, L::splat(2.0) * ax - one, ax);
        num = L::select(c1, ax - one, num);
        num = L::select(c2, ax - L::splat(1.5), num);
        num = L::select(c3, -one, num);
        let mut den = L::select(c0, L::splat(2.0) + ax, one);
        den = L::select(c1, ax + one, den);
        den = L::select(c2, one + L::splat(1.5) * ax, den);
        den = L::select(c3, ax, den);
        (num / den, pick(ATAN_HI, zero), pick(ATAN_LO, zero))
    };

    let z = t * t;
    let w = z * z;
    let c = |k: usize| L::splat(AT[k]);
    let s1 = z * w.mul_add(
        w.mul_add(w.mul_add(w.mul_add(w.mul_add(c(10), c(8)), c(6)), c(4)), c(2)),
        c(0),
    );
    let s2 = w * w.mul_add(w.mul_add(w.mul_add(w.mul_add(c(9), c(7)), c(5)), c(3)), c(1));
    // atan(c) - ((t*(s1+s2) - atan_lo(c)) - t); for the first range c = 0 and this is
    // fdlibm's t - t*(s1+s2).
    let r = hi - (t.mul_add(s1 + s2, -lo) - t);
    canonical_nan(r.copysign(x))
}

// fdlibm e_exp.c.
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000); // 6.93147180369123816490e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76); // 1.90821492927058770002e-10
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const INV_LN2: f64 = f64::from_bits(0x3FF7_1547_652B_82FE); // 1.44269504088896338700e+00
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const P1: f64 = f64::from_bits(0x3FC5_5555_5555_553E); // 1.66666666666666019037e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const P2: f64 = f64::from_bits(0xBF66_C16C_16BE_BD93); // -2.77777777770155933842e-03
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const P3: f64 = f64::from_bits(0x3F11_566A_AF25_DE2C); // 6.61375632143793436117e-05
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const P4: f64 = f64::from_bits(0xBEBB_BD41_C5D2_6BF1); // -1.65339022054652515390e-06
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const P5: f64 = f64::from_bits(0x3E66_3769_72BE_A4D0); // 4.13813679705723846039e-08
/// Above this exp(x) overflows (fdlibm's `o_threshold`).
const EXP_OVERFLOW: f64 = 709.782712893384;
/// Below this exp(x) rounds to 0 (fdlibm's `u_threshold`).
const EXP_UNDERFLOW: f64 = -745.1332191019411;

/// e^x within 1 ulp: `inf` above 709.78, `0` below -745.13, subnormal results
/// rounded once.
///
/// `x = k*ln2 + r`, `|r| <= ln2/2` (`k*LN2_HI` exact), fdlibm's rational form
/// `1 + r + r*c/(2-c)`, then the scale `2^k` as two exact powers of two so that a
/// subnormal result is rounded once and `k = 1024` does not overflow early.
#[inline(always)]
pub fn exp<L: Lane>(x: L) -> L {
    // Clamped so that k stays within [-1076, 1024]; the ends are selected below.
    let xc = x.max(L::splat(-746.0)).min(L::splat(710.0));
    let k = round_to_integer(xc * L::splat(INV_LN2));
    let hi = (-k).mul_add(L::splat(LN2_HI), xc);
    let lo = k * L::splat(LN2_LO);
    let r = hi - lo;
    let t = r * r;
    let poly = t.mul_add(
        t.mul_add(
            t.mul_add(t.mul_add(L::splat(P5), L::splat(P4)), L::splat(P3)),
            L::splat(P2),
        ),
        L::splat(P1),
    );
    let c = (-t).mul_add(poly, r);
    let one = L::splat(1.0);
    let y = one + (((r * c) / (L::splat(2.0) - c) - lo) + hi);
    let k1 = (k * L::splat(0.5)).floor();
    let k2 = k - k1;
    let mut e = y * L::exp2i(k1) * L::exp2i(k2);
    e = L::select(x.gt(L::splat(EXP_OVERFLOW)), L::splat(f64::INFINITY), e);
    e = L::select(x.lt(L::splat(EXP_UNDERFLOW)), L::splat(0.0), e);
    L::select(x.is_nan(), L::splat(f64::NAN), e)
}

// fdlibm e_log.c: log(1+f) = 2s + s*R(s^2), s = f/(2+f), |s| <= 0.1716.
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LG1: f64 = f64::from_bits(0x3FE5_5555_5555_5593); // 6.666666666666735130e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LG2: f64 = f64::from_bits(0x3FD9_9999_9997_FA04); // 3.999999999940941908e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LG3: f64 = f64::from_bits(0x3FD2_4924_9422_9359); // 2.857142874366239149e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LG4: f64 = f64::from_bits(0x3FCC_71C5_1D8E_78AF); // 2.222219843214978396e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LG5: f64 = f64::from_bits(0x3FC7_4664_96CB_03DE); // 1.818357216161805012e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LG6: f64 = f64::from_bits(0x3FC3_9A09_D078_C69F); // 1.531383769920937332e-01
/// A constant of the fdlibm kernels (the comment above says which); the GPU batch's
/// f64 shader takes it from here.
pub const LG7: f64 = f64::from_bits(0x3FC2_F112_DF3E_5244); // 1.479819860511658591e-01
/// fdlibm's split point for the significand: at and above it, `m/2` (high word
/// `0x3ff6a09c`, just under sqrt 2).
pub const LN_SPLIT: f64 = f64::from_bits(0x3FF6_A09C_0000_0000); // 1.41420745849609375
const TWO_54: f64 = 18_014_398_509_481_984.0;

/// ln(x) within 1 ulp: `ln(0) = -inf`, `ln(x < 0) = NaN`, `ln(inf) = inf`, subnormals
/// scaled by `2^54` first.
///
/// `x = 2^k (1+f)` with `sqrt(2)/2 <= 1+f < sqrt(2)`, fdlibm's
/// `k*ln2_hi + (f - (f^2/2 - (s*(f^2/2 + R) + k*ln2_lo)))`.
#[inline(always)]
pub fn ln<L: Lane>(x: L) -> L {
    let subnormal = x.lt(L::splat(f64::MIN_POSITIVE));
    let xs = L::select(subnormal, x * L::splat(TWO_54), x);
    let (m, e) = xs.split_exponent();
    let e = L::select(subnormal, e - L::splat(54.0), e);
    let upper = m.ge(L::splat(LN_SPLIT));
    let m = L::select(upper, m * L::splat(0.5), m);
    let k = L::select(upper, e + L::splat(1.0), e);
    let one = L::splat(1.0);
    let f = m - one;
    let hfsq = L::splat(0.5) * f * f;
    let s = f / (L::splat(2.0) + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * w.mul_add(w.mul_add(L::splat(LG6), L::splat(LG4)), L::splat(LG2));
    let t2 = z * w.mul_add(
        w.mul_add(w.mul_add(L::splat(LG7), L::splat(LG5)), L::splat(LG3)),
        L::splat(LG1),
    );
    let big_r = t2 + t1;
    let l = ((s.mul_add(hfsq + big_r, k * L::splat(LN2_LO)) - hfsq) + f) + k * L::splat(LN2_HI);
    let mut l = L::select(x.eq(L::splat(f64::INFINITY)), x, l);
    l = L::select(x.eq(L::splat(0.0)), L::splat(f64::NEG_INFINITY), l);
    L::select(x.lt(L::splat(0.0)) | x.is_nan(), L::splat(f64::NAN), l)
}
