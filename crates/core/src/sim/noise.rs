//! The noise of a real plant: one seeded, counter-based generator, so that a run's
//! draws depend only on the seed and on when they are drawn (never on how many were
//! drawn before, or on which thread or device runs it). The GPU batch
//! (`shaders/batch.wgsl`) computes the same 32-bit words with the same function.
//!
//! The hash is Jarzynski and Olano's `pcg4d` ("Hash functions for GPU rendering",
//! JCGT 9(3), 2020): a PCG-style multiply-add and two rounds of cross-mixing of four
//! 32-bit lanes, built for GPUs (32-bit integer arithmetic only).

use std::f64::consts::TAU;

use crate::lane::Lane;

/// `pcg4d`: four 32-bit words from four.
#[inline(always)]
pub fn pcg4d(v: [u32; 4]) -> [u32; 4] {
    pcg4d_lanes(v.map(|x| [x])).map(|[x]| x)
}

/// [`pcg4d`] of `N` inputs at once, word `j` of input `i` at `v[j][i]`: plain loops over
/// the inputs, which the lanes' code turns into vector instructions.
#[inline(always)]
fn pcg4d_lanes<const N: usize>(mut v: [[u32; N]; 4]) -> [[u32; N]; 4] {
    for x in v.as_flattened_mut() {
        *x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
    }
    mix(&mut v);
    for x in v.as_flattened_mut() {
        *x ^= *x >> 16;
    }
    mix(&mut v);
    v
}

#[inline(always)]
#[allow(
    clippy::needless_range_loop,
    reason = "each input's four words lie in four arrays, at one index"
)]
fn mix<const N: usize>(v: &mut [[u32; N]; 4]) {
    for i in 0..N {
        v[0][i] = v[0][i].wrapping_add(v[1][i].wrapping_mul(v[3][i]));
        v[1][i] = v[1][i].wrapping_add(v[2][i].wrapping_mul(v[0][i]));
        v[2][i] = v[2][i].wrapping_add(v[0][i].wrapping_mul(v[1][i]));
        v[3][i] = v[3][i].wrapping_add(v[1][i].wrapping_mul(v[2][i]));
    }
}

/// What a draw is for: each has its own stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Channel {
    /// The measurement: q1, q2, dq1, dq2.
    Sensor = 0,
    /// The motor's torque noise (the first of the four).
    Torque = 1,
}

/// A uniform number in (0, 1) from the top 24 bits of a word: exact in f32 as in f64,
/// so the GPU's uniforms are the CPU's.
#[inline(always)]
pub fn uniform(word: u32) -> f64 {
    (f64::from(word >> 8) + 0.5) * (1.0 / 16_777_216.0)
}

/// Four standard normal numbers for `seed`, the `instant` (a control instant's index)
/// and the channel: Box-Muller on the hash's four words.
#[inline(always)]
pub fn gaussians(seed: u32, instant: u64, channel: Channel) -> [f64; 4] {
    gaussians_in::<f64>(|_| (seed, instant), channel)
}

/// [`gaussians`] of each lane's seed and instant (`draw(lane)`), over the lanes: the
/// hash lane by lane, the logarithms, roots, sines and cosines over the lanes, which
/// give each lane the bits it gets alone.
#[inline(always)]
pub fn gaussians_in<L: Lane>(draw: impl Fn(usize) -> (u32, u64), channel: Channel) -> [L; 4] {
    let mut v = [[0u32; 8]; 4];
    #[allow(
        clippy::needless_range_loop,
        reason = "each input's four words lie in four arrays, at one index"
    )]
    for i in 0..L::WIDTH.min(8) {
        let (seed, instant) = draw(i);
        // The instant's high bits (below 2^40 steps) share the third word with the
        // channel.
        v[0][i] = seed;
        v[1][i] = instant as u32;
        v[2][i] = ((instant >> 32) as u32) << 8 | channel as u32;
        v[3][i] = 0x9e37_79b9;
    }
    let words = pcg4d_lanes(v);
    let [u0, u1, u2, u3] = words.map(|w| L::from_fn(|i| uniform(w[i])));
    let [a, b] = box_muller(u0, u1);
    let [c, d] = box_muller(u2, u3);
    [a, b, c, d]
}

/// Two standard normal numbers of two uniforms (Box-Muller). A function, not a
/// closure, so that it is inlined into the caller and compiled with its instructions
/// (a closure left out of line keeps the baseline's, whose `mul_add` is a library
/// call).
#[inline(always)]
fn box_muller<L: Lane>(a: L, b: L) -> [L; 2] {
    let r = (L::splat(-2.0) * crate::math::ln(a)).sqrt();
    let (s, c) = crate::math::sin_cos(L::splat(TAU) * b);
    [r * c, r * s]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hash_is_the_papers_pcg4d() {
        // Known answers from an independent implementation of the paper's listing
        // (Python, arbitrary-precision integers masked to 32 bits).
        assert_eq!(pcg4d([0; 4]), [0x0f02_f829, 0x2d56_8769, 0x32b0_c43b, 0xd325_48ea]);
        assert_eq!(
            pcg4d([1, 2, 3, 4]),
            [0x3622_cd16, 0xf114_71d8, 0xe110_9b3f, 0x02b9_4c2f]
        );
    }

    #[test]
    fn the_draws_are_standard_normal_and_depend_on_seed_instant_and_channel() {
        let n = 50_000u64;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for k in 0..n {
            for z in gaussians(7, k, Channel::Sensor) {
                sum += z;
                sum_sq += z * z;
            }
        }
        let count = 4.0 * n as f64;
        let mean = sum / count;
        let var = sum_sq / count - mean * mean;
        // 200000 draws: the mean's standard error is 0.0022, the variance's 0.0032.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        assert_eq!(gaussians(7, 3, Channel::Sensor), gaussians(7, 3, Channel::Sensor));
        assert_ne!(gaussians(7, 3, Channel::Sensor), gaussians(8, 3, Channel::Sensor));
        assert_ne!(gaussians(7, 3, Channel::Sensor), gaussians(7, 4, Channel::Sensor));
        assert_ne!(gaussians(7, 3, Channel::Sensor), gaussians(7, 3, Channel::Torque));
        assert_ne!(
            gaussians(7, 3, Channel::Sensor),
            gaussians(7, 3 + (1 << 32), Channel::Sensor)
        );
    }
}
