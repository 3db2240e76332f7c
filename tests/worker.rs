//! The worker's pacing (with a mock clock), its commands, and trace decimation.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use pendubot_app::worker::{Clock, Command, STEP_CAP, Stopped, TimeScale, Worker};
use pendubot_core::control::Controller;
use pendubot_core::scenario::Scenario;
use pendubot_core::sim::{LEVEL_CAPACITY, Pulse, Sample, Trace};

#[derive(Clone, Default)]
struct MockClock(Arc<AtomicU64>);

impl MockClock {
    fn advance(&self, d: Duration) {
        self.0.fetch_add(d.as_nanos() as u64, Ordering::SeqCst);
    }
}

impl Clock for MockClock {
    fn now(&self) -> Duration {
        Duration::from_nanos(self.0.load(Ordering::SeqCst))
    }
}

/// Waits for a snapshot that satisfies `ok`.
#[track_caller]
fn wait_for(worker: &Worker, ok: impl Fn(&pendubot_app::worker::Snapshot) -> bool) -> pendubot_app::worker::Snapshot {
    for _ in 0..400 {
        if let Some(b) = worker.recv_timeout(Duration::from_millis(50))
            && ok(&b.snapshot)
        {
            return b.snapshot;
        }
    }
    panic!("the worker never reached the expected state");
}

#[test]
fn worker_follows_the_mock_clock_and_delivers_every_sample() {
    let clock = MockClock::default();
    let scenario = Scenario::preset("book-sim").expect("preset");
    let worker = Worker::spawn_with_clock(scenario, TimeScale::Factor(2.0), true, clock.clone()).expect("worker");
    // The first batch (t = 0) comes before the clock moves.
    let first = worker.recv_timeout(Duration::from_secs(5)).expect("a first batch");
    let mut samples = first.samples.len();
    let mut last_t = first.samples.last().map(|s| s.t).unwrap_or(-1.0);
    clock.advance(Duration::from_millis(500));
    // 0.5 s of wall time at 2x: simulated time reaches exactly 1 s and stops there.
    for _ in 0..400 {
        if let Some(b) = worker.recv_timeout(Duration::from_millis(50)) {
            for s in &b.samples {
                assert!(s.t > last_t, "samples in order");
                last_t = s.t;
            }
            samples += b.samples.len();
            if b.snapshot.sample.t >= 1.0 - 1e-9 {
                break;
            }
        }
    }
    assert_eq!(samples, 1001, "t = 0 and every step to 1 s");
    std::thread::sleep(Duration::from_millis(50));
    let later: usize = worker.drain().iter().map(|b| b.samples.len()).sum();
    assert_eq!(later, 0, "no steps beyond the clock");
}

#[test]
fn worker_commands_act_on_the_running_simulation() {
    let clock = MockClock::default();
    let scenario = Scenario::preset("book-sim").expect("preset");
    let worker =
        Worker::spawn_with_clock(scenario.clone(), TimeScale::Factor(1.0), false, clock.clone()).expect("worker");
    let s = wait_for(&worker, |s| !s.running);
    assert_eq!(s.sample.t, 0.0);
    worker.send(Command::Step(3));
    let s = wait_for(&worker, |s| s.sample.t > 0.0);
    assert!((s.sample.t - 0.003).abs() < 1e-12);
    // A gain change acts at once and keeps the state.
    let mut changed = scenario.clone();
    changed.gains.ke = 32.0;
    worker.send(Command::Update(Box::new(changed.clone())));
    let s = wait_for(&worker, |s| s.gains.ke == 32.0);
    assert!((s.sample.t - 0.003).abs() < 1e-12, "not reset by a gain change");
    // A new initial state resets.
    changed.initial.q1 = 0.5;
    worker.send(Command::Update(Box::new(changed)));
    let s = wait_for(&worker, |s| s.generation == 1);
    assert_eq!(s.sample.t, 0.0);
    assert_eq!(s.sample.state.q1, 0.5);
    worker.send(Command::Play);
    let _ = wait_for(&worker, |s| s.running);
    clock.advance(Duration::from_millis(20));
    let s = wait_for(&worker, |s| s.running && s.sample.t >= 0.02 - 1e-9);
    assert!(s.sample.t < 0.021);
    worker.send(Command::Pause);
    let _ = wait_for(&worker, |s| !s.running);
}

