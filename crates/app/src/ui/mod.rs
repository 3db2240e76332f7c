//! The desktop app's UI: it reads snapshots and samples from the worker and sends it
//! commands; it never touches the integrator's state. The same `LabApp::ui` builds the
//! window's frames and the headless path's.
//!
//! One file per panel (toolbar, controls, plant, indicators, arm view, plots, maps,
//! help);
//! this one only wires them together and carries out the [`Action`]s they ask for.

mod arm_view;
pub mod book;
pub mod compare;
pub mod controls;
pub mod data;
pub mod figure;
mod help;
mod indicators;
pub mod lesson;
pub mod map_view;
pub mod maps;
pub mod plant;
pub mod plots;
pub mod presentation;
pub mod robustness;
pub mod robustness_picture;
mod toolbar;
#[cfg(feature = "window")]
pub mod window;

use egui::Vec2;

pub use controls::{SliderRow, slider_row_ui};
pub use data::ViewData;
pub use lesson::LessonPlayer;
pub use plots::History;
pub use presentation::Presented;

use crate::worker::{Batch, Command, Snapshot, TimeScale, Worker};
use pendubot_core::scenario::{Scenario, Setup};
use pendubot_core::sim::{Joint, Sample, Simulation};
use pendubot_core::summary::Conditions;

/// Which part of the frame to show (the headless `--view`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewMode {
    Full,
    Arm,
    Phase,
    Traces,
}

/// UI settings that are not part of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub ui_scale: f32,
    pub dark: bool,
    pub history: History,
    pub log_v: bool,
    pub show_help: bool,
    /// Simulated seconds per wall second.
    pub time_scale: f64,
    pub as_fast_as_possible: bool,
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
    pub fn time_scale(&self) -> TimeScale {
        if self.as_fast_as_possible {
            TimeScale::AsFastAsPossible
        } else {
            TimeScale::Factor(self.time_scale)
        }
    }
}

/// Requests the window acts on (the UI cannot reach the window itself).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WindowRequests {
    /// Screenshots asked for (Ctrl+S presses) since the last frame.
    pub screenshots: u32,
    pub toggle_fullscreen: bool,
}

/// What a panel asks the app to do; the app carries it out after the panel is drawn
/// (panels draw and ask, they do no IO and talk to no thread).
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    TogglePlay,
    Play,
    Pause,
    /// Pause, then one step of dt.
    Step,
    Reset,
    /// A new time scale factor (clamped to 0.1 to 100).
    SetTimeScale(f64),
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
    Compare(compare::CompareChoice),
    /// A torque pulse on the running simulation (K, or a drag on link 2).
    Kick {
        joint: Joint,
        amplitude: f64,
    },
}

/// The K key's kick: a pulse of this peak on the elbow, N m. On the book's plant the
/// balancer takes it back (link 2 swings out to about 0.8 rad under the PFL preset);
/// a little more (0.25 to 0.3 N m, depending on the moment) may lose the arm, and
/// with `switch.reswing` the swing-up starts again.
pub const KICK_AMPLITUDE: f64 = 0.2;
/// Every kick's width (the pulse's standard deviation in time), s.
pub const KICK_WIDTH: f64 = 0.05;
/// A drag on link 2 across it by its own length gives this many K kicks (at most 5).
pub const KICK_PER_LINK: f64 = 3.0;

pub struct LabApp {
    /// The scenario as edited; the worker runs the last valid version of it.
    scenario: Scenario,
    settings: Settings,
    view: ViewMode,
    data: ViewData,
    worker: Option<Worker>,
    /// The worker thread is gone, in words (the UI says so instead of freezing).
    worker_gone: Option<String>,
    conditions: Option<Conditions>,
    /// A problem with the edited scenario, in words (it is not sent until fixed).
    problem: Option<String>,
    /// The last valid setup of the edited scenario (the Plant window shows it).
    setup: Option<Setup>,
    plant_open: bool,
    status: String,
    file_path: String,
    requests: WindowRequests,
    drag: Option<arm_view::Drag>,
    maps: maps::MapsPanel,
    robustness: robustness::RobustnessPanel,
    book: book::BookPanel,
    compare: compare::ComparePanel,
    actions: Vec<Action>,
    /// The lesson being given (`--lesson`), if any.
    lesson: Option<LessonPlayer>,
    applied_zoom: f32,
    /// The look applied: (dark, presentation).
    applied_look: Option<(bool, bool)>,
    /// The dark theme's look before presentation mode, put back when it ends.
    saved_visuals: Option<egui::Visuals>,
}

