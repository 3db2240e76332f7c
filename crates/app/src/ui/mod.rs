//! The desktop app's UI: it reads snapshots and samples from the worker and sends it
//! commands; it never touches the integrator's state. The same [`LabApp::ui`] builds
//! the window's frames and the headless path's.
//!
//! One file per panel (toolbar, controls, plant, indicators, arm view, plots, maps,
//! robustness, book, compare, lesson, help, presentation), each owning the state it
//! alone uses. What they share is in `shared`: the scenario as edited, the settings,
//! the view data, and the UI's end of the worker. Panels draw and ask for
//! `Action`s, which `actions` carries out; `layout` places the panels in the frame;
//! this file only puts them together.

mod actions;
mod arm_view;
pub mod book;
pub mod compare;
pub(crate) mod controls;
pub(crate) mod data;
pub mod figure;
mod help;
mod indicators;
mod layout;
pub mod leaderboard_picture;
pub mod lesson;
mod look;
pub mod map_view;
pub mod maps;
pub(crate) mod plant;
pub mod plots;
pub mod presentation;
pub mod reference;
pub mod replay_picture;
pub mod robustness;
pub mod robustness_picture;
mod shared;
mod toolbar;
pub mod tune_picture;
#[cfg(feature = "window")]
pub mod window;
#[cfg(feature = "window")]
pub mod x11;

pub(crate) use actions::{Action, KICK_PER_LINK, Window};
pub use actions::{KICK_AMPLITUDE, KICK_WIDTH};

pub use data::ViewData;
pub(crate) use lesson::LessonPlayer;
pub use plots::History;
pub use presentation::Presented;
pub use shared::Settings;

use crate::worker::Worker;
use look::{Look, bare};
use pendubot_core::scenario::Scenario;
use pendubot_core::sim::{Sample, Simulation};
use shared::{Shared, WorkerLink};

/// Which part of the frame to show (the headless `--view`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewMode {
    Full,
    Arm,
    Phase,
    Traces,
}

/// The app: what its panels share, the UI's end of the worker, and the panels, each
/// with its own state.
pub struct LabApp {
    shared: Shared,
    link: WorkerLink,
    view: ViewMode,
    look: Look,
    controls: controls::ControlsPanel,
    plant: plant::PlantPanel,
    arm: arm_view::ArmView,
    maps: maps::MapsPanel,
    robustness: robustness::RobustnessPanel,
    book: book::BookPanel,
    compare: compare::ComparePanel,
    /// The lesson being given (`--lesson`), if any.
    lesson: Option<LessonPlayer>,
}

impl LabApp {
    /// An app driven by a worker thread.
    pub fn new(scenario: Scenario, worker: Option<Worker>) -> Self {
        Self {
            shared: Shared::new(scenario),
            link: WorkerLink::new(worker),
            view: ViewMode::Full,
            look: Look::default(),
            controls: controls::ControlsPanel::default(),
            plant: plant::PlantPanel::default(),
            arm: arm_view::ArmView::default(),
            maps: maps::MapsPanel::default(),
            robustness: robustness::RobustnessPanel::default(),
            book: book::BookPanel::default(),
            compare: compare::ComparePanel::default(),
            lesson: None,
        }
    }

    /// An app with no worker, showing a simulation run elsewhere (the headless
    /// path): `samples` are fed as the worker would feed them.
    pub(crate) fn offline(scenario: Scenario, samples: impl IntoIterator<Item = Sample>, sim: &Simulation) -> Self {
        let mut app = LabApp::new(scenario, None);
        for s in samples {
            app.shared.data.push(&s);
        }
        app.show_finished(sim);
        app
    }

    /// The scenario as edited.
    pub fn scenario(&self) -> &Scenario {
        &self.shared.edited.scenario
    }

    pub fn settings(&self) -> &Settings {
        &self.shared.settings
    }

    pub fn settings_mut(&mut self) -> &mut Settings {
        &mut self.shared.settings
    }

    pub fn set_view(&mut self, view: ViewMode) {
        self.view = view;
    }

    /// What the UI has of the simulation.
    pub fn data(&self) -> &ViewData {
        &self.shared.data
    }

    /// For the headless path, which feeds samples as the worker would.
    pub(crate) fn data_mut(&mut self) -> &mut ViewData {
        &mut self.shared.data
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

    /// The Book window: open or not, and which figure.
    pub fn book_mut(&mut self) -> &mut book::BookPanel {
        &mut self.book
    }

    /// The compared run, its names and data (None when nothing is compared).
    pub fn compare_run(&self) -> Option<&compare::CompareRun> {
        self.compare.run.as_ref()
    }

    /// The compared run's data (None when nothing is compared).
    pub(crate) fn compare_data_mut(&mut self) -> Option<&mut ViewData> {
        self.compare.run.as_mut().map(|r| &mut r.data)
    }

    /// The lesson being given, if any.
    pub fn lesson(&self) -> Option<&LessonPlayer> {
        self.lesson.as_ref()
    }

    /// The status line (loads, saves, screenshots).
    pub fn status(&self) -> &str {
        &self.shared.status
    }

    #[cfg(feature = "window")]
    pub(crate) fn set_status(&mut self, status: String) {
        self.shared.status = status;
    }

    /// Why the worker thread is gone, if it is.
    pub fn worker_gone(&self) -> Option<&str> {
        self.link.gone()
    }

    /// What the window should do after this frame (taken: each request once).
    #[cfg(feature = "window")]
    pub(crate) fn take_requests(&mut self) -> shared::WindowRequests {
        std::mem::take(&mut self.shared.requests)
    }

    #[cfg(feature = "window")]
    pub(crate) fn running(&self) -> bool {
        self.shared.running()
    }

    /// The whole frame.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        self.look.apply(ui.ctx(), &self.shared.settings);
        self.poll_worker();
        help::shortcuts_ui(ui, &mut self.shared);
        self.run_actions();
        let central = |ui: &egui::Ui| egui::CentralPanel::default().frame(bare(egui::Frame::central_panel(ui.style())));
        match self.view {
            ViewMode::Full if self.shared.settings.presentation => self.presentation_ui(ui),
            ViewMode::Full => self.full_ui(ui),
            ViewMode::Arm => {
                central(ui).show(ui, |ui| self.arm_ui(ui));
            }
            ViewMode::Phase => {
                central(ui).show(ui, |ui| plots::phase_plot_ui(ui, &self.shared, &self.compare));
            }
            ViewMode::Traces => {
                central(ui).show(ui, |ui| plots::traces_plot_ui(ui, &self.shared, &self.compare));
            }
        }
        self.run_actions();
        if self.shared.settings.show_help {
            help::help_ui(ui, &mut self.shared.settings);
        }
        if self.maps.open {
            self.maps.window_ui(ui, &mut self.shared);
        }
        if self.robustness.open {
            self.robustness.window_ui(ui, &self.shared);
        }
        if self.book.open {
            self.book.window_ui(ui, &mut self.shared, &self.compare);
        }
        if self.plant.open {
            self.plant.window_ui(ui, &mut self.shared);
        }
        if self.compare.open {
            self.compare.window_ui(ui, &mut self.shared);
        }
        self.run_actions();
        if self.shared.running() {
            ui.ctx().request_repaint();
        }
    }
}