#[test]
fn worker_reports_divergence_and_recovers_on_reset() {
    let mut scenario = Scenario::preset("book-experiment").expect("preset");
    // Start beyond the runaway speed: the first step diverges, whatever the law does
    // (a singular law's blow-up is chaotic, so it makes no dependable test).
    scenario.set("initial.dq2=2000").expect("dq2");
    scenario.set("balance.law=none").expect("law");
    let worker = Worker::spawn(scenario, TimeScale::AsFastAsPossible, true).expect("worker");
    let s = wait_for(&worker, |s| s.stopped.is_some());
    assert!(matches!(s.stopped, Some(Stopped::Diverged(_))), "{:?}", s.stopped);
    let why = s.stopped.as_ref().map(ToString::to_string).unwrap_or_default();
    assert!(why.starts_with("The simulation diverged: "), "{why}");
    assert!(!s.running);
    worker.send(Command::Reset);
    let s = wait_for(&worker, |s| s.generation == 1);
    assert!(s.stopped.is_none());
    drop(worker); // joins the thread: no hang on shutdown
}

#[test]
fn pacing_cap_is_far_above_100x_at_app_tick() {
    // The worker ticks every 4 ms; 100x at 1 ms steps is 400 steps a tick.
    const { assert!(STEP_CAP >= 400) };
}

/// A deterministic pseudo-random sequence.
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
}

#[test]
fn decimation_keeps_every_extreme() {
    let dt = 1e-3;
    let n = 3 * LEVEL_CAPACITY * 8 + 123; // far beyond level 0's ring
    let mut trace = Trace::new(0.0, dt);
    let mut raw = Vec::with_capacity(n);
    let mut seed = 7;
    for i in 0..n {
        let mut v = (i as f64 * 0.01).sin() + 0.1 * lcg(&mut seed);
        // Isolated spikes, one sample wide.
        if i % 9_973 == 0 {
            v = if i % 2 == 0 {
                5.0 + lcg(&mut seed)
            } else {
                -5.0 - lcg(&mut seed)
            };
        }
        let v = v as f32 as f64;
        raw.push(v);
        trace.push(v);
    }
    let t_end = (n - 1) as f64 * dt;
    for (from, to, columns) in [
        (t_end - 10.0, t_end, 800),
        (t_end - 100.0, t_end, 1200),
        (0.0, t_end, 500),
        (0.0, t_end, 3000),
    ] {
        let d = trace.decimate(from, to, columns);
        assert!(
            d.points.len() <= 2 * columns + 2,
            "{} points for {columns} columns",
            d.points.len()
        );
        assert!(d.points.len() >= columns, "about two points per column");
        let values: Vec<f64> = d.points.iter().map(|p| p[1]).collect();
        let i0 = (from / dt).floor().max(0.0) as usize;
        // Every spike in view survives, exactly.
        let mut spikes = 0;
        for i in (i0..n).filter(|i| i % 9_973 == 0) {
            // Skip spikes in a column only partly in view at the start.
            if (i as f64 * dt) < from + (to - from) / columns as f64 {
                continue;
            }
            spikes += 1;
            assert!(
                values.contains(&raw[i]),
                "spike at sample {i} ({}) lost in view {from}..{to}",
                raw[i]
            );
        }
        assert!(spikes > 0);
        // Nothing is invented: every point is a raw value at its time.
        for p in &d.points {
            let i = (p[0] / dt).round() as usize;
            let block = 1usize << d.level;
            let window = &raw[i..(i + block).min(n)];
            assert!(window.contains(&p[1]), "point {p:?} is not a raw value of its block");
        }
        // The global extremes in view are there.
        let max = raw[i0..].iter().cloned().fold(f64::MIN, f64::max);
        let min = raw[i0..].iter().cloned().fold(f64::MAX, f64::min);
        assert!(values.contains(&max) && values.contains(&min));
    }
}

