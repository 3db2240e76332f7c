//! The pendubot's physics (Fantoni and Lozano 2002, ch. 5): plain `f64` functions,
//! no GPU, UI or threads.

mod dynamics;
mod linear;
mod params;

pub(crate) use dynamics::rotate_pair;
pub use dynamics::{Accelerations, AffineAccelerations, Terms};
pub use linear::{Linearization, controllable};
pub use params::{ParamError, Params, Physical};

use std::f64::consts::{FRAC_PI_2, PI};

/// The state `x = (q1, dq1, q2, dq2)`: `q1` from the horizontal, `q2` relative to link 1.
/// `q2` is kept unwrapped by the simulator; [`wrap_angle`] gives the value in (-pi, pi].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    pub q1: f64,
    pub dq1: f64,
    pub q2: f64,
    pub dq2: f64,
}

impl State {
    pub const fn new(q1: f64, dq1: f64, q2: f64, dq2: f64) -> Self {
        Self { q1, dq1, q2, dq2 }
    }

    /// The goal: both links upright, at rest.
    pub const TOP: State = State::new(FRAC_PI_2, 0.0, 0.0, 0.0);
    /// Both links hanging down, at rest (the stable equilibrium).
    pub const HANGING: State = State::new(-FRAC_PI_2, 0.0, 0.0, 0.0);

    pub fn to_array(self) -> [f64; 4] {
        [self.q1, self.dq1, self.q2, self.dq2]
    }

    pub fn from_array(a: [f64; 4]) -> Self {
        Self::new(a[0], a[1], a[2], a[3])
    }

    #[inline]
    pub fn is_finite(&self) -> bool {
        // A sum is finite only if every term is (NaN and infinities propagate).
        (self.q1 + self.dq1 + self.q2 + self.dq2).is_finite()
    }

    /// The error from the top, `e = (q1 - pi/2, dq1, q2, dq2)`, with both angles
    /// wrapped into (-pi, pi] so that a link that has turned over counts as upright.
    #[inline]
    pub fn error_from_top(&self) -> [f64; 4] {
        [wrap_angle(self.q1 - FRAC_PI_2), self.dq1, wrap_angle(self.q2), self.dq2]
    }
}

/// An angle wrapped into (-pi, pi].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let w = a - 2.0 * PI * ((a + PI) / (2.0 * PI)).floor();
    // floor puts exactly -pi at -pi; the interval is closed at +pi.
    if w <= -PI { w + 2.0 * PI } else { w }
}

/// Forward kinematics: the elbow and the tip, `[x, y]` in metres from the shoulder
/// (x to the right, y up), of links `lengths` at `q1` from the horizontal and `q2`
/// relative to link 1.
#[inline]
pub fn joints(lengths: [f64; 2], q1: f64, q2: f64) -> ([f64; 2], [f64; 2]) {
    let [l1, l2] = lengths;
    let elbow = [l1 * q1.cos(), l1 * q1.sin()];
    let tip = [elbow[0] + l2 * (q1 + q2).cos(), elbow[1] + l2 * (q1 + q2).sin()];
    (elbow, tip)
}

/// The plant as simulated: the nominal parameters plus what the controller does not
/// model (viscous joint friction), and the link lengths used for drawing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    pub params: Params,
    /// Viscous friction at the shoulder and elbow, N m s / rad.
    pub friction: [f64; 2],
    /// Link lengths, for drawing only (m).
    pub lengths: [f64; 2],
}

impl Model {
    pub fn new(params: Params) -> Self {
        Self {
            params,
            friction: [0.0; 2],
            lengths: params.default_lengths(),
        }
    }
}
