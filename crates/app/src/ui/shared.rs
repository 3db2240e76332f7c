//! What the panels share: the scenario as edited and what it gives, the settings, what
//! the UI has of the run, the status line, the window's requests and the actions the
//! panels ask for; and the UI's end of the worker thread, which only the app itself
//! talks to (panels ask, the app sends).

use super::Action;
use super::data::ViewData;
use super::plots::History;
use super::presentation::Presented;
use crate::worker::{Batch, Command, TimeScale, Worker};
use pendubot_core::model::Params;
use pendubot_core::scenario::{Scenario, ScenarioError, Setup};
use pendubot_core::summary::Conditions;

/// UI settings that are not part of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub(crate) ui_scale: f32,
    pub(crate) dark: bool,
    pub history: History,
    pub(crate) log_v: bool,
    pub(crate) show_help: bool,
    /// Simulated seconds per wall second.
    pub time_scale: f64,
    pub(crate) as_fast_as_possible: bool,
    /// Presentation mode (P): the arm large beside one trace, for a projector.
    pub presentation: bool,
    /// The trace presentation mode shows.
    pub presented: Presented,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            ui_scale: 1.0,
            dark: true,
            history: History::LastSeconds(30.0),
            log_v: true,
            show_help: false,
            time_scale: 10.0,
            as_fast_as_possible: false,
            presentation: false,
            presented: Presented::default(),
        }
    }
}

impl Settings {
    pub(crate) fn time_scale(&self) -> TimeScale {
        if self.as_fast_as_possible {
            TimeScale::AsFastAsPossible
        } else {
            TimeScale::Factor(self.time_scale)
        }
    }
}

/// Requests the window acts on (the UI cannot reach the window itself).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct WindowRequests {
    /// Screenshots asked for (Ctrl+S presses) since the last frame.
    pub(crate) screenshots: u32,
    pub(crate) toggle_fullscreen: bool,
}

/// The scenario as edited, and what its last valid version gives. The worker runs the
/// last valid version; an invalid edit is kept here, with its problem, until fixed.
pub(crate) struct EditedScenario {
    pub(crate) scenario: Scenario,
    /// The last valid setup (the Plant window shows it).
    pub(crate) setup: Option<Setup>,
    /// The book's conditions for the last valid setup (the indicators show them).
    pub(crate) conditions: Option<Conditions>,
    /// What is wrong with the edited scenario (it is not sent until fixed).
    pub(crate) problem: Option<ScenarioError>,
}

impl EditedScenario {
    pub(crate) fn new(scenario: Scenario) -> Self {
        let (setup, problem) = match scenario.setup() {
            Ok(setup) => (Some(setup), None),
            // Kept, and said, until a valid scenario is loaded; the views draw the
            // book's arm meanwhile.
            Err(e) => (None, Some(e)),
        };
        Self {
            conditions: setup.as_ref().map(Conditions::of),
            scenario,
            setup,
            problem,
        }
    }

    /// The link lengths of the last valid setup (the book's, while there is none).
    pub(crate) fn setup_lengths(&self) -> [f64; 2] {
        self.setup
            .as_ref()
            .map(|s| s.model.lengths)
            .unwrap_or(Params::BOOK.default_lengths())
    }

    /// The controller's parameters as edited (the book's, while they are not valid).
    pub(crate) fn params(&self) -> Params {
        self.scenario.model().map(|m| m.params).unwrap_or(Params::BOOK)
    }

    /// After an edit: true when the scenario is valid (its setup and conditions taken),
    /// else its problem is noted and the last valid setup stays.
    pub(crate) fn validate(&mut self) -> bool {
        match self.scenario.setup() {
            Ok(setup) => {
                self.problem = None;
                self.conditions = Some(Conditions::of(&setup));
                self.setup = Some(setup);
                true
            }
            Err(e) => {
                self.problem = Some(e);
                false
            }
        }
    }

    /// Makes `scenario` the edited one, if it is valid; otherwise nothing changes.
    pub(crate) fn replace(&mut self, scenario: Scenario) -> Result<(), ScenarioError> {
        let setup = scenario.setup()?;
        self.conditions = Some(Conditions::of(&setup));
        self.setup = Some(setup);
        self.scenario = scenario;
        self.problem = None;
        Ok(())
    }
}

/// What the panels share: each reads it, edits the scenario or the settings, and asks
/// the app for the rest through [`Shared::act`].
pub(crate) struct Shared {
    pub(crate) edited: EditedScenario,
    pub(crate) settings: Settings,
    /// What the UI has of the simulation.
    pub(crate) data: ViewData,
    /// The status line (loads, saves, screenshots, lessons).
    pub(crate) status: String,
    pub(crate) requests: WindowRequests,
    /// What the panels asked for this frame, in order.
    actions: Vec<Action>,
}

impl Shared {
    pub(crate) fn new(scenario: Scenario) -> Self {
        let edited = EditedScenario::new(scenario);
        let mut data = ViewData::new(edited.scenario.sim.dt, edited.setup_lengths());
        data.follow_trajectory(&edited.scenario);
        let status = match &edited.problem {
            Some(e) => format!("The scenario is not valid: {e}"),
            None => String::new(),
        };
        Self {
            edited,
            settings: Settings::default(),
            data,
            status,
            requests: WindowRequests::default(),
            actions: Vec::new(),
        }
    }

    /// Asks the app to do something after the panel being drawn.
    pub(crate) fn act(&mut self, action: Action) {
        self.actions.push(action);
    }

    /// What was asked for since the last time, in order.
    pub(crate) fn take_actions(&mut self) -> Vec<Action> {
        std::mem::take(&mut self.actions)
    }

    /// Whether the simulation runs, as the last snapshot says.
    pub(crate) fn running(&self) -> bool {
        self.data.snapshot.as_ref().is_some_and(|s| s.running)
    }
}

/// The UI's end of the worker thread: commands out, batches in, and why the thread is
/// gone if it is (the UI says so instead of freezing). No worker: the headless path,
/// which feeds the samples itself.
pub(crate) struct WorkerLink {
    worker: Option<Worker>,
    gone: Option<String>,
}

impl WorkerLink {
    pub(crate) fn new(worker: Option<Worker>) -> Self {
        Self { worker, gone: None }
    }

    /// Whether a worker runs the simulation live.
    pub(crate) fn is_live(&self) -> bool {
        self.worker.is_some()
    }

    /// Why the worker thread is gone, in words, if it is.
    pub(crate) fn gone(&self) -> Option<&str> {
        self.gone.as_deref()
    }

    pub(crate) fn send(&mut self, command: Command) {
        if let Some(w) = &self.worker
            && !w.send(command)
        {
            self.check();
        }
    }

    /// Notes (once) that the worker thread is gone, and why.
    pub(crate) fn check(&mut self) {
        if self.gone.is_none()
            && let Some(w) = &mut self.worker
            && let Err(e) = w.check()
        {
            log::error!("{e}");
            self.gone = Some(e.to_string());
        }
    }

    /// Whatever the worker has sent, without waiting.
    pub(crate) fn drain(&self) -> Vec<Batch> {
        self.worker.as_ref().map(Worker::drain).unwrap_or_default()
    }
}
