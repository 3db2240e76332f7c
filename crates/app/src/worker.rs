//! The worker thread that owns a running simulation. The UI sends [`Command`]s over a
//! bounded channel and receives [`Batch`]es of samples with a [`Snapshot`]; it never
//! touches the integrator's state, and no lock is shared.

use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use super::backlog::{Extremes, GAP_BLOCKS, Gap, HELD_RAW};
use super::compare::{Companion, check_pair, run_steps};
use super::pacer::Pacer;
use pendubot_core::control::{Controller, Gains};
use pendubot_core::model::State;
use pendubot_core::scenario::{Scenario, ScenarioError, Setup};
use pendubot_core::sim::{Divergence, Joint, Pulse, Sample, Simulation};

/// How fast simulated time runs against the wall clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeScale {
    /// Simulated seconds per wall second (0.1 to 100 in the app).
    Factor(f64),
    /// As many steps as the cap allows, every tick.
    AsFastAsPossible,
}

/// What the UI asks of the worker.
#[derive(Debug, Clone)]
pub enum Command {
    /// A new scenario: rebuild and start again from its initial state.
    Load(Box<Scenario>),
    /// Changed gains, balancer, switching rule, limits, plant, sensors, motor: they act
    /// on the running simulation at once (the kicks given so far stay). A changed
    /// initial state or step resets it.
    Update(Box<Scenario>),
    /// A torque pulse on `joint` (Gaussian in time: peak `amplitude` N m, standard
    /// deviation `width` s), centred [`KICK_LEAD`] widths after the simulated time now,
    /// so that it starts smoothly. A reset drops it.
    Kick {
        joint: Joint,
        amplitude: f64,
        width: f64,
    },
    Play,
    Pause,
    /// Advance this many steps (when paused: single step).
    Step(u64),
    Reset,
    SetTimeScale(TimeScale),
    /// Runs this scenario beside the main one, both from their initial states again
    /// and in lockstep (it must step at the same `sim.dt`); `None` ends the comparison.
    /// Kicks go to both; `Update` changes the main one only.
    Compare(Option<Box<Scenario>>),
    /// Pause once simulated time reaches this (s), on the step that reaches it; None
    /// cancels. A `Load` or `Reset` cancels it too. (A lesson step's `to`.)
    PauseAt(Option<f64>),
    Shutdown,
}

/// The state of the worker as the UI shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Increments on every reset, so the UI knows to clear its traces.
    pub generation: u64,
    pub sample: Sample,
    pub running: bool,
    pub(crate) time_scale: TimeScale,
    /// Simulated seconds per wall second over the last half second.
    pub(crate) real_time_factor: f64,
    /// The worker could not keep the requested pace (capped steps per tick).
    pub(crate) behind: bool,
    pub(crate) switched: Option<(f64, State)>,
    pub(crate) peak_tau: f64,
    pub(crate) min_denominator: f64,
    /// The denominator of (5.33) now (None when the energy law is not active).
    pub(crate) denominator_now: Option<f64>,
    /// The gains the running controller uses.
    pub gains: Gains,
    pub dt: f64,
    /// Why the run stopped, if it did.
    pub stopped: Option<Stopped>,
    /// The last `Load`, `Update` or `Kick` the worker refused, in words (cleared by
    /// the next `Load` or `Update` it accepts): the simulation goes on as it was.
    pub refused: Option<String>,
    /// The disturbance pulses of the run: the scenario's and the kicks given.
    pub pulses: Vec<Pulse>,
    /// How often the balancer lost the arm and the swing-up took over again.
    pub(crate) reswings: u32,
}

impl Snapshot {
    /// `sim` as it stands, not running: what the headless path shows. The worker
    /// fills in its own run state over this.
    pub(crate) fn of(sim: &Simulation) -> Snapshot {
        let state = sim.state();
        let terms = sim.model.params.terms(&state);
        Snapshot {
            generation: 0,
            sample: sim.sample(),
            running: false,
            time_scale: TimeScale::Factor(1.0),
            real_time_factor: 0.0,
            behind: false,
            switched: sim.switched(),
            peak_tau: sim.peak_tau(),
            min_denominator: sim.min_denominator(),
            // None while balancing or under PFL (the supervisor knows its mode).
            denominator_now: sim.controller.denominator(&state, &terms),
            gains: sim.controller.energy.gains,
            dt: sim.config.dt,
            stopped: sim.diverged().cloned().map(Stopped::Diverged),
            refused: None,
            pulses: sim.hardware().pulses.clone(),
            reswings: sim.reswings(),
        }
    }
}