impl LabApp {
    /// An app driven by a worker thread.
    pub fn new(scenario: Scenario, worker: Option<Worker>) -> Self {
        let (setup, status) = match scenario.setup() {
            Ok(setup) => (Some(setup), String::new()),
            // Said until a valid scenario is loaded; the views draw the book's arm meanwhile.
            Err(e) => (None, format!("The scenario is not valid: {e}")),
        };
        let lengths = setup
            .as_ref()
            .map(|s| s.model.lengths)
            .unwrap_or(pendubot_core::model::Params::BOOK.default_lengths());
        let dt = scenario.sim.dt;
        Self {
            conditions: setup.as_ref().map(Conditions::of),
            data: ViewData::new(dt, lengths),
            scenario,
            settings: Settings::default(),
            view: ViewMode::Full,
            worker,
            worker_gone: None,
            problem: None,
            setup,
            plant_open: false,
            status,
            file_path: String::from("scenario.toml"),
            requests: WindowRequests::default(),
            drag: None,
            maps: maps::MapsPanel::default(),
            robustness: robustness::RobustnessPanel::default(),
            book: book::BookPanel::default(),
            compare: compare::ComparePanel::default(),
            actions: Vec::new(),
            lesson: None,
            applied_zoom: 0.0,
            applied_look: None,
            saved_visuals: None,
        }
    }

    /// An app with no worker, showing a simulation run elsewhere (the headless
    /// path): `samples` are fed as the worker would feed them.
    pub fn offline(scenario: Scenario, samples: impl IntoIterator<Item = Sample>, sim: &Simulation) -> Self {
        let mut app = LabApp::new(scenario, None);
        for s in samples {
            app.data.push(&s);
        }
        app.show_finished(sim);
        app
    }

    /// Shows `sim` as it stands now: its switch and a snapshot of it.
    pub fn show_finished(&mut self, sim: &Simulation) {
        if let Some((t, _)) = sim.switched() {
            self.data.note_switch(t);
        }
        self.data.snapshot = Some(Snapshot::of(sim));
    }

