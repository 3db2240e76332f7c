//! The theory's boundary on a map: on a gain map the condition (5.29) that the
//! swing-up law never divides by zero, kD / kE > 2 (theta4 + theta5) g theta1; on a
//! start map the region (5.32), V(0) < kE c^2 / 2, from which |E~| < c for all time.

use super::MapSpec;
use pendubot_core::control::{Condition, EnergySwingUp};
use pendubot_core::model::State;
use pendubot_core::scenario::{Key, Scenario, ScenarioError};

/// Which of the book's conditions a map's boundary draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Theory {
    /// (5.29): the denominator of (5.33) stays positive.
    SingularityFree,
    /// (5.32): the start lies in the region where the energy error stays below c.
    Region,
}

impl Theory {
    pub fn equation(self) -> &'static str {
        match self {
            Theory::SingularityFree => "(5.29)",
            Theory::Region => "(5.32)",
        }
    }

    /// The condition in the book's terms, as it holds.
    pub fn statement(self) -> &'static str {
        match self {
            Theory::SingularityFree => "kD/kE > 2 (theta4 + theta5) g theta1",
            Theory::Region => "V(0) < kE c^2 / 2",
        }
    }
}

/// What an axis of a map changes in the condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Kp,
    Kd,
    Ke,
    /// An index into the state `[q1, dq1, q2, dq2]`.
    State(usize),
}

/// The scenario key of an axis, as the condition sees it. The one place the boundary
/// reads keys: a key the condition does not depend on gives no boundary, never a
/// wrong one.
fn slot(key: Key) -> Option<Slot> {
    Some(match key {
        Key::GainsKp => Slot::Kp,
        Key::GainsKd => Slot::Kd,
        Key::GainsKe => Slot::Ke,
        Key::InitialQ1 => Slot::State(0),
        Key::InitialDq1 => Slot::State(1),
        Key::InitialQ2 => Slot::State(2),
        Key::InitialDq2 => Slot::State(3),
        _ => return None,
    })
}

/// The condition of a map's theory at every point of the map's plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    pub theory: Theory,
    /// The scenario's energy law and start; the axes overwrite what they sweep.
    energy: EnergySwingUp,
    initial: State,
    x: Slot,
    y: Slot,
}

impl Boundary {
    /// The boundary of a gain map ((5.29)) or a start map ((5.32)) of `scenario`;
    /// `None` for any other map, where the book draws no line.
    pub fn of(spec: &MapSpec, scenario: &Scenario) -> Result<Option<Boundary>, ScenarioError> {
        let theory = if spec.is_gain_map() {
            Theory::SingularityFree
        } else if spec.is_start_map() {
            Theory::Region
        } else {
            return Ok(None);
        };
        let (Some(x), Some(y)) = (slot(spec.x.key), slot(spec.y.key)) else {
            return Ok(None);
        };
        let setup = scenario.setup()?;
        Ok(Some(Boundary {
            theory,
            energy: setup.supervisor.energy,
            initial: setup.initial,
            x,
            y,
        }))
    }

    /// The condition at the point `(x, y)` of the map: it holds where `lhs > rhs`.
    pub fn condition(&self, x: f64, y: f64) -> Condition {
        let mut law = self.energy;
        let mut state = self.initial.to_array();
        for (slot, v) in [(self.x, x), (self.y, y)] {
            match slot {
                Slot::Kp => law.gains.kp = v,
                Slot::Kd => law.gains.kd = v,
                Slot::Ke => law.gains.ke = v,
                Slot::State(i) => state[i] = v,
            }
        }
        match self.theory {
            Theory::SingularityFree => law.singularity_free(),
            Theory::Region => law.region(&State::from_array(state)),
        }
    }

    /// `lhs - rhs` at `(x, y)`: positive where the condition holds, zero on the line.
    pub fn margin(&self, x: f64, y: f64) -> f64 {
        let c = self.condition(x, y);
        c.lhs - c.rhs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Axis;

    fn spec(x: &str, y: &str) -> MapSpec {
        MapSpec {
            x: Axis::parse(x).expect("axis"),
            y: Axis::parse(y).expect("axis"),
            width: 4,
            height: 4,
            duration: 1.0,
        }
    }

    fn book_sim() -> Scenario {
        Scenario::preset("book-sim").expect("preset")
    }

    #[test]
    fn a_gain_map_draws_5_29_where_kd_over_ke_is_0_192() {
        let b = Boundary::of(&spec("gains.ke:1:40", "gains.kd:0.1:2"), &book_sim())
            .expect("valid")
            .expect("a gain map has a boundary");
        assert_eq!(b.theory, Theory::SingularityFree);
        // docs/physics.md, (5.29): book-sim's asks kD/kE > 0.192 (0.200 > 0.192, barely).
        let c = b.condition(5.0, 1.0);
        assert!((c.lhs - 0.2).abs() < 1e-12 && (c.rhs - 0.1921).abs() < 5e-4, "{c:?}");
        for ke in [1.0, 5.0, 20.0, 40.0] {
            assert!(b.margin(ke, 0.193 * ke) > 0.0, "ke = {ke}");
            assert!(b.margin(ke, 0.191 * ke) < 0.0, "ke = {ke}");
        }
        // The axes may come in either order.
        let swapped = Boundary::of(&spec("gains.kd:0.1:2", "gains.ke:1:40"), &book_sim())
            .expect("valid")
            .expect("boundary");
        assert_eq!(swapped.margin(1.0, 5.0), b.margin(5.0, 1.0));
    }

    #[test]
    fn a_start_map_draws_the_region_5_32() {
        let b = Boundary::of(
            &spec("initial.q1:-3.1416:3.1416", "initial.q2:-3.1416:3.1416"),
            &book_sim(),
        )
        .expect("valid")
        .expect("a start map has a boundary");
        assert_eq!(b.theory, Theory::Region);
        // docs/physics.md, fact 3: from (0, 0, 0, 0) V(0) = 21.19 breaks V(0) < kE c^2 / 2
        // (c = 1.432, bound 5.13).
        let start = b.condition(0.0, 0.0);
        assert!(
            (start.rhs - 21.19).abs() < 0.01 && (start.lhs - 5.13).abs() < 0.01,
            "{start:?}"
        );
        assert!(b.margin(0.0, 0.0) < 0.0);
        // At the top at rest V = 0: inside.
        let top = b.condition(std::f64::consts::FRAC_PI_2, 0.0);
        assert!(
            top.rhs.abs() < 1e-12 && b.margin(std::f64::consts::FRAC_PI_2, 0.0) > 0.0,
            "{top:?}"
        );
        // Other keys land in their own slots: over (q2, dq1) the scenario's q1 = 0 stays,
        // so (0, 0) is the same start, and dq1 moves V (through kD dq1^2 / 2 and E~).
        let other = Boundary::of(&spec("initial.q2:-1:1", "initial.dq1:-1:1"), &book_sim())
            .expect("valid")
            .expect("boundary");
        assert_eq!(other.condition(0.0, 0.0), start);
        assert_ne!(other.condition(0.0, 0.5), start);
        assert_ne!(other.condition(0.5, 0.0), other.condition(0.0, 0.5));
    }

    #[test]
    fn mixed_maps_have_no_boundary() {
        let b = Boundary::of(&spec("gains.ke:1:40", "initial.q2:-1:1"), &book_sim()).expect("valid");
        assert_eq!(b, None);
    }
}
