use std::sync::Arc;

use nalgebra::{Matrix4, Vector4};

use super::{Controller, EnergySwingUp, LinearBalancer, PflEnergy, PflSwingUp, TrajectoryLaw};
use crate::model::{State, Terms};

/// Which law drives the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// A swing-up law drives the arm.
    Swing,
    /// The balancer holds the arm at the top.
    Balance,
}

impl Mode {
    /// The mode's word, as the CSV's `mode` column and the reports write it.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Swing => "swing",
            Mode::Balance => "balance",
        }
    }
}

/// The swing-up law in use.
#[derive(Debug, Clone, PartialEq)]
pub enum SwingUp {
    /// Fantoni and Lozano's energy law (5.33).
    Energy,
    /// Spong and Block's partial feedback linearization.
    Pfl(PflSwingUp),
    /// The DFKI platform's Energy PFL with its own LQR catch: it decides the mode
    /// itself at every evaluation (the supervisor's box and balancer are not used).
    PflEnergy(PflEnergy),
    /// A reference trajectory tracked from t = 0 (its final point after it ends),
    /// shared between runs.
    Trajectory(Arc<TrajectoryLaw>),
    /// No swing-up torque: the passive pendubot of section 5.3, whose energy is
    /// constant; a balancer, if there is one, still catches the arm.
    None,
}

/// How the balancing gain is chosen (the scenario's `balance.law`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum BalancerChoice {
    /// LQR from the Riccati equation with `Q = diag(q)`, `R = r`.
    Riccati { q: [f64; 4], r: f64 },
    /// The book's printed gains, sign-corrected.
    Book,
    /// No balancer: the swing-up runs for ever.
    None,
}

/// When to hand over to the balancer: every wrapped error component inside its bound
/// (the book's box), and optionally `e^T P e <= level` for the balancer's quadratic
/// Lyapunov function. Optionally also when to give the arm up as lost and swing up
/// again (off in the book, which switches once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwitchRule {
    /// Bounds on `|q1 - pi/2|, |dq1|, |q2|, |dq2|` (angles wrapped).
    pub bounds: [f64; 4],
    /// The balancer's quadratic Lyapunov matrix `P` and the level that `e^T P e` must not
    /// exceed (None: the box alone decides).
    pub lyapunov: Option<(Matrix4<f64>, f64)>,
    /// Re-engaging the swing-up when the balancer has lost the arm (None: never).
    pub lost: Option<LostRule>,
}

/// The balancer has lost the arm when the state leaves a box larger than the switching
/// box, or (optionally) when `e^T P e` exceeds a level. The gap between the two boxes
/// is the hysteresis: after falling back, the supervisor switches again only when the
/// state re-enters the smaller box, so it cannot chatter on an edge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LostRule {
    /// Bounds on `|q1 - pi/2|, |dq1|, |q2|, |dq2|` (angles wrapped), each at least the
    /// switching box's.
    pub bounds: [f64; 4],
    /// `P` and the level above which `e^T P e` counts as lost (None: the box alone decides).
    pub lyapunov: Option<(Matrix4<f64>, f64)>,
}

impl LostRule {
    #[inline]
    pub(crate) fn is_lost(&self, x: &State) -> bool {
        let e = x.error_from_top();
        if e.iter().zip(&self.bounds).any(|(e, b)| e.abs() > *b) {
            return true;
        }
        match &self.lyapunov {
            None => false,
            Some((p, level)) => {
                let e = Vector4::from(e);
                (e.transpose() * p * e)[0] > *level
            }
        }
    }
}

impl SwitchRule {
    /// The book's box: `|q1~| <= 0.2, |dq1| <= 0.2, |q2| <= 0.3, |dq2| <= 0.2`.
    pub(crate) const BOOK_BOX: [f64; 4] = [0.2, 0.2, 0.3, 0.2];

    /// The book's rule: its box, no Lyapunov level, no re-engaging.
    pub const BOOK: SwitchRule = SwitchRule {
        bounds: Self::BOOK_BOX,
        lyapunov: None,
        lost: None,
    };

    #[inline]
    pub(crate) fn inside_box(&self, x: &State) -> bool {
        // The speeds first: they rule out most states without wrapping any angle.
        if x.dq1.abs() > self.bounds[1] || x.dq2.abs() > self.bounds[3] {
            return false;
        }
        x.error_from_top().iter().zip(&self.bounds).all(|(e, b)| e.abs() <= *b)
    }

    /// Whether the rule hands this state to the balancer: inside the box and, where
    /// there is one, below the Lyapunov level.
    #[inline]
    pub fn admits(&self, x: &State) -> bool {
        if !self.inside_box(x) {
            return false;
        }
        match &self.lyapunov {
            None => true,
            Some((p, level)) => {
                let e = Vector4::from(x.error_from_top());
                (e.transpose() * p * e)[0] <= *level
            }
        }
    }
}

