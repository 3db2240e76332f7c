use std::f64::consts::FRAC_PI_2;

use super::lanes::EnergyLaw;
use super::{Controller, Mode};
use crate::model::{Params, State, States, Terms};

/// The swing-up gains of (5.21).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// `kP`, on the shoulder's angle from the top, `q1~ = q1 - pi/2`.
    pub kp: f64,
    /// `kD`, on the shoulder's speed `dq1`.
    pub kd: f64,
    /// `kE`, on the energy error `E~ = E - E_top`.
    pub ke: f64,
}

impl Gains {
    /// The book's simulation gains (section 5.7).
    pub const BOOK_SIMULATION: Gains = Gains {
        kp: 1.0,
        kd: 1.0,
        ke: 5.0,
    };
}

/// A condition of the theory with its two sides: it holds when `lhs > rhs`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    /// The side that must be larger.
    pub lhs: f64,
    /// The bound it must exceed.
    pub rhs: f64,
}

impl Condition {
    /// Whether the condition holds: `lhs > rhs`.
    pub fn holds(&self) -> bool {
        self.lhs > self.rhs
    }
}

/// The energy-based swing-up of Fantoni and Lozano (5.33).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergySwingUp {
    /// The controller's model of the plant: the thetas and g the law is computed with.
    pub params: Params,
    /// kP, kD and kE of (5.21).
    pub gains: Gains,
}

impl EnergySwingUp {
    /// The law for a model and gains.
    pub fn new(params: Params, gains: Gains) -> Self {
        Self { params, gains }
    }

    /// `V = kE/2 E~^2 + kD/2 dq1^2 + kP/2 q1~^2` (5.21).
    #[inline(always)]
    pub fn lyapunov(&self, x: &State, energy: f64) -> f64 {
        let Gains { kp, kd, ke } = self.gains;
        let e = energy - self.params.energy_top();
        let q1 = x.q1 - FRAC_PI_2;
        0.5 * (ke * e * e + kd * x.dq1 * x.dq1 + kp * q1 * q1)
    }

    /// The denominator of (5.33), `Delta kE E~ + kD theta2`; the law is defined while
    /// it stays positive.
    ///
    /// Written as a quadratic form in the speeds whose coefficients come from the
    /// angles alone: in the integrator a stage's angles are known a stage before its
    /// speeds, so the speeds reach the division through four operations (not the eight
    /// of `E`, then `E~`, then the products).
    #[inline(always)]
    pub fn denominator(&self, x: &State, terms: &Terms) -> f64 {
        EnergyLaw::of(self).denominator(&States::from(*x), terms)
    }

    /// The numerator of (5.33), `kD F + Delta (dq1 + kP q1~)`.
    #[inline(always)]
    pub fn numerator(&self, x: &State, terms: &Terms) -> f64 {
        EnergyLaw::of(self).numerator(&States::from(*x), terms)
    }

    /// (5.29): the denominator cannot vanish if `kD / kE > 2 (theta4 + theta5) g theta1`.
    pub fn singularity_free(&self) -> Condition {
        let [t1, _, _, t4, t5] = self.params.theta;
        Condition {
            lhs: self.gains.kd / self.gains.ke,
            rhs: 2.0 * (t4 + t5) * self.params.g * t1,
        }
    }

    /// (5.30)-(5.32): the motion stays in the band `|E~| < c` for all time if
    /// `V(0) < kE c^2 / 2`. Returned with the sides swapped so that `holds` means it.
    pub fn region(&self, x0: &State) -> Condition {
        let c = self.params.energy_band();
        Condition {
            lhs: 0.5 * self.gains.ke * c * c,
            rhs: self.lyapunov(x0, self.params.energy(x0)),
        }
    }
}

impl Controller for EnergySwingUp {
    /// `tau1 = -(kD F + Delta (dq1 + kP q1~)) / (Delta kE E~ + kD theta2)` (5.33).
    #[inline(always)]
    fn torque(&self, t: f64, x: &State, terms: &Terms) -> f64 {
        self.torque_and_denominator(t, x, terms).0
    }

    fn mode(&self) -> Mode {
        Mode::Swing
    }

    fn denominator(&self, x: &State, terms: &Terms) -> Option<f64> {
        Some(EnergySwingUp::denominator(self, x, terms))
    }

    #[inline(always)]
    fn torque_and_denominator(&self, _t: f64, x: &State, terms: &Terms) -> (f64, Option<f64>) {
        let (tau, d) = EnergyLaw::of(self).torque_and_denominator(&States::from(*x), terms);
        (tau, Some(d))
    }

    fn lyapunov(&self, x: &State, terms: &Terms) -> f64 {
        EnergySwingUp::lyapunov(self, x, terms.energy)
    }
}
