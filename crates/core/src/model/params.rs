use thiserror::Error;

/// A parameter set that fails validation, with the field that is wrong.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// A parameter is NaN or infinite.
    #[error("{field} must be a finite number, got {value}")]
    NotFinite {
        /// The parameter's name.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter that must be positive is not.
    #[error("{field} must be positive, got {value}")]
    NotPositive {
        /// The parameter's name.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter that may be zero is negative.
    #[error("{field} must be zero or positive, got {value}")]
    Negative {
        /// The parameter's name.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// `theta1 theta2 <= theta3^2`: `D(q)` (5.5) is not positive definite at `q2 = 0`.
    #[error(
        "theta1 * theta2 = {product} must exceed theta3^2 = {theta3_sq}, or the inertia matrix D(q) is not positive definite"
    )]
    NotPositiveDefinite {
        /// `theta1 theta2`.
        product: f64,
        /// `theta3^2`.
        theta3_sq: f64,
    },
    /// A centre of mass lies beyond the end of its link.
    #[error("{lc} = {lc_value} is beyond the link length {l} = {l_value}: the centre of mass must lie on the link")]
    CentreBeyondLink {
        /// `lc1` or `lc2`.
        lc: &'static str,
        /// Its value, m.
        lc_value: f64,
        /// `l1` or `l2`.
        l: &'static str,
        /// Its value, m.
        l_value: f64,
    },
}

/// The five parameters (5.1) and gravity: all that the dynamics and the controller need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// `theta1..theta5` of (5.1): kg m^2 for the first three, kg m for the last two.
    pub theta: [f64; 5],
    /// Gravity, m/s^2.
    pub g: f64,
}

/// A pendubot described physically: masses, lengths, centres of mass and inertias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physical {
    /// Mass of link 1, kg.
    pub m1: f64,
    /// Mass of link 2, kg.
    pub m2: f64,
    /// Length of link 1, m.
    pub l1: f64,
    /// Length of link 2, m.
    pub l2: f64,
    /// Shoulder to link 1's centre of mass, m.
    pub lc1: f64,
    /// Elbow to link 2's centre of mass, m.
    pub lc2: f64,
    /// Inertia of link 1 about its centre of mass, kg m^2.
    pub i1: f64,
    /// Inertia of link 2 about its centre of mass, kg m^2.
    pub i2: f64,
    /// Gravity, m/s^2.
    pub g: f64,
}

pub(crate) fn check_finite(field: &'static str, value: f64) -> Result<f64, ParamError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ParamError::NotFinite { field, value })
    }
}

pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<f64, ParamError> {
    check_finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(ParamError::NotPositive { field, value })
    }
}

pub(crate) fn check_non_negative(field: &'static str, value: f64) -> Result<f64, ParamError> {
    check_finite(field, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(ParamError::Negative { field, value })
    }
}

impl Params {
    /// The pendubot of the University of Illinois used in the book (section 5.7).
    pub const BOOK: Params = Params {
        theta: [0.034, 0.0125, 0.01, 0.215, 0.073],
        g: 9.81,
    };

    /// Checks a theta set typed in directly: `D(q)` is positive definite for every `q`
    /// iff `theta1 > 0`, `theta2 > 0` and `theta1 theta2 > theta3^2`.
    pub fn new(theta: [f64; 5], g: f64) -> Result<Self, ParamError> {
        const NAMES: [&str; 5] = ["theta1", "theta2", "theta3", "theta4", "theta5"];
        for (name, &value) in NAMES.iter().zip(&theta) {
            check_finite(name, value)?;
        }
        check_positive("theta1", theta[0])?;
        check_positive("theta2", theta[1])?;
        // theta4 = m1 lc1 + m2 l1 and theta5 = m2 lc2 are positive for a real arm, and
        // the swing-up's region (5.30) and the drawing (l1 = theta3 / theta5) need them.
        check_positive("theta4", theta[3])?;
        check_positive("theta5", theta[4])?;
        check_positive("theta3", theta[2])?;
        check_positive("g", g)?;
        let product = theta[0] * theta[1];
        let theta3_sq = theta[2] * theta[2];
        if product <= theta3_sq {
            return Err(ParamError::NotPositiveDefinite { product, theta3_sq });
        }
        Ok(Self { theta, g })
    }

    /// The thetas of (5.1) from masses, lengths and inertias.
    pub fn from_physical(p: &Physical) -> Result<Self, ParamError> {
        check_positive("m1", p.m1)?;
        check_positive("m2", p.m2)?;
        check_positive("l1", p.l1)?;
        check_positive("l2", p.l2)?;
        check_non_negative("lc1", p.lc1)?;
        check_positive("lc2", p.lc2)?;
        check_positive("i1", p.i1)?;
        check_positive("i2", p.i2)?;
        if p.lc1 > p.l1 {
            return Err(ParamError::CentreBeyondLink {
                lc: "lc1",
                lc_value: p.lc1,
                l: "l1",
                l_value: p.l1,
            });
        }
        if p.lc2 > p.l2 {
            return Err(ParamError::CentreBeyondLink {
                lc: "lc2",
                lc_value: p.lc2,
                l: "l2",
                l_value: p.l2,
            });
        }
        let theta = [
            p.m1 * p.lc1 * p.lc1 + p.m2 * p.l1 * p.l1 + p.i1,
            p.m2 * p.lc2 * p.lc2 + p.i2,
            p.m2 * p.l1 * p.lc2,
            p.m1 * p.lc1 + p.m2 * p.l1,
            p.m2 * p.lc2,
        ];
        Self::new(theta, p.g)
    }

    /// Link lengths for drawing: `l1 = theta3 / theta5` exactly; `l2` as a uniform rod,
    /// `1.5 theta2 / theta5` (docs/physics.md, "The five parameters").
    pub fn default_lengths(&self) -> [f64; 2] {
        let [_, t2, t3, _, t5] = self.theta;
        [t3 / t5, 1.5 * t2 / t5]
    }

    /// Energy at the top, `E_top = (theta4 + theta5) g` (5.16).
    pub fn energy_top(&self) -> f64 {
        (self.theta[3] + self.theta[4]) * self.g
    }

    /// The energies of the four equilibria (5.16): both up, both down, link 1 down with
    /// link 2 up, link 1 up with link 2 down.
    pub fn equilibrium_energies(&self) -> [f64; 4] {
        let [_, _, _, t4, t5] = self.theta;
        let g = self.g;
        [(t4 + t5) * g, -(t4 + t5) * g, (t5 - t4) * g, (t4 - t5) * g]
    }

    /// `c = min(2 theta4 g, 2 theta5 g)`, the half-width of the energy band (5.30) in
    /// which the motion avoids the other equilibria.
    pub fn energy_band(&self) -> f64 {
        (2.0 * self.theta[3] * self.g).min(2.0 * self.theta[4] * self.g)
    }
}
