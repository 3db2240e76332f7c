//! The Maps panel: a basin or gain map of the current scenario, computed on a
//! background thread, coarse first and refined step by step; hover a cell to read it,
//! click it to load its start or gains into the main simulation.

use super::map_view::{MapPicture, map_plot_ui};
use super::{Action, Shared};
use crate::jobs::{Job, JobState, Outbox};
use pendubot_batch::{Axis, BatchError, Map, MapSpec, OutcomeClass, cell_scenario, run_cpu_polling};
use pendubot_core::scenario::{Key, Scenario};

/// The grids a map goes through, coarse to fine.
pub(crate) const REFINEMENT: [usize; 4] = [8, 16, 32, 64];

/// What kind of map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum MapKind {
    /// Initial q1 against initial q2.
    Start,
    /// kE against kD.
    Gains,
}

impl MapKind {
    pub(crate) fn axes(self) -> (Axis, Axis) {
        let axis = |key: Key, min: f64, max: f64| Axis { key, min, max };
        match self {
            MapKind::Start => (
                axis(Key::InitialQ1, -std::f64::consts::PI, std::f64::consts::PI),
                axis(Key::InitialQ2, -std::f64::consts::PI, std::f64::consts::PI),
            ),
            MapKind::Gains => (axis(Key::GainsKe, 1.0, 40.0), axis(Key::GainsKd, 0.1, 2.0)),
        }
    }
}

pub struct MapsPanel {
    pub(crate) open: bool,
    /// The grids, coarse to fine (default `REFINEMENT`).
    pub grids: Vec<usize>,
    /// Grids received so far for the current map.
    pub received: Vec<usize>,
    pub(crate) kind: MapKind,
    pub duration: f64,
    /// The scenario the map was made from (cells load from it).
    scenario: Option<Scenario>,
    pub(crate) map: Option<Map>,
    /// The map's picture, drawn as `basin --out` draws it.
    picture: Option<MapPicture>,
    /// The map being computed: each finished refinement arrives in turn.
    job: Option<Job<Map, BatchError>>,
    pub(crate) message: String,
}

impl Default for MapsPanel {
    fn default() -> Self {
        Self {
            open: false,
            grids: REFINEMENT.to_vec(),
            received: Vec::new(),
            kind: MapKind::Start,
            duration: 60.0,
            scenario: None,
            map: None,
            picture: None,
            job: None,
            message: String::new(),
        }
    }
}

impl MapsPanel {
    /// Starts computing a map of `scenario` in the background (cancelling any other).
    pub(crate) fn start(&mut self, scenario: &Scenario) {
        let (x, y) = self.kind.axes();
        let duration = self.duration;
        let grids = self.grids.clone();
        self.received.clear();
        let base = scenario.clone();
        self.scenario = Some(scenario.clone());
        self.map = None;
        self.picture = None;
        self.message = "computing...".into();
        // A job replaced is dropped here, which cancels it.
        self.job = None;
        let spawned = Job::spawn("map", move |stop, out: &Outbox<Map, BatchError>| {
            for n in grids {
                let spec = MapSpec {
                    x: x.clone(),
                    y: y.clone(),
                    width: n,
                    height: n,
                    duration,
                };
                if !out.send(run_cpu_polling(&base, &spec, stop)?) {
                    break;
                }
            }
            Ok(())
        });
        match spawned {
            Ok(job) => self.job = Some(job),
            Err(e) => self.message = e.to_string(),
        }
    }

    pub(crate) fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// Takes in finished refinements.
    pub(crate) fn poll(&mut self, ctx: &egui::Context) {
        let delivered = match &self.job {
            Some(job) => job.poll(),
            None => return,
        };
        let mut done = false;
        for map in delivered.results {
            let n = map.spec.width;
            self.received.push(n);
            self.message = if n == self.grids.last().copied().unwrap_or(0) {
                done = true;
                format!("{n}x{n} cells, {} s each", map.spec.duration)
            } else {
                format!("{n}x{n} cells so far, refining...")
            };
            match &self.scenario {
                Some(scenario) => match MapPicture::new(ctx, &map, scenario, "CPU f64") {
                    Ok(p) => self.picture = Some(p),
                    Err(e) => self.message = format!("cannot draw the map: {e}"),
                },
                None => self.message = "cannot draw the map: the map's scenario is gone".into(),
            }
            self.map = Some(map);
        }
        match delivered.state {
            JobState::Running => {}
            JobState::Finished => done = true,
            JobState::Failed(e) => {
                self.message = format!("the map failed: {e}");
                done = true;
            }
        }
        if done {
            self.job = None;
        } else {
            ctx.request_repaint_after(std::time::Duration::from_millis(100));
        }
    }

    /// The Maps window: which starts or gains swing up, computed in the background; a
    /// cell clicked is loaded.
    pub(super) fn window_ui(&mut self, ui: &mut egui::Ui, shared: &mut Shared) {
        let mut open = self.open;
        let mut load = None;
        egui::Window::new("Maps")
            .open(&mut open)
            .default_width(420.0)
            .default_height(520.0)
            .show(ui.ctx(), |ui| {
                load = self.ui(ui, &shared.edited.scenario);
            });
        self.open = open;
        if let Some(s) = load {
            shared.act(Action::Load(Box::new(s), "the run of a map cell".into()));
        }
    }

    /// The panel; returns a scenario to load when a cell is clicked.
    pub(crate) fn ui(&mut self, ui: &mut egui::Ui, current: &Scenario) -> Option<Scenario> {
        self.poll(ui.ctx());
        let mut load = None;
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.kind, MapKind::Start, "start map (q1, q2)");
            ui.selectable_value(&mut self.kind, MapKind::Gains, "gain map (kE, kD)");
        });
        ui.horizontal(|ui| {
            ui.label("seconds per run");
            ui.add(egui::DragValue::new(&mut self.duration).range(1.0..=600.0).speed(1.0));
            let label = if self.busy() { "Restart" } else { "Compute" };
            if ui.button(label).clicked() {
                self.start(current);
            }
        });
        ui.label(&self.message);
        let (Some(map), Some(picture)) = (&self.map, &self.picture) else {
            return None;
        };
        // The picture as `basin --out` draws it, as large as the window allows.
        let width = ui.available_width().max(560.0);
        let shown = map_plot_ui(ui, picture, egui::vec2(width, 0.72 * width));
        let spec = &map.spec;
        if let Some((ix, iy)) = shown.hovered
            && let Some(o) = map.get(ix, iy)
        {
            let what = match o.class() {
                OutcomeClass::Balanced => {
                    format!("swung up at {:.1} s, balanced", o.switch_time.unwrap_or(f64::NAN))
                }
                OutcomeClass::Lost => "entered the box, not balanced at the end".into(),
                OutcomeClass::Never => "never entered the box".into(),
                OutcomeClass::Diverged => "diverged".into(),
            };
            shown.response.clone().on_hover_text(format!(
                "{} = {:.3}, {} = {:.3}\n{what}\npeak |tau| {:.2} N m\nclick to load this run",
                spec.x.key,
                spec.x.value(ix, spec.width),
                spec.y.key,
                spec.y.value(iy, spec.height),
                o.peak_tau
            ));
        }
        if let (Some((ix, iy)), Some(base)) = (shown.clicked, &self.scenario) {
            match cell_scenario(base, spec, ix, iy) {
                Ok(mut s) => {
                    // The map's short runs set the duration; the app keeps the scenario's.
                    s.sim.duration = base.sim.duration;
                    load = Some(s);
                }
                Err(e) => self.message = e.to_string(),
            }
        }
        load
    }
}