/// Why a run stopped before its end.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Stopped {
    #[error("The simulation diverged: {0}.")]
    Diverged(Divergence),
    /// A panic inside the step, caught by the worker.
    #[error("The simulation crashed: {message}.")]
    Crashed { message: String },
}

/// Samples since the last batch, every step (the oldest folded into `gap` when the
/// consumer fell behind), and the snapshot after them.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Steps before `samples`, known only by their extremes (None when none).
    pub gap: Option<Gap>,
    pub samples: Vec<Sample>,
    pub snapshot: Snapshot,
    /// The compared run's samples over the same steps, and its snapshot (None when
    /// nothing is compared).
    pub compare: Option<Box<Batch>>,
}

impl Batch {
    fn empty(snapshot: Snapshot) -> Batch {
        Batch {
            gap: None,
            samples: Vec::new(),
            snapshot,
            compare: None,
        }
    }

    /// Folds the oldest samples into the gap once more than `2 HELD_RAW` are held.
    fn bound(&mut self) {
        if let Some(c) = &mut self.compare {
            c.bound();
        }
        if self.samples.len() <= 2 * HELD_RAW {
            return;
        }
        let fold = self.samples.len() - HELD_RAW;
        let gap = self.gap.get_or_insert_with(|| Gap::new(self.samples[0].t));
        for s in self.samples.drain(..fold) {
            gap.push(&s);
        }
    }

    /// Bytes this batch holds (its allocations), for [`Worker::held`].
    pub(crate) fn bytes(&self) -> usize {
        self.samples.capacity() * std::mem::size_of::<Sample>()
            + self.gap.as_ref().map_or(0, |g| {
                g.blocks.capacity() * std::mem::size_of::<(Extremes, u64)>()
                    + g.modes.capacity() * std::mem::size_of::<(f64, pendubot_core::control::Mode)>()
            })
            + self.compare.as_ref().map_or(0, |c| c.bytes())
    }
}

/// What the worker holds for a consumer that has not read it (a full channel).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Held {
    /// Steps held, raw and folded.
    pub steps: u64,
    /// Raw samples held.
    pub samples: u64,
    /// Bytes of the held batch.
    pub bytes: u64,
}

/// The most a held batch can take: `2 HELD_RAW` samples plus one tick's worth (the
/// allocation may round that up to a power of two) and a full gap with its mode
/// changes; a comparison holds twice this.
pub const HELD_LIMIT_BYTES: usize = (2 * (2 * HELD_RAW + STEP_CAP as usize)).next_power_of_two()
    * std::mem::size_of::<Sample>()
    + 2 * (GAP_BLOCKS + 1) * std::mem::size_of::<(Extremes, u64)>()
    + 2 * (GAP_BLOCKS + 1).next_power_of_two() * std::mem::size_of::<(f64, pendubot_core::control::Mode)>();

#[derive(Default)]
struct HeldCounters {
    steps: AtomicU64,
    samples: AtomicU64,
    bytes: AtomicU64,
}

impl HeldCounters {
    fn publish(&self, held: Option<&Batch>) {
        let (steps, samples, bytes) = held.map_or((0, 0, 0), |b| {
            let gap = b.gap.as_ref().map_or(0, Gap::steps);
            (gap + b.samples.len() as u64, b.samples.len() as u64, b.bytes() as u64)
        });
        self.steps.store(steps, Ordering::Relaxed);
        self.samples.store(samples, Ordering::Relaxed);
        self.bytes.store(bytes, Ordering::Relaxed);
    }
}

/// A source of wall-clock time (mocked in tests).
pub trait Clock: Send + 'static {
    fn now(&self) -> Duration;
}

/// The real clock.
pub(crate) struct SystemClock(Instant);

impl SystemClock {
    pub(crate) fn new() -> Self {
        Self(Instant::now())
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> Duration {
        self.0.elapsed()
    }
}

/// The handle the UI holds.
pub struct Worker {
    commands: SyncSender<Command>,
    batches: Receiver<Batch>,
    thread: Option<JoinHandle<()>>,
    held: Arc<HeldCounters>,
}

/// The worker thread is gone: it panicked outside a step, or could not go on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the simulation thread has stopped ({0}); restart the app to simulate again")]
pub(crate) struct WorkerGone(pub String);

/// Steps per tick at most; at the app's ~4 ms ticks this allows far beyond 100x.
pub const STEP_CAP: u64 = 20_000;
/// A kick is centred this many widths after the moment it is given: its torque
/// starts at exp(-8) = 3e-4 of its peak, not with a jump.
pub const KICK_LEAD: f64 = 4.0;
const TICK: Duration = Duration::from_millis(4);

impl Worker {
    /// Starts a worker on `scenario`, running at `scale`.
    pub fn spawn(scenario: Scenario, scale: TimeScale, running: bool) -> Result<Worker, ScenarioError> {
        Self::spawn_with_clock(scenario, scale, running, SystemClock::new())
    }