#[test]
fn trace_memory_is_bounded() {
    let mut trace = Trace::new(0.0, 1e-3);
    for i in 0..5_000_000u64 {
        trace.push((i % 1000) as f64);
    }
    assert!(trace.levels() <= 24, "{} levels", trace.levels());
    assert_eq!(trace.len(), 5_000_000);
}

/// Min and max of each of the seven traces over the whole run, per column.
fn columns(traces: &pendubot_core::sim::TraceSet, columns: usize) -> Vec<Vec<(f64, f64)>> {
    let t_end = traces.last_time();
    [
        &traces.energy_error,
        &traces.lyapunov,
        &traces.tau,
        &traces.q1,
        &traces.q2,
        &traces.dq1,
        &traces.dq2,
    ]
    .iter()
    .map(|trace| {
        trace
            .decimate(0.0, t_end, columns)
            .points
            .chunks(2)
            .map(|pair| {
                pair.iter()
                    .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])))
            })
            .collect()
    })
    .collect()
}

#[test]
fn a_consumer_that_stops_reading_finds_bounded_memory_and_every_extreme() {
    use pendubot_app::backlog::HELD_RAW;
    use pendubot_app::ui::ViewData;
    use pendubot_app::worker::HELD_LIMIT_BYTES;
    use pendubot_core::sim::TraceSet;
    let scenario = Scenario::preset("book-sim").expect("preset");
    let dt = scenario.sim.dt;
    // 10 minutes of simulated time, far more than a held batch keeps raw (the window
    // minimized at 100x produces this in 6 s). As fast as possible: no waiting on a clock.
    let steps = (600.0 / dt) as u64;
    assert!(steps > 4 * HELD_RAW as u64);
    let worker = Worker::spawn(scenario.clone(), TimeScale::AsFastAsPossible, true).expect("worker");
    let start = std::time::Instant::now();
    let mut most = 0;
    loop {
        let held = worker.held();
        most = most.max(held.bytes);
        assert!(
            held.bytes as usize <= HELD_LIMIT_BYTES,
            "{held:?} beyond the bound of {HELD_LIMIT_BYTES} bytes"
        );
        assert!(held.samples as usize <= 2 * HELD_RAW + STEP_CAP as usize, "{held:?}");
        if held.steps >= steps {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "the worker is too slow: {held:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    worker.send(Command::Pause);
    assert!(most > 0);
    // Read again: everything, until a paused snapshot with nothing after it.
    let lengths = scenario.setup().expect("setup").model.lengths;
    let mut view = ViewData::new(dt, lengths);
    let mut folded = 0;
    loop {
        let b = worker.recv_timeout(Duration::from_secs(10)).expect("a batch");
        let done = !b.snapshot.running && b.samples.is_empty() && b.gap.is_none();
        folded += b.gap.as_ref().map_or(0, |g| g.steps());
        view.ingest(b);
        if done {
            break;
        }
    }
    assert!(folded > 0, "the backlog was folded into extremes");
    assert_eq!(worker.held().steps, 0, "nothing held once read");
    let n = view.traces.q1.len();
    assert!(n > steps, "every step arrived: {n}");
    // The same run, every sample pushed raw.
    let mut sim = scenario.setup().expect("setup").simulation();
    let mut reference = TraceSet::new(dt);
    // The true range of every trace, as the traces keep values (f32).
    let mut range = [(f64::MAX, f64::MIN); 7];
    let mut take = |s: &pendubot_core::sim::Sample, reference: &mut TraceSet| {
        reference.push(s);
        for (r, v) in range.iter_mut().zip([
            s.energy_error,
            s.lyapunov,
            s.tau,
            s.state.q1,
            s.state.q2,
            s.state.dq1,
            s.state.dq2,
        ]) {
            let v = v as f32 as f64;
            *r = (r.0.min(v), r.1.max(v));
        }
    };
    take(&sim.sample(), &mut reference);
    for _ in 1..n {
        sim.step().expect("book-sim does not diverge");
        take(&sim.sample(), &mut reference);
    }
    assert_eq!(reference.q1.len(), n);
    for cols in [1, 64, 1000] {
        let (got, want) = (columns(&view.traces, cols), columns(&reference, cols));
        for (trace, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g.len(), w.len(), "trace {trace}, {cols} columns");
            for (c, (g, w)) in g.iter().zip(w).enumerate() {
                // No extreme is lost: each column spans at least what the raw run has.
                assert!(
                    g.0 <= w.0 && g.1 >= w.1,
                    "trace {trace}, column {c} of {cols}: {g:?} does not cover {w:?}"
                );
            }
            // And nothing beyond the run's own range is invented.
            let (lo, hi) = range[trace];
            assert!(
                g.iter().all(|c| c.0 >= lo && c.1 <= hi),
                "trace {trace}: beyond {lo}..{hi}"
            );
        }
    }
}

#[test]
fn an_invalid_scenario_is_refused_in_words_and_the_run_goes_on() {
    let clock = MockClock::default();
    let scenario = Scenario::preset("book-sim").expect("preset");
    let worker = Worker::spawn_with_clock(scenario.clone(), TimeScale::Factor(1.0), false, clock).expect("worker");
    worker.send(Command::Step(5));
    let s = wait_for(&worker, |s| s.sample.t > 0.004);
    let mut bad = scenario.clone();
    bad.sim.dt = -1.0;
    worker.send(Command::Update(Box::new(bad.clone())));
    let s2 = wait_for(&worker, |s| s.refused.is_some());
    let why = s2.refused.clone().unwrap_or_default();
    assert!(why.starts_with("The change was not applied: "), "{why}");
    assert!(why.contains("dt"), "names the key: {why}");
    assert_eq!(s2.sample.t, s.sample.t, "the run goes on unchanged");
    assert_eq!(s2.generation, s.generation);
    worker.send(Command::Load(Box::new(bad)));
    let s3 = wait_for(&worker, |s| {
        s.refused.as_deref().is_some_and(|r| r.contains("not loaded"))
    });
    assert_eq!(s3.generation, s.generation, "not reset");
    // A valid change clears the refusal.
    worker.send(Command::Update(Box::new(scenario)));
    wait_for(&worker, |s| s.refused.is_none());
}

/// Runs `n` steps of `sim`.
fn steps(sim: &mut pendubot_core::sim::Simulation, n: u64) {
    for _ in 0..n {
        sim.step().expect("no divergence");
    }
}

/// The worker, paused on `scenario` under a clock that never moves: only `Step`s run.
fn paused(scenario: &Scenario) -> Worker {
    Worker::spawn_with_clock(scenario.clone(), TimeScale::Factor(1.0), false, MockClock::default()).expect("worker")
}

#[test]
fn an_update_of_the_plant_acts_at_once_without_a_reset() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let worker = paused(&scenario);
    worker.send(Command::Step(300));
    let _ = wait_for(&worker, |s| (s.sample.t - 0.3).abs() < 1e-9);
    // A heavier link 2 and a noisy speed sensor, from t = 0.3 s on.
    let mut changed = scenario.clone();
    changed.set("plant.scale.theta5=1.1").expect("scale");
    changed.set("sensor.noise_dq1=0.05").expect("noise");
    worker.send(Command::Update(Box::new(changed.clone())));
    worker.send(Command::Step(200));
    let s = wait_for(&worker, |s| (s.sample.t - 0.5).abs() < 1e-9);
    assert_eq!(s.generation, 0, "not reset");
    assert!(s.sample.measured.is_some(), "the controller reads its sensor now");
    // Exactly the run that changed its plant at 0.3 s, keeping its state.
    let mut sim = scenario.setup().expect("setup").simulation();
    steps(&mut sim, 300);
    let mut ideal = sim.clone();
    let new = changed.setup().expect("setup");
    let mut supervisor = new.supervisor.clone();
    supervisor.set_mode(sim.controller.mode());
    sim.set_plant(new.model, new.control_params, new.hardware);
    sim.controller = supervisor;
    steps(&mut sim, 200);
    assert_eq!(s.sample.state, sim.state());
    // And not the run that kept its ideal plant.
    steps(&mut ideal, 200);
    assert!(
        (s.sample.state.dq2 - ideal.state().dq2).abs() > 1e-6,
        "{:?} vs {:?}",
        s.sample.state,
        ideal.state()
    );
}

