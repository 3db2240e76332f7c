//! The pendubot's physics (Fantoni and Lozano 2002, ch. 5): plain `f64` functions,
//! no GPU, UI or threads.

mod dynamics;
mod lanes;
mod linear;
mod params;

pub use dynamics::{Accelerations, Terms};
pub use lanes::{Affine, Extras, Plant, ROTATE_SERIES_BOUND, States, Thetas, error_from_top, rotate, wrap};
pub use linear::{Linearization, controllable};
pub use params::{ParamError, Params, Physical};

use std::f64::consts::FRAC_PI_2;

/// The state `x = (q1, dq1, q2, dq2)`: `q1` from the horizontal, `q2` relative to link 1.
/// `q2` is kept unwrapped by the simulator; [`wrap_angle`] gives the value in (-pi, pi].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Link 1's angle from the horizontal, rad.
    pub q1: f64,
    /// Link 1's speed, rad/s.
    pub dq1: f64,
    /// Link 2's angle relative to link 1, rad.
    pub q2: f64,
    /// Link 2's speed relative to link 1, rad/s.
    pub dq2: f64,
}

impl State {
    /// The state `(q1, dq1, q2, dq2)`.
    pub const fn new(q1: f64, dq1: f64, q2: f64, dq2: f64) -> Self {
        Self { q1, dq1, q2, dq2 }
    }

    /// Both links hanging down, at rest (the stable equilibrium).
    pub const HANGING: State = State::new(-FRAC_PI_2, 0.0, 0.0, 0.0);

    /// `[q1, dq1, q2, dq2]`.
    pub fn to_array(self) -> [f64; 4] {
        [self.q1, self.dq1, self.q2, self.dq2]
    }

    /// The state of `[q1, dq1, q2, dq2]`.
    pub fn from_array(a: [f64; 4]) -> Self {
        Self::new(a[0], a[1], a[2], a[3])
    }

    #[inline]
    pub(crate) fn is_finite(&self) -> bool {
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
    wrap(a)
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

/// The plant as simulated: its five parameters plus what the book's equations leave
/// out (joint friction, the motor's rotor inertia), and the link lengths used for
/// drawing. With every extra at zero this is the book's model (5.4)-(5.7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// The five thetas (5.1) and g.
    pub params: Params,
    /// Viscous friction at the shoulder and elbow, N m s / rad.
    pub friction: [f64; 2],
    /// Coulomb friction `cf atan(k dq)` at the shoulder and elbow, N m.
    pub coulomb: [f64; 2],
    /// The steepness `k` of the Coulomb friction's `atan(k dq)`, s/rad.
    pub coulomb_steepness: f64,
    /// The motor's rotor inertia and gear ratio (zero inertia: none).
    pub rotor: Rotor,
    /// Link lengths, for drawing only (m).
    pub lengths: [f64; 2],
}

/// A motor's rotor inertia `Ir` (kg m^2, on the motor side) and gear ratio `gr`: they
/// add `(gr^2 + 1) Ir` to D11, `-gr Ir` to D12 and `gr^2 Ir` to D22 (the DFKI
/// pendubot's model, docs/physics.md), so that `D(q)` leaves the five-theta form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor {
    /// The rotor inertia `Ir`, kg m^2, on the motor's side of the gear.
    pub inertia: f64,
    /// The gear ratio `gr`.
    pub gear_ratio: f64,
}

impl Rotor {
    pub(crate) const NONE: Rotor = Rotor {
        inertia: 0.0,
        gear_ratio: 1.0,
    };

    /// What the rotor adds to the constant parts of D11, D12 and D22.
    pub fn added_inertia(&self) -> [f64; 3] {
        let (ir, gr) = (self.inertia, self.gear_ratio);
        [(gr * gr + 1.0) * ir, -gr * ir, gr * gr * ir]
    }
}

/// The steepness of the Coulomb friction's `atan(k dq)` unless a scenario sets it: what
/// the DFKI platform uses.
pub(crate) const COULOMB_STEEPNESS: f64 = 100.0;

impl Model {
    /// The book's model (5.4)-(5.7) of these parameters: no friction, no rotor, the default drawing lengths.
    pub fn new(params: Params) -> Self {
        Self {
            params,
            friction: [0.0; 2],
            coulomb: [0.0; 2],
            coulomb_steepness: COULOMB_STEEPNESS,
            rotor: Rotor::NONE,
            lengths: params.default_lengths(),
        }
    }

    /// The book's form: no Coulomb friction and no rotor inertia (viscous friction is
    /// in the book-form dynamics already).
    pub fn is_book_form(&self) -> bool {
        self.coulomb == [0.0; 2] && self.rotor.inertia == 0.0
    }
}
