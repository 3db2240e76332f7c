//! What the app does for its panels and for its owner (the window, the headless path):
//! the [`Action`]s a panel asks for, carried out after it is drawn (panels draw and
//! ask; they do no IO and talk to no thread), the comparison and the lesson that span
//! several panels, and the worker's output taken in.

use super::LabApp;
use super::compare::{CompareChoice, CompareRun};
use super::data::ViewData;
use super::lesson::LessonPlayer;
use crate::worker::{Batch, Command, TimeScale};
use pendubot_core::scenario::lesson::Lesson;
use pendubot_core::scenario::{Scenario, ScenarioError};
use pendubot_core::sim::{Joint, Simulation};

/// What a panel asks the app to do.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Action {
    TogglePlay,
    Play,
    Pause,
    /// Pause, then one step of dt.
    Step,
    Reset,
    /// A new time scale factor (clamped to 0.1 to 100).
    SetTimeScale(f64),
    /// The next time scale up or down the 1-2-5 ladder (+ and -).
    NextTimeScale {
        up: bool,
    },
    /// The settings' time scale changed (as fast as possible on or off).
    TimeScaleChanged,
    LoadPreset(&'static str),
    /// A scenario to load and run, and how to name it in the status line.
    Load(Box<Scenario>, String),
    /// The edited scenario changed: validate it and send it to the worker.
    Edited,
    /// Open a scenario file.
    Open(String),
    /// Save the edited scenario to a file.
    Save(String),
    /// Start a comparison of the current scenario, or end it.
    Compare(CompareChoice),
    /// A torque pulse on the running simulation (K, or a drag on link 2).
    Kick {
        joint: Joint,
        amplitude: f64,
    },
    /// Open a window, or close it.
    Toggle(Window),
    /// The lesson's next step (Page Down), or the previous one (Page Up).
    LessonStep {
        forward: bool,
    },
}

/// The windows a key or a button opens and closes (Help is a setting).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Window {
    Maps,
    Robustness,
    Book,
    Plant,
    Compare,
}

/// The K key's kick: a pulse of this peak on the elbow, N m. On the book's plant the
/// balancer takes it back (link 2 swings out to about 0.8 rad under the PFL preset);
/// a little more (0.25 to 0.3 N m, depending on the moment) may lose the arm, and
/// with `switch.reswing` the swing-up starts again.
pub const KICK_AMPLITUDE: f64 = 0.2;
/// Every kick's width (the pulse's standard deviation in time), s.
pub const KICK_WIDTH: f64 = 0.05;
/// A drag on link 2 across it by its own length gives this many K kicks (at most 5).
pub(crate) const KICK_PER_LINK: f64 = 3.0;

/// The next time scale on the 1-2-5 ladder from 0.1x to 100x.
pub(crate) fn next_scale(current: f64, up: bool) -> f64 {
    const LADDER: [f64; 10] = [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0];
    if up {
        LADDER.iter().copied().find(|&s| s > current * 1.0001).unwrap_or(100.0)
    } else {
        LADDER
            .iter()
            .rev()
            .copied()
            .find(|&s| s < current * 0.9999)
            .unwrap_or(0.1)
    }
}

impl LabApp {
    /// Carries out what the panels asked for, in order.
    pub(super) fn run_actions(&mut self) {
        for action in self.shared.take_actions() {
            self.run_action(action);
        }
    }