/// Swing up until the switching rule admits the state, then balance: for good, as the
/// book does, unless the rule says when the arm is lost (then swing up again).
#[derive(Debug, Clone, PartialEq)]
pub struct Supervisor {
    /// The energy law; always present, since its V (5.21) is reported for any law.
    pub energy: EnergySwingUp,
    /// The swing-up law that drives the arm while swinging.
    pub swing: SwingUp,
    /// The balancer that takes over at the top (None: the swing-up runs for ever).
    pub balancer: Option<LinearBalancer>,
    /// When to hand over to the balancer, and when to give the arm up as lost.
    pub rule: SwitchRule,
    mode: Mode,
}

impl Supervisor {
    /// A supervisor that starts swinging.
    pub fn new(energy: EnergySwingUp, swing: SwingUp, balancer: Option<LinearBalancer>, rule: SwitchRule) -> Self {
        Self {
            energy,
            swing,
            balancer,
            rule,
            mode: Mode::Swing,
        }
    }

    /// Enters the given mode: balancing without a balancer stays swinging.
    pub fn set_mode(&mut self, mode: Mode) {
        self.mode = if self.balancer.is_some() { mode } else { Mode::Swing };
    }
}

impl Controller for Supervisor {
    #[inline(always)]
    fn torque(&self, t: f64, x: &State, terms: &Terms) -> f64 {
        self.torque_and_denominator(t, x, terms).0
    }

    #[inline(always)]
    fn torque_and_denominator(&self, t: f64, x: &State, terms: &Terms) -> (f64, Option<f64>) {
        if self.mode == Mode::Balance
            && let Some(b) = &self.balancer
        {
            return (b.torque(t, x, terms), None);
        }
        match &self.swing {
            SwingUp::Energy => self.energy.torque_and_denominator(t, x, terms),
            SwingUp::Pfl(p) => (p.torque(t, x, terms), None),
            SwingUp::PflEnergy(p) => (p.torque(t, x, terms), None),
            SwingUp::Trajectory(p) => (p.torque(t, x, terms), None),
            SwingUp::None => (0.0, None),
        }
    }

    #[inline(always)]
    fn after_step(&mut self, _t: f64, x: &State) -> bool {
        if let SwingUp::PflEnergy(law) = &self.swing {
            // The mode it reports: whether its LQR has the arm (no latch).
            let mode = if law.catches(x) { Mode::Balance } else { Mode::Swing };
            let changed = mode != self.mode;
            self.mode = mode;
            return changed;
        }
        match self.mode {
            Mode::Swing if self.balancer.is_some() && self.rule.admits(x) => {
                self.mode = Mode::Balance;
                true
            }
            Mode::Balance if self.rule.lost.is_some_and(|lost| lost.is_lost(x)) => {
                self.mode = Mode::Swing;
                true
            }
            Mode::Swing | Mode::Balance => false,
        }
    }

    fn mode(&self) -> Mode {
        self.mode
    }

    #[inline(always)]
    fn denominator(&self, x: &State, terms: &Terms) -> Option<f64> {
        match (self.mode, &self.swing) {
            (Mode::Swing, SwingUp::Energy) => Some(self.energy.denominator(x, terms)),
            _ => None,
        }
    }

    fn lyapunov(&self, x: &State, terms: &Terms) -> f64 {
        self.energy.lyapunov(x, terms.energy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Gains;
    use crate::model::Params;

    #[test]
    fn with_no_swing_up_law_the_motor_is_idle_until_the_balancer_takes_over() {
        let params = Params::BOOK;
        let energy = EnergySwingUp::new(params, Gains::BOOK_SIMULATION);
        let rule = SwitchRule {
            bounds: [0.2, 0.2, 0.3, 0.2],
            lyapunov: None,
            lost: None,
        };
        let mut sup = Supervisor::new(energy, SwingUp::None, Some(LinearBalancer::BOOK), rule);
        let swinging = State::new(0.3, 1.0, -2.0, 0.5);
        assert_eq!(
            sup.torque_and_denominator(0.0, &swinging, &params.terms(&swinging)),
            (0.0, None)
        );
        assert!(!sup.after_step(0.0, &swinging));
        let near_top = State::new(1.6, 0.0, 0.05, 0.0);
        assert!(sup.after_step(0.0, &near_top));
        let terms = params.terms(&near_top);
        let balancing = LinearBalancer::BOOK.torque(0.0, &near_top, &terms);
        assert_ne!(balancing, 0.0);
        assert_eq!(sup.torque(0.0, &near_top, &terms), balancing);
    }
}
