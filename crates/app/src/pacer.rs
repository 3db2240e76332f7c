//! Keeping simulated time at the requested pace against the wall clock.

use std::time::Duration;

use super::worker::TimeScale;

/// Keeps simulated time at the requested pace without spiralling: at most `cap`
/// steps a tick; when that is not enough, it drops the debt and says it is behind.
#[derive(Debug, Clone)]
pub(crate) struct Pacer {
    pub(crate) scale: TimeScale,
    pub(crate) cap: u64,
    anchor_wall: Duration,
    anchor_steps: u64,
}

impl Pacer {
    pub(crate) fn new(scale: TimeScale, cap: u64, now: Duration, steps: u64) -> Self {
        Self {
            scale,
            cap,
            anchor_wall: now,
            anchor_steps: steps,
        }
    }

    /// Re-anchors at `now` (after a pause, a reset or a change of scale).
    pub(crate) fn restart(&mut self, now: Duration, steps: u64) {
        self.anchor_wall = now;
        self.anchor_steps = steps;
    }

    /// The steps due at `now`, given the steps done so far; and whether the pace had
    /// to be capped.
    pub(crate) fn due(&mut self, now: Duration, steps_done: u64, dt: f64) -> (u64, bool) {
        match self.scale {
            TimeScale::AsFastAsPossible => (self.cap, false),
            TimeScale::Factor(f) => {
                let sim_elapsed = (now.saturating_sub(self.anchor_wall)).as_secs_f64() * f;
                let target = self.anchor_steps + (sim_elapsed / dt).floor() as u64;
                let due = target.saturating_sub(steps_done);
                if due > self.cap {
                    // Falling behind: run the cap and forget the rest of the debt, so a
                    // slow moment never turns into an ever-growing backlog.
                    self.restart(now, steps_done + self.cap);
                    (self.cap, true)
                } else {
                    (due, false)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::{Pacer, TimeScale};

    #[test]
    fn pacer_keeps_wall_clock_pace() {
        let dt = 1e-3;
        let mut p = Pacer::new(TimeScale::Factor(10.0), 100_000, Duration::ZERO, 0);
        // 0.1 s of wall time at 10x is 1 simulated second: 1000 steps.
        let (due, behind) = p.due(Duration::from_millis(100), 0, dt);
        assert_eq!((due, behind), (1000, false));
        // Having done them, nothing more is due until the clock moves.
        assert_eq!(p.due(Duration::from_millis(100), 1000, dt), (0, false));
        assert_eq!(p.due(Duration::from_millis(150), 1000, dt), (500, false));
        let mut slow = Pacer::new(TimeScale::Factor(0.1), 100_000, Duration::ZERO, 0);
        assert_eq!(slow.due(Duration::from_secs(1), 0, dt), (100, false));
    }

    #[test]
    fn pacer_caps_steps_and_does_not_spiral() {
        let dt = 1e-3;
        let mut p = Pacer::new(TimeScale::Factor(100.0), 5_000, Duration::ZERO, 0);
        // One wall second at 100x asks 100 000 steps: capped, and marked behind.
        assert_eq!(p.due(Duration::from_secs(1), 0, dt), (5_000, true));
        // The debt is dropped: 10 ms later only the new 1 000 steps are due, not 96 000.
        assert_eq!(p.due(Duration::from_millis(1010), 5_000, dt), (1_000, false));
        let mut fast = Pacer::new(TimeScale::AsFastAsPossible, 5_000, Duration::ZERO, 0);
        assert_eq!(fast.due(Duration::from_millis(1), 0, dt), (5_000, false));
    }
}