#[test]
fn a_kick_adds_a_pulse_that_changes_the_run_and_a_reset_drops_it() {
    use pendubot_app::worker::KICK_LEAD;
    use pendubot_core::sim::{Joint, Pulse};
    let scenario = Scenario::preset("book-sim").expect("preset");
    let worker = paused(&scenario);
    worker.send(Command::Step(100));
    let _ = wait_for(&worker, |s| (s.sample.t - 0.1).abs() < 1e-9);
    worker.send(Command::Kick {
        joint: Joint::Elbow,
        amplitude: 0.2,
        width: 0.05,
    });
    let s = wait_for(&worker, |s| !s.pulses.is_empty());
    let mut sim = scenario.setup().expect("setup").simulation();
    steps(&mut sim, 100);
    let mut calm = sim.clone();
    let pulse = Pulse {
        joint: Joint::Elbow,
        t: sim.time() + KICK_LEAD * 0.05,
        width: 0.05,
        amplitude: 0.2,
    };
    assert_eq!(s.pulses, vec![pulse], "centred {KICK_LEAD} widths after now");
    // An update (a gain) keeps the kick.
    let mut changed = scenario.clone();
    changed.gains.kp = 1.5;
    worker.send(Command::Update(Box::new(changed.clone())));
    worker.send(Command::Step(400));
    let s = wait_for(&worker, |s| (s.sample.t - 0.5).abs() < 1e-9);
    assert_eq!((s.generation, s.pulses.len()), (0, 1));
    sim.add_pulse(pulse);
    sim.controller.energy.gains.kp = 1.5;
    steps(&mut sim, 400);
    assert_eq!(s.sample.state, sim.state(), "the kicked run");
    calm.controller.energy.gains.kp = 1.5;
    steps(&mut calm, 400);
    assert!(
        (s.sample.state.dq2 - calm.state().dq2).abs() > 0.1,
        "the kick moved link 2: {:?} vs {:?}",
        s.sample.state,
        calm.state()
    );
    // A reset drops it: the run is the fresh one again.
    worker.send(Command::Reset);
    worker.send(Command::Step(500));
    let s = wait_for(&worker, |s| s.generation == 1 && (s.sample.t - 0.5).abs() < 1e-9);
    assert!(s.pulses.is_empty());
    let mut fresh = changed.setup().expect("setup").simulation();
    steps(&mut fresh, 500);
    assert_eq!(s.sample.state, fresh.state());
    // A kick that is no pulse is refused in words.
    worker.send(Command::Kick {
        joint: Joint::Shoulder,
        amplitude: f64::NAN,
        width: 0.05,
    });
    let s = wait_for(&worker, |s| s.refused.is_some());
    assert!(s.pulses.is_empty());
    assert!(
        s.refused
            .as_deref()
            .is_some_and(|r| r.starts_with("The kick was not applied")),
        "{:?}",
        s.refused
    );
}