    /// The scenario as edited.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    pub fn settings_mut(&mut self) -> &mut Settings {
        &mut self.settings
    }

    pub fn set_view(&mut self, view: ViewMode) {
        self.view = view;
    }

    /// What the UI has of the simulation.
    pub fn data(&self) -> &ViewData {
        &self.data
    }

    /// For the headless path, which feeds samples as the worker would.
    pub fn data_mut(&mut self) -> &mut ViewData {
        &mut self.data
    }

    pub fn maps(&self) -> &maps::MapsPanel {
        &self.maps
    }

    pub fn maps_mut(&mut self) -> &mut maps::MapsPanel {
        &mut self.maps
    }

    pub fn robustness(&self) -> &robustness::RobustnessPanel {
        &self.robustness
    }

    pub fn robustness_mut(&mut self) -> &mut robustness::RobustnessPanel {
        &mut self.robustness
    }

    /// Whether the Plant window is open.
    pub fn plant_open_mut(&mut self) -> &mut bool {
        &mut self.plant_open
    }

    /// The Book window: open or not, and which figure.
    pub fn book_mut(&mut self) -> &mut book::BookPanel {
        &mut self.book
    }

    /// The status line (loads, saves, screenshots).
    pub fn status(&self) -> &str {
        &self.status
    }

    pub fn set_status(&mut self, status: String) {
        self.status = status;
    }

    /// Why the worker thread is gone, if it is.
    pub fn worker_gone(&self) -> Option<&str> {
        self.worker_gone.as_deref()
    }

    /// What the window should do after this frame (taken: each request once).
    pub fn take_requests(&mut self) -> WindowRequests {
        std::mem::take(&mut self.requests)
    }

    /// Asks the app to do something after the panel being drawn.
    fn act(&mut self, action: Action) {
        self.actions.push(action);
    }

    fn send(&mut self, command: Command) {
        if let Some(w) = &self.worker
            && !w.send(command)
        {
            self.check_worker();
        }
    }

    /// Notes (once) that the worker thread is gone, and why.
    fn check_worker(&mut self) {
        if self.worker_gone.is_none()
            && let Some(w) = &mut self.worker
            && let Err(e) = w.check()
        {
            log::error!("{e}");
            self.worker_gone = Some(e.to_string());
        }
    }

    /// Takes in whatever the worker has sent (the window calls this between frames
    /// too, so a hidden window does not leave the worker holding its output).
    pub fn poll_worker(&mut self) {
        let batches: Vec<Batch> = match &self.worker {
            Some(w) => w.drain(),
            None => return,
        };
        for mut b in batches {
            self.ingest_compare(&mut b);
            self.data.ingest(b);
        }
        self.check_worker();
    }

    /// Waits (up to `timeout`) for the next batch; for tests.
    pub fn wait_for_worker(&mut self, timeout: std::time::Duration) -> bool {
        let batch = self.worker.as_ref().and_then(|w| w.recv_timeout(timeout));
        match batch {
            Some(mut b) => {
                self.ingest_compare(&mut b);
                self.data.ingest(b);
                true
            }
            None => false,
        }
    }

    /// Carries out what the panels asked for, in order.
    fn run_actions(&mut self) {
        for action in std::mem::take(&mut self.actions) {
            self.run_action(action);
        }
    }

    fn run_action(&mut self, action: Action) {
        match action {
            Action::TogglePlay => self.send(if self.running() { Command::Pause } else { Command::Play }),
            Action::Play => self.send(Command::Play),
            Action::Pause => self.send(Command::Pause),
            Action::Step => {
                self.send(Command::Pause);
                self.send(Command::Step(1));
            }
            Action::Reset => {
                self.send(Command::Reset);
                self.send(Command::Play);
            }
            Action::SetTimeScale(factor) => {
                let (low, high) = pendubot_core::scenario::lesson::TIME_SCALES;
                self.settings.time_scale = factor.clamp(low, high);
                self.send(Command::SetTimeScale(self.settings.time_scale()));
            }
            Action::TimeScaleChanged => self.send(Command::SetTimeScale(self.settings.time_scale())),
            Action::LoadPreset(name) => match Scenario::preset(name) {
                Ok(s) => self.load_scenario(s, &format!("preset {name}")),
                Err(e) => self.status = format!("Could not load preset {name}: {e}"),
            },
            Action::Load(s, what) => self.load_scenario(*s, &what),
            Action::Edited => self.scenario_edited(),
            Action::Open(path) => match Scenario::load(&path) {
                Ok(s) => self.load_scenario(s, &path),
                Err(e) => self.status = format!("Could not open {path}: {e}"),
            },
            Action::Save(path) => self.status = self.save(std::path::Path::new(&path)),
            Action::Compare(choice) => self.start_compare(choice),
            Action::Kick { joint, amplitude } => self.send(Command::Kick {
                joint,
                amplitude,
                width: KICK_WIDTH,
            }),
        }
    }

    /// Saves the edited scenario; says how it went.
    fn save(&self, path: &std::path::Path) -> String {
        let text = match self.scenario.to_toml() {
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
        match self.scenario.setup() {
            Ok(setup) => {
                self.problem = None;
                self.conditions = Some(Conditions::of(&setup));
                self.data.set_lengths(setup.model.lengths);
                self.setup = Some(setup);
                self.send(Command::Update(Box::new(self.scenario.clone())));
            }
            Err(e) => self.problem = Some(e.to_string()),
        }
    }

    fn load_scenario(&mut self, scenario: Scenario, what: &str) {
        match self.apply_scenario(scenario) {
            Ok(()) => {
                self.status = format!("Loaded {what}.");
                self.send(Command::Play);
            }
            Err(e) => self.status = format!("Could not load {what}: {e}"),
        }
    }

    /// Makes `scenario` the app's and loads it into the worker, a comparison following
    /// it; with no valid setup nothing changes.
    fn apply_scenario(&mut self, scenario: Scenario) -> Result<(), pendubot_core::scenario::ScenarioError> {
        let setup = scenario.setup()?;
        self.conditions = Some(Conditions::of(&setup));
        self.data.set_lengths(setup.model.lengths);
        self.setup = Some(setup);
        self.scenario = scenario;
        self.problem = None;
        self.send(Command::Load(Box::new(self.scenario.clone())));
        self.follow_compare();
        Ok(())
    }

    pub fn running(&self) -> bool {
        self.data.snapshot.as_ref().is_some_and(|s| s.running)
    }

    fn apply_style(&mut self, ctx: &egui::Context) {
        let look = (self.settings.dark, self.settings.presentation);
        if self.applied_look != Some(look) {
            if self.settings.presentation {
                let saved = self
                    .saved_visuals
                    .get_or_insert_with(|| ctx.style_of(egui::Theme::Dark).visuals.clone());
                ctx.set_visuals_of(egui::Theme::Dark, presentation::high_contrast(saved.clone()));
            } else if let Some(saved) = self.saved_visuals.take() {
                // Back from presentation mode: the look it found.
                ctx.set_visuals_of(egui::Theme::Dark, saved);
            }
            ctx.set_theme(if self.settings.dark || self.settings.presentation {
                egui::Theme::Dark
            } else {
                egui::Theme::Light
            });
            self.applied_look = Some(look);
        }
        let zoom = if self.settings.presentation {
            self.settings.ui_scale * presentation::PRESENTATION_ZOOM
        } else {
            self.settings.ui_scale
        };
        if self.applied_zoom != zoom {
            ctx.set_zoom_factor(zoom);
            self.applied_zoom = zoom;
        }
    }

    /// The whole frame.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        self.apply_style(ui.ctx());
        self.poll_worker();
        self.shortcuts_ui(ui);
        self.compare_shortcut_ui(ui);
        self.run_actions();
        let central = |ui: &egui::Ui| egui::CentralPanel::default().frame(bare(egui::Frame::central_panel(ui.style())));
        match self.view {
            ViewMode::Full if self.settings.presentation => self.presentation_ui(ui),
            ViewMode::Full => self.full_ui(ui),
            ViewMode::Arm => {
                central(ui).show(ui, |ui| self.arm_ui(ui));
            }
            ViewMode::Phase => {
                central(ui).show(ui, |ui| self.phase_plot_ui(ui));
            }
            ViewMode::Traces => {
                central(ui).show(ui, |ui| self.traces_plot_ui(ui));
            }
        }
        self.run_actions();
        if self.settings.show_help {
            self.help_ui(ui);
        }
        if self.maps.open {
            self.maps_ui(ui);
        }
        if self.robustness.open {
            self.robustness_ui(ui);
        }
        if self.book.open {
            self.book_ui(ui);
        }
        if self.plant_open {
            self.plant_window_ui(ui);
        }
        if self.compare.open {
            self.compare_window_ui(ui);
        }
        self.run_actions();
        if self.running() {
            ui.ctx().request_repaint();
        }
    }

    fn params(&self) -> pendubot_core::model::Params {
        self.scenario
            .model()
            .map(|m| m.params)
            .unwrap_or(pendubot_core::model::Params::BOOK)
    }

    fn full_ui(&mut self, ui: &mut egui::Ui) {
        let width = ui.available_width();
        egui::Panel::top("toolbar")
            .frame(bare(egui::Frame::side_top_panel(ui.style())))
            .show(ui, |ui| self.toolbar_ui(ui));
        self.run_actions();
        // Side panels take at most a quarter of the width each, so a small window
        // (or a small headless frame) still leaves room for the arm and the plots.
        let side = (0.25 * width).clamp(120.0, 300.0);
        if width >= 640.0 {
            egui::Panel::left("controls")
                .frame(bare(egui::Frame::side_top_panel(ui.style())))
                .resizable(true)
                .default_size(side.min(280.0))
                .max_size(0.4 * width)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| self.controls_ui(ui));
                });
            // An edit is validated before the indicators show its problem, if any.
            self.run_actions();
            egui::Panel::right("indicators")
                .frame(bare(egui::Frame::side_top_panel(ui.style())))
                .resizable(true)
                .default_size(side.min(270.0))
                .max_size(0.4 * width)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| self.indicators_ui(ui));
                });
        }
        egui::CentralPanel::default()
            .frame(bare(egui::Frame::central_panel(ui.style())))
            .show(ui, |ui| {
                let total = ui.available_height();
                let top = (total * 0.5).max(60.0);
                let w = ui.available_width().max(1.0);
                ui.allocate_ui(Vec2::new(w, top), |ui| {
                    if w >= 160.0 {
                        ui.columns(2, |cols| {
                            self.arm_ui(&mut cols[0]);
                            self.phase_plot_ui(&mut cols[1]);
                        });
                    } else {
                        self.arm_ui(ui);
                    }
                });
                self.traces_plot_ui(ui);
            });
    }

    /// The Maps window: which starts or gains swing up, computed in the background.
    fn maps_ui(&mut self, ui: &mut egui::Ui) {
        let mut open = self.maps.open;
        let mut load = None;
        let current = self.scenario.clone();
        egui::Window::new("Maps")
            .open(&mut open)
            .default_width(420.0)
            .default_height(520.0)
            .show(ui.ctx(), |ui| {
                load = self.maps.ui(ui, &current);
            });
        self.maps.open = open;
        if let Some(s) = load {
            self.act(Action::Load(Box::new(s), "the run of a map cell".into()));
        }
    }
}

impl LabApp {
    /// The Robustness window: the scenario's score under a protocol, in the background.
    fn robustness_ui(&mut self, ui: &mut egui::Ui) {
        let mut open = self.robustness.open;
        let current = self.scenario.clone();
        egui::Window::new("Robustness")
            .open(&mut open)
            .default_width(860.0)
            .default_height(740.0)
            .show(ui.ctx(), |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.robustness.ui(ui, &current));
            });
        self.robustness.open = open;
    }
}

/// The next time scale on the 1-2-5 ladder from 0.1x to 100x.
pub fn next_scale(current: f64, up: bool) -> f64 {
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

/// A panel's frame without its fill: the frame routine clears the target to the same
/// colour (`panel_fill`), and a software rasterizer pays for every pixel painted twice
/// (the panels' fills alone covered the whole frame once more).
fn bare(frame: egui::Frame) -> egui::Frame {
    frame.fill(egui::Color32::TRANSPARENT)
}