    pub fn spawn_with_clock(
        scenario: Scenario,
        scale: TimeScale,
        running: bool,
        clock: impl Clock,
    ) -> Result<Worker, ScenarioError> {
        let setup = scenario.setup()?;
        let (cmd_tx, cmd_rx) = sync_channel::<Command>(64);
        let (batch_tx, batch_rx) = sync_channel::<Batch>(8);
        let held = Arc::new(HeldCounters::default());
        let counters = held.clone();
        let thread = std::thread::Builder::new()
            .name("pendubot-sim".into())
            .spawn(move || {
                let mut state = WorkerState::new(scenario, setup, scale, running, clock);
                state.run(cmd_rx, batch_tx, &counters);
            })
            .map_err(|e| ScenarioError::Invalid {
                key: "worker".into(),
                message: format!("cannot start the simulation thread: {e}"),
            })?;
        Ok(Worker {
            commands: cmd_tx,
            batches: batch_rx,
            thread: Some(thread),
            held,
        })
    }

    /// Sends a command; false if the worker has gone.
    pub fn send(&self, command: Command) -> bool {
        self.commands.send(command).is_ok()
    }

    /// Every batch waiting, without blocking.
    pub fn drain(&self) -> Vec<Batch> {
        self.batches.try_iter().collect()
    }

    /// Waits up to `timeout` for one batch.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Batch> {
        self.batches.recv_timeout(timeout).ok()
    }

    /// What the worker holds that the consumer has not taken (bounded: at most
    /// [`HELD_LIMIT_BYTES`]).
    pub fn held(&self) -> Held {
        Held {
            steps: self.held.steps.load(Ordering::Relaxed),
            samples: self.held.samples.load(Ordering::Relaxed),
            bytes: self.held.bytes.load(Ordering::Relaxed),
        }
    }

    /// Whether the thread is still there; when it is gone, why (its panic, if any).
    /// Batches it sent before it went can still be drained.
    pub(crate) fn check(&mut self) -> Result<(), WorkerGone> {
        match &self.thread {
            Some(t) if !t.is_finished() => Ok(()),
            Some(_) => {
                let why = match self.thread.take().map(JoinHandle::join) {
                    Some(Err(p)) => format!("it panicked: {}", panic_message(p.as_ref())),
                    _ => "it ended".to_string(),
                };
                Err(WorkerGone(why))
            }
            None => Err(WorkerGone("it ended".to_string())),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        #[expect(
            clippy::let_underscore_must_use,
            reason = "a worker gone already needs no stopping; the join below says how it ended"
        )]
        let _ = self.commands.send(Command::Shutdown);
        // Unblock a worker waiting to deliver a batch.
        while self.batches.try_recv().is_ok() {}
        if let Some(t) = self.thread.take()
            && let Err(p) = t.join()
        {
            log::error!("the simulation thread panicked: {}", panic_message(p.as_ref()));
        }
    }
}

struct WorkerState<C: Clock> {
    scenario: Scenario,
    setup: Setup,
    sim: Simulation,
    generation: u64,
    running: bool,
    pacer: Pacer,
    clock: C,
    pending: Vec<Sample>,
    /// The kicks given since the last reset (they stay through an `Update`).
    kicks: Vec<Pulse>,
    stopped: Option<Stopped>,
    refused: Option<String>,
    behind: bool,
    rate_window: (Duration, f64),
    real_time_factor: f64,
    /// The run compared with this one, stepped in lockstep with it.
    companion: Option<Companion>,
    /// Where to pause (a lesson step's end).
    pause_at: Option<f64>,
}

pub(crate) fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