/// Every sample of the main run and of the compared one, from batches of the
/// generation `generation` on, until the main run reaches `t_end`.
fn both_lanes(worker: &Worker, generation: u64, t_end: f64) -> (Vec<Sample>, Vec<Sample>) {
    let (mut main, mut other) = (Vec::new(), Vec::new());
    for _ in 0..400 {
        let Some(b) = worker.recv_timeout(Duration::from_millis(50)) else {
            continue;
        };
        if b.snapshot.generation < generation {
            continue;
        }
        main.extend(b.samples);
        if let Some(c) = b.compare {
            assert_eq!(
                c.snapshot.generation, b.snapshot.generation,
                "one clock, one generation"
            );
            other.extend(c.samples);
        }
        if main.last().is_some_and(|s| s.t >= t_end - 1e-9) {
            return (main, other);
        }
    }
    panic!("the worker never reached t = {t_end}");
}

/// The same samples, bit for bit; else the first that differs.
#[track_caller]
fn same_run(what: &str, got: &[Sample], want: &[Sample]) {
    assert_eq!(got.len(), want.len(), "{what}: samples");
    if let Some((i, (a, b))) = got.iter().zip(want).enumerate().find(|(_, (a, b))| a != b) {
        panic!("{what}: sample {i} differs:\n{a:?}\n{b:?}");
    }
}

