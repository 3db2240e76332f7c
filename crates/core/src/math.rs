//! Elementary functions over lanes (placeholder: per lane from std).

use crate::lane::Lane;

/// `(sin x, cos x)` per lane.
#[inline(always)]
pub fn sin_cos<L: Lane>(x: L) -> (L, L) {
    let mut s = x;
    let mut c = x;
    for i in 0..L::WIDTH {
        let (a, b) = x.lane(i).sin_cos();
        s.set_lane(i, a);
        c.set_lane(i, b);
    }
    (s, c)
}

/// `atan x` per lane.
#[inline(always)]
pub fn atan<L: Lane>(x: L) -> L {
    L::from_fn(|i| x.lane(i).atan())
}

/// `exp x` per lane.
#[inline(always)]
pub fn exp<L: Lane>(x: L) -> L {
    L::from_fn(|i| x.lane(i).exp())
}

/// `ln x` per lane.
#[inline(always)]
pub fn ln<L: Lane>(x: L) -> L {
    L::from_fn(|i| x.lane(i).ln())
}
