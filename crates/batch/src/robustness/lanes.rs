//! A protocol's runs in the CPU's vector lanes: each lane runs one run, and a lane
//! whose run has ended (its success under `any`, a divergence, the horizon) takes the
//! next run from the queue, so a group never waits for its longest run. Every run is
//! the one closed-loop step's, as alone (the same bits), and is judged after every
//! step as [`Engine::judge`] judges it.

use std::collections::VecDeque;

use super::Judge;
use super::engine::{Engine, RunRecord, RunSpec};
use crate::simd::{CpuLanes, Group, GroupLanes, Ymm, Zmm};
use pendubot_core::scenario::Setup;
use pendubot_core::sim::Simulation;

/// Steps between two looks at the stop token.
const POLL: u64 = 1 << 12;

/// A lane's run in progress.
struct Slot {
    index: usize,
    judge: Judge,
}

impl Engine {
    /// The runs `specs` (with their setups), in lanes where the CPU has them: grouped
    /// by what a group of lanes must share (the step, the control period, the ideal
    /// loop or a real plant), each group refilled from its queue. The records come in
    /// the order of `specs`.
    pub(crate) fn judge_in_lanes(&self, lanes: CpuLanes, specs: &[RunSpec], setups: &[&Setup]) -> Vec<RunRecord> {
        let sims: Vec<Simulation> = setups.iter().map(|s| s.simulation()).collect();
        // The queues, each in the order of its runs.
        let mut queues: Vec<(Key, Vec<usize>)> = Vec::new();
        for (i, sim) in sims.iter().enumerate() {
            let key = Key::of(sim);
            match queues.iter_mut().find(|(k, _)| *k == key) {
                Some((_, q)) => q.push(i),
                None => queues.push((key, vec![i])),
            }
        }
        let mut records: Vec<Option<RunRecord>> = vec![None; specs.len()];
        for (_, queue) in queues {
            let done = match lanes {
                CpuLanes::Avx2 => self.run_queue::<Ymm>(&sims, specs, queue),
                CpuLanes::Avx512 => self.run_queue::<Zmm>(&sims, specs, queue),
                CpuLanes::Scalar => queue
                    .into_iter()
                    .map(|i| (i, self.judge_alone(specs[i], &sims[i])))
                    .collect(),
            };
            for (i, r) in done {
                records[i] = Some(r);
            }
        }
        // A run the stop left unjudged counts as a failure (the batch then reports the
        // stop, and its records are not used).
        records
            .into_iter()
            .zip(specs)
            .map(|(r, &spec)| {
                r.unwrap_or(RunRecord {
                    spec,
                    success: false,
                    swing_up_time: None,
                    peak_torque: 0.0,
                })
            })
            .collect()
    }

    /// One queue of runs that share a group's keys, the lanes of `L` at a time.
    fn run_queue<L: GroupLanes>(
        &self,
        sims: &[Simulation],
        specs: &[RunSpec],
        queue: Vec<usize>,
    ) -> Vec<(usize, RunRecord)> {
        let mut records = Vec::with_capacity(queue.len());
        let mut queue: VecDeque<usize> = queue.into();
        let horizon = self.protocol().steps();
        let Some(&first) = queue.front() else {
            return records;
        };
        let padded: Vec<Simulation> = (0..L::WIDTH).map(|_| sims[first].clone()).collect();
        let Some(mut group) = Group::<L>::of(&padded) else {
            // Not a group the lanes run: each alone.
            return queue
                .into_iter()
                .map(|i| (i, self.judge_alone(specs[i], &sims[i])))
                .collect();
        };
        let mut slots: Vec<Option<Slot>> = (0..L::WIDTH).map(|_| None).collect();
        for lane in 0..L::WIDTH {
            self.refill(&mut group, &mut slots, lane, &mut queue, sims, specs, &mut records);
        }
        // Whether a lane's state is within the success test's tolerances of the top.
        let success = Judge::new(self.protocol().success);
        let mut steps = 0u64;
        while slots.iter().any(Option::is_some) {
            if steps.is_multiple_of(POLL) && self.stopped() {
                break;
            }
            group.run(1);
            steps += 1;
            for lane in 0..L::WIDTH {
                let Some(slot) = &mut slots[lane] else { continue };
                let run = &group.run;
                let (diverged, ended) = if !run.is_running(lane) {
                    (true, true)
                } else {
                    let steps = run.steps(lane);
                    let inside = success.inside(&run.x.state(lane));
                    let verdict = slot.judge.observe_inside(steps as f64 * run.dt, inside);
                    (false, verdict || steps >= horizon)
                };
                if ended {
                    let peak = group.run.tally.peak_tau.lane(lane);
                    records.push((slot.index, self.record(specs[slot.index], &slot.judge, diverged, peak)));
                    slots[lane] = None;
                    self.refill(&mut group, &mut slots, lane, &mut queue, sims, specs, &mut records);
                }
            }
        }
        records
    }

    /// Lane `lane` takes the next run of the queue that has not ended at its start (a
    /// run judged at t = 0, or one the lanes' law cannot take, is judged here); with
    /// none left, the lane stops.
    #[allow(clippy::too_many_arguments, reason = "the queue's parts, borrowed apart")]
    fn refill<L: GroupLanes>(
        &self,
        group: &mut Group<L>,
        slots: &mut [Option<Slot>],
        lane: usize,
        queue: &mut VecDeque<usize>,
        sims: &[Simulation],
        specs: &[RunSpec],
        records: &mut Vec<(usize, RunRecord)>,
    ) {
        while let Some(index) = queue.pop_front() {
            let sim = &sims[index];
            let mut judge = Judge::new(self.protocol().success);
            if judge.observe(sim.time(), &sim.state()) {
                records.push((index, self.record(specs[index], &judge, false, sim.peak_tau())));
                continue;
            }
            if !group.law.fits(&sim.controller) {
                records.push((index, self.judge_alone(specs[index], sim)));
                continue;
            }
            group.run.put(lane, sim.closed_loop());
            group.law.put(lane, sim.controller.clone());
            slots[lane] = Some(Slot { index, judge });
            return;
        }
        group.run.stop(lane);
    }

    /// A run's record from its judge.
    fn record(&self, spec: RunSpec, judge: &Judge, diverged: bool, peak_torque: f64) -> RunRecord {
        RunRecord {
            spec,
            success: judge.success(diverged),
            swing_up_time: judge.first_inside,
            peak_torque,
        }
    }
}

/// What the runs of one group of lanes share.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    dt: f64,
    period: Option<u64>,
    ideal: bool,
}

impl Key {
    fn of(sim: &Simulation) -> Key {
        Key {
            dt: sim.config.dt,
            period: sim.control_period(),
            ideal: sim.is_ideal(),
        }
    }
}