    pub(super) fn run_action(&mut self, action: Action) {
        match action {
            Action::TogglePlay => self.link.send(if self.shared.running() {
                Command::Pause
            } else {
                Command::Play
            }),
            Action::Play => self.link.send(Command::Play),
            Action::Pause => self.link.send(Command::Pause),
            Action::Step => {
                self.link.send(Command::Pause);
                self.link.send(Command::Step(1));
            }
            Action::Reset => {
                self.link.send(Command::Reset);
                self.link.send(Command::Play);
            }
            Action::SetTimeScale(factor) => {
                let (low, high) = pendubot_core::scenario::lesson::TIME_SCALES;
                let settings = &mut self.shared.settings;
                settings.time_scale = factor.clamp(low, high);
                self.link.send(Command::SetTimeScale(settings.time_scale()));
            }
            Action::NextTimeScale { up } => {
                let factor = next_scale(self.shared.settings.time_scale, up);
                self.run_action(Action::SetTimeScale(factor));
            }
            Action::TimeScaleChanged => self.link.send(Command::SetTimeScale(self.shared.settings.time_scale())),
            Action::LoadPreset(name) => match Scenario::preset(name) {
                Ok(s) => self.load_scenario(s, &format!("preset {name}")),
                Err(e) => self.shared.status = format!("Could not load preset {name}: {e}"),
            },
            Action::Load(s, what) => self.load_scenario(*s, &what),
            Action::Edited => self.scenario_edited(),
            Action::Open(path) => match Scenario::load(&path) {
                Ok(s) => self.load_scenario(s, &path),
                Err(e) => self.shared.status = format!("Could not open {path}: {e}"),
            },
            Action::Save(path) => self.shared.status = self.save(std::path::Path::new(&path)),
            Action::Compare(choice) => self.start_compare(choice),
            Action::Kick { joint, amplitude } => self.link.send(Command::Kick {
                joint,
                amplitude,
                width: KICK_WIDTH,
            }),
            Action::Toggle(window) => {
                let open = match window {
                    Window::Maps => &mut self.maps.open,
                    Window::Robustness => &mut self.robustness.open,
                    Window::Book => &mut self.book.open,
                    Window::Plant => &mut self.plant.open,
                    Window::Compare => &mut self.compare.open,
                };
                *open = !*open;
            }
            Action::LessonStep { forward } => self.lesson_step(forward),
        }
    }

    /// Saves the edited scenario; says how it went.
    fn save(&self, path: &std::path::Path) -> String {
        let text = match self.shared.edited.scenario.to_toml() {
            Ok(text) => text,
            Err(e) => return format!("Could not save: the scenario cannot be written as TOML: {e}"),
        };
        match pendubot_core::output::write_atomic(path, |w| {
            use std::io::Write;
            w.write_all(text.as_bytes())?;
            Ok(())
        }) {
            Ok(()) => format!("Saved {}.", path.display()),
            Err(e) => format!("Could not save: {e:#}"),
        }
    }

    /// After an edit: validate, then send (a changed initial state resets the run).
    fn scenario_edited(&mut self) {
        let shared = &mut self.shared;
        if shared.edited.validate() {
            shared.data.set_lengths(shared.edited.setup_lengths());
            shared.data.follow_trajectory(&shared.edited.scenario);
            self.link
                .send(Command::Update(Box::new(shared.edited.scenario.clone())));
        }
    }

    fn load_scenario(&mut self, scenario: Scenario, what: &str) {
        match self.apply_scenario(scenario) {
            Ok(()) => {
                self.shared.status = format!("Loaded {what}.");
                self.link.send(Command::Play);
            }
            Err(e) => self.shared.status = format!("Could not load {what}: {e}"),
        }
    }

    /// Makes `scenario` the app's and loads it into the worker, a comparison following
    /// it; with no valid setup nothing changes.
    fn apply_scenario(&mut self, scenario: Scenario) -> Result<(), ScenarioError> {
        let shared = &mut self.shared;
        shared.edited.replace(scenario)?;
        shared.data.set_lengths(shared.edited.setup_lengths());
        shared.data.follow_trajectory(&shared.edited.scenario);
        self.link.send(Command::Load(Box::new(shared.edited.scenario.clone())));
        self.follow_compare();
        Ok(())
    }

    /// Compares the main run with `scenario` from now on (both restart): the names go
    /// into every legend. The headless path feeds the compared samples itself.
    pub(crate) fn set_compare(&mut self, scenario: Scenario, names: [String; 2]) {
        let lengths = scenario
            .model()
            .map(|m| m.lengths)
            .unwrap_or(pendubot_core::model::Params::BOOK.default_lengths());
        let compare = &mut self.compare;
        compare.run = Some(CompareRun::new(names, ViewData::new(scenario.sim.dt, lengths)));
        if compare.choice == CompareChoice::Off {
            compare.choice = CompareChoice::Given;
        }
        self.link.send(Command::Compare(Some(Box::new(scenario))));
    }