impl<C: Clock> WorkerState<C> {
    fn new(scenario: Scenario, setup: Setup, scale: TimeScale, running: bool, clock: C) -> Self {
        let sim = setup.simulation();
        let now = clock.now();
        let first = sim.sample();
        Self {
            scenario,
            setup,
            sim,
            generation: 0,
            running,
            pacer: Pacer::new(scale, STEP_CAP, now, 0),
            clock,
            pending: vec![first],
            kicks: Vec::new(),
            stopped: None,
            refused: None,
            behind: false,
            rate_window: (now, 0.0),
            real_time_factor: 0.0,
            companion: None,
            pause_at: None,
        }
    }

    fn reset(&mut self) {
        // The scenario's own hardware: the kicks go.
        self.sim = self.setup.simulation();
        self.kicks.clear();
        self.pause_at = None;
        self.generation += 1;
        self.stopped = None;
        self.pending.clear();
        self.pending.push(self.sim.sample());
        self.pacer.restart(self.clock.now(), 0);
        self.rate_window = (self.clock.now(), 0.0);
        if let Some(c) = &mut self.companion {
            c.reset();
        }
    }

    /// A new main run at another step cannot keep the comparison's clock: it ends.
    fn keep_clock(&mut self) {
        let dt = self.scenario.sim.dt;
        if let Some(c) = &self.companion
            && let Err(e) = check_pair(dt, &c.scenario)
        {
            self.refused = Some(format!("The comparison ended: {e}."));
            self.companion = None;
        }
    }

    fn apply(&mut self, command: Command) -> bool {
        match command {
            Command::Load(s) => match s.setup() {
                Ok(setup) => {
                    self.refused = None;
                    self.scenario = *s;
                    self.setup = setup;
                    self.keep_clock();
                    self.reset();
                }
                Err(e) => self.refused = Some(format!("The scenario was not loaded: {e}")),
            },
            Command::Update(s) => match s.setup() {
                Ok(setup) => {
                    self.refused = None;
                    let restart = s.initial != self.scenario.initial || s.sim.dt != self.scenario.sim.dt;
                    self.scenario = *s;
                    self.setup = setup;
                    if restart {
                        self.keep_clock();
                        self.reset();
                    } else {
                        self.update_live();
                    }
                }
                Err(e) => self.refused = Some(format!("The change was not applied: {e}")),
            },
            Command::Kick {
                joint,
                amplitude,
                width,
            } => {
                if amplitude.is_finite() && width.is_finite() && width > 0.0 {
                    let pulse = Pulse {
                        joint,
                        t: self.sim.time() + KICK_LEAD * width,
                        width,
                        amplitude,
                    };
                    self.kicks.push(pulse);
                    self.sim.add_pulse(pulse);
                    if let Some(c) = &mut self.companion {
                        c.add_pulse(pulse);
                    }
                } else {
                    self.refused = Some(format!(
                        "The kick was not applied: its peak ({amplitude} N m) must be finite and its width ({width} s) positive."
                    ));
                }
            }
            Command::Play => {
                self.running = true;
                self.pacer.restart(self.clock.now(), self.sim.steps());
            }
            Command::Pause => self.running = false,
            Command::Step(n) => {
                self.advance(n);
            }
            Command::Reset => self.reset(),
            Command::SetTimeScale(scale) => {
                self.pacer.scale = scale;
                self.pacer.restart(self.clock.now(), self.sim.steps());
            }
            Command::Compare(None) => self.companion = None,
            Command::Compare(Some(s)) => match check_pair(self.scenario.sim.dt, &s) {
                Ok(setup) => {
                    self.refused = None;
                    self.companion = Some(Companion::new(*s, setup));
                    // Both from the start, so that their steps are the same times.
                    self.reset();
                }
                Err(e) => self.refused = Some(format!("The comparison was not started: {e}.")),
            },
            Command::PauseAt(t) => self.pause_at = t.filter(|t| t.is_finite()),
            Command::Shutdown => return false,
        }
        true
    }

    /// Swaps in the new setup's model, plant, hardware (plus the kicks given),
    /// controller and config, keeping the state, the time and the controller's mode.
    fn update_live(&mut self) {
        let mode = self.sim.controller.mode();
        let mut supervisor = self.setup.supervisor.clone();
        supervisor.set_mode(mode);
        let mut hardware = self.setup.hardware.clone();
        hardware.pulses.extend_from_slice(&self.kicks);
        self.sim
            .set_plant(self.setup.model, self.setup.control_params, hardware);
        self.sim.controller = supervisor;
        self.sim.config = self.setup.config;
    }