/// `scenario` run alone for `n` steps, each kick given after its number of steps (as
/// the worker gives it): every sample from t = 0.
fn solo(scenario: &Scenario, n: u64, kicks: &[(u64, Pulse)]) -> Vec<Sample> {
    let mut sim = scenario.setup().expect("setup").simulation();
    let mut out = vec![sim.sample()];
    for i in 0..n {
        for (_, k) in kicks.iter().filter(|(at, _)| *at == i) {
            sim.add_pulse(*k);
        }
        sim.step().expect("no divergence");
        out.push(sim.sample());
    }
    out
}

#[test]
fn a_compared_run_steps_in_lockstep_and_each_run_is_its_solo_run() {
    use pendubot_app::worker::KICK_LEAD;
    use pendubot_core::sim::Joint;
    let scenario = Scenario::preset("book-sim").expect("preset");
    let mut pfl = scenario.clone();
    pfl.set("swing.law=pfl").expect("law");
    let worker = paused(&scenario);
    worker.send(Command::Step(50));
    let _ = wait_for(&worker, |s| (s.sample.t - 0.05).abs() < 1e-9);
    // Starting a comparison restarts both from t = 0.
    worker.send(Command::Compare(Some(Box::new(pfl.clone()))));
    worker.send(Command::Step(300));
    // A kick reaches both at the same moment.
    worker.send(Command::Kick {
        joint: Joint::Elbow,
        amplitude: 0.2,
        width: 0.05,
    });
    worker.send(Command::Step(900));
    let (main, other) = both_lanes(&worker, 1, 1.2);
    let kick = Pulse {
        joint: Joint::Elbow,
        t: 0.3 + KICK_LEAD * 0.05,
        width: 0.05,
        amplitude: 0.2,
    };
    assert_eq!(main.len(), 1201, "t = 0 and 1200 steps");
    let times = |v: &[Sample]| v.iter().map(|s| s.t.to_bits()).collect::<Vec<_>>();
    assert_eq!(times(&main), times(&other), "the same times, step for step");
    // Bit for bit the runs alone (the kick's time is the same expression of 300 steps).
    let kick = Pulse {
        t: solo(&scenario, 300, &[])[300].t + KICK_LEAD * 0.05,
        ..kick
    };
    same_run("the main run", &main, &solo(&scenario, 1200, &[(300, kick)]));
    same_run("the compared run", &other, &solo(&pfl, 1200, &[(300, kick)]));
    assert_ne!(main[1200].state, other[1200].state, "two different laws");
    // Ended: the batches carry the main run only, which goes on.
    worker.send(Command::Compare(None));
    worker.send(Command::Step(10));
    let b = (0..100)
        .find_map(|_| {
            worker
                .recv_timeout(Duration::from_millis(50))
                .filter(|b| (b.snapshot.sample.t - 1.21).abs() < 1e-9)
        })
        .expect("the main run goes on");
    assert!(b.compare.is_none());
}

#[test]
fn a_compared_scenario_on_another_clock_is_refused_in_words() {
    let scenario = Scenario::preset("book-sim").expect("preset");
    let mut other = scenario.clone();
    other.set("sim.dt=0.002").expect("dt");
    let worker = paused(&scenario);
    worker.send(Command::Compare(Some(Box::new(other))));
    let s = wait_for(&worker, |s| s.refused.is_some());
    let why = s.refused.unwrap_or_default();
    assert!(
        why.starts_with("The comparison was not started:") && why.contains("sim.dt"),
        "{why}"
    );
    assert_eq!(s.generation, 0, "the main run goes on unchanged");
}