    /// Starts the comparison `choice` of the current scenario, or ends it.
    pub(super) fn start_compare(&mut self, choice: CompareChoice) {
        self.compare.problem = None;
        match choice.compared(&self.shared.edited.scenario) {
            Ok(Some((scenario, names))) => {
                self.compare.choice = choice;
                self.set_compare(scenario, names);
                self.link.send(Command::Play);
            }
            Ok(None) => {
                self.compare.choice = CompareChoice::Off;
                self.compare.run = None;
                self.link.send(Command::Compare(None));
            }
            Err(e) => self.compare.problem = Some(format!("{}: {e}", choice.label())),
        }
    }

    /// After a new scenario is loaded: the menu's comparison follows it; one from the
    /// command line goes on beside the new scenario (the worker restarts both).
    fn follow_compare(&mut self) {
        match self.compare.choice {
            CompareChoice::Off => {}
            CompareChoice::Given => {
                if let Some(run) = &mut self.compare.run {
                    run.names[0] = super::compare::scenario_name(&self.shared.edited.scenario);
                }
            }
            choice => self.start_compare(choice),
        }
    }

    /// Gives `lesson`, from its first step.
    pub fn start_lesson(&mut self, lesson: Lesson) {
        self.lesson = Some(LessonPlayer::new(lesson));
        self.enter_lesson_step(0);
    }

    /// The next (Page Down) or previous (Page Up) step; nothing past either end.
    fn lesson_step(&mut self, forward: bool) {
        if let Some(index) = self.lesson.as_ref().and_then(|p| p.next_index(forward)) {
            self.enter_lesson_step(index);
        }
    }

    fn enter_lesson_step(&mut self, index: usize) {
        let Some(player) = &self.lesson else { return };
        let Some(step) = player.lesson.steps.get(index).cloned() else {
            return;
        };
        let snapshot = self.shared.data.snapshot.as_ref();
        let continues = player.continues(index, &step, &self.shared.edited.scenario, snapshot);
        let generation = snapshot.map_or(0, |s| s.generation);
        let generation = if continues {
            Some(generation)
        } else {
            self.link.send(Command::Pause);
            // Checked when the lesson was loaded; say so should it fail now.
            if let Err(e) = self.apply_scenario(step.scenario.clone()) {
                self.shared.status = format!("Could not load step {}: {e}", index + 1);
                return;
            }
            // Run to `from` at once (the traces keep all of it).
            let steps = (step.from / step.scenario.sim.dt).round();
            if steps >= 1.0 {
                self.link.send(Command::Step(steps as u64));
            }
            // The `Load` makes the worker's next generation (a comparison restarting
            // too makes one more: the next step then loads again, which is safe).
            Some(generation + 1)
        };
        self.link.send(Command::PauseAt(step.to));
        if let Some(scale) = step.time_scale {
            let settings = &mut self.shared.settings;
            settings.time_scale = scale;
            settings.as_fast_as_possible = false;
            self.link.send(Command::SetTimeScale(TimeScale::Factor(scale)));
        }
        self.link.send(Command::Play);
        if let Some(player) = &mut self.lesson {
            player.enter(index, generation);
            self.shared.status = format!("Lesson {}: {}.", player.lesson.title, player.position());
        }
    }

    /// Takes in whatever the worker has sent (the window calls this between frames
    /// too, so a hidden window does not leave the worker holding its output).
    pub(crate) fn poll_worker(&mut self) {
        for batch in self.link.drain() {
            self.ingest(batch);
        }
        self.link.check();
    }

    fn ingest(&mut self, mut batch: Batch) {
        self.compare.ingest(&mut batch);
        self.shared.data.ingest(batch);
    }

    /// Shows `sim` as it stands now: its switch and a snapshot of it.
    pub(crate) fn show_finished(&mut self, sim: &Simulation) {
        show(&mut self.shared.data, sim);
    }

    /// Shows the compared `sim` as it stands now (the headless path).
    pub(crate) fn show_compare_finished(&mut self, sim: &Simulation) {
        if let Some(run) = &mut self.compare.run {
            show(&mut run.data, sim);
        }
    }
}

/// `sim` as it stands now in `data`: its switch and a snapshot of it.
fn show(data: &mut ViewData, sim: &Simulation) {
    if let Some((t, _)) = sim.switched() {
        data.note_switch(t);
    }
    data.snapshot = Some(crate::worker::Snapshot::of(sim));
}