    /// Runs `n` steps, keeping every sample; a divergence or a panic stops the run.
    /// The compared run takes the same steps.
    fn advance(&mut self, n: u64) {
        if self.stopped.is_some() {
            return;
        }
        let before = self.sim.steps();
        self.stopped = run_steps(&mut self.sim, &mut self.pending, n);
        if self.stopped.is_some() {
            self.running = false;
        }
        if let Some(c) = &mut self.companion {
            c.advance(self.sim.steps() - before);
        }
    }

    /// The compared run's snapshot: its own sample and conditions, the run state of
    /// the pair.
    fn companion_snapshot(&self, c: &Companion) -> Snapshot {
        self.snapshot_of(&c.sim, c.stopped.clone(), None)
    }

    /// At most the steps left before `pause_at` (those that end within half a step
    /// of it).
    fn due_before_pause(&self, due: u64) -> u64 {
        match self.pause_at {
            Some(stop) => due.min(((stop - self.sim.time()) / self.sim.config.dt - 0.5).ceil().max(0.0) as u64),
            None => due,
        }
    }

    /// Pauses once `pause_at` is reached.
    fn pause_if_reached(&mut self) {
        if let Some(stop) = self.pause_at
            && self.sim.time() >= stop - 0.5 * self.sim.config.dt
        {
            self.running = false;
            self.pause_at = None;
        }
    }

    fn snapshot(&self) -> Snapshot {
        self.snapshot_of(&self.sim, self.stopped.clone(), self.refused.clone())
    }

    /// A run's snapshot with the worker's own state (generation, pacing).
    fn snapshot_of(&self, sim: &Simulation, stopped: Option<Stopped>, refused: Option<String>) -> Snapshot {
        Snapshot {
            generation: self.generation,
            running: self.running,
            time_scale: self.pacer.scale,
            real_time_factor: self.real_time_factor,
            behind: self.behind,
            stopped,
            refused,
            ..Snapshot::of(sim)
        }
    }

    fn run(&mut self, commands: Receiver<Command>, batches: SyncSender<Batch>, held_counters: &HeldCounters) {
        let mut held: Option<Batch> = None;
        loop {
            // Commands first; when idle, wait for one instead of spinning.
            let idle = !self.running && held.is_none() && self.pending.is_empty();
            let first = if idle {
                match commands.recv_timeout(Duration::from_millis(250)) {
                    Ok(c) => Some(c),
                    Err(RecvTimeoutError::Timeout) => None,
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            } else {
                None
            };
            for c in first.into_iter().chain(commands.try_iter()) {
                if !self.apply(c) {
                    return;
                }
            }
            let started = self.sim.time();
            if self.running {
                let (due, behind) = self.pacer.due(self.clock.now(), self.sim.steps(), self.sim.config.dt);
                self.behind = behind;
                self.advance(self.due_before_pause(due));
                self.pause_if_reached();
            }
            self.measure_rate(self.sim.time() - started);
            // Deliver; if the UI is busy, keep accumulating rather than drop samples,
            // folding the oldest into extremes so that what is held stays bounded.
            let snapshot = self.snapshot();
            let mut batch = held.take().unwrap_or_else(|| Batch::empty(snapshot.clone()));
            if batch.snapshot.generation != snapshot.generation {
                // A reset: what was held belongs to the old run.
                batch.gap = None;
                batch.samples.clear();
                batch.compare = None;
            }
            batch.samples.append(&mut self.pending);
            let compared = self.companion.as_ref().map(|c| self.companion_snapshot(c));
            match (&mut self.companion, compared) {
                (Some(c), Some(snap)) => {
                    let lane = batch
                        .compare
                        .get_or_insert_with(|| Box::new(Batch::empty(snap.clone())));
                    lane.samples.append(&mut c.pending);
                    lane.snapshot = snap;
                }
                _ => batch.compare = None,
            }
            batch.bound();
            batch.snapshot = snapshot;
            match batches.try_send(batch) {
                Ok(()) => {}
                Err(TrySendError::Full(b)) => held = Some(b),
                Err(TrySendError::Disconnected(_)) => return,
            }
            held_counters.publish(held.as_ref());
            std::thread::sleep(TICK);
        }
    }

    fn measure_rate(&mut self, advanced: f64) {
        let now = self.clock.now();
        self.rate_window.1 += advanced;
        let span = now.saturating_sub(self.rate_window.0).as_secs_f64();
        if span >= 0.5 {
            self.real_time_factor = self.rate_window.1 / span;
            self.rate_window = (now, 0.0);
        }
    }
}
