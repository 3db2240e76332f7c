//! Two controllers side by side: the Compare window (C, or the scenario menu), the
//! comparisons it starts from the current scenario, and what the UI keeps of the
//! compared run. The worker steps both runs in lockstep; the arm view, the plots and
//! the indicators show the second over the first.

use egui::RichText;

use super::data::ViewData;
use super::plots::Overlay;
use super::{Action, Shared};
use crate::worker::Batch;
use pendubot_core::control::Mode;
use pendubot_core::scenario::{BalanceLaw, Scenario, ScenarioError, SwingLaw};

/// What the Compare menu compares the current scenario with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum CompareChoice {
    #[default]
    Off,
    /// The same start under the other swing-up law (`swing.law`: energy or pfl).
    EnergyVsPfl,
    /// The same run under the other balancer (`balance.law`: book or riccati).
    BookKVsRiccati,
    /// The same controller on the ideal plant and on a real one (see [`REAL_PLANT`]).
    IdealVsReal,
    /// A comparison given on the command line (`--compare`, `--compare-set`).
    Given,
}

/// The real plant the Compare menu sets on an ideal scenario: link 2 10 % heavier
/// than the controller's model, 4096-count encoders and noisy speeds (docs/classroom.md's
/// Plant window example, without its delay, which needs a control period).
pub(crate) const REAL_PLANT: [&str; 4] = [
    "plant.scale.theta5=1.1",
    "sensor.encoder_counts=4096",
    "sensor.noise_dq1=0.05",
    "sensor.noise_dq2=0.1",
];

impl CompareChoice {
    /// The choices of the menu, in its order.
    pub(crate) const MENU: [CompareChoice; 4] = [
        CompareChoice::Off,
        CompareChoice::EnergyVsPfl,
        CompareChoice::BookKVsRiccati,
        CompareChoice::IdealVsReal,
    ];

    pub(crate) fn label(self) -> &'static str {
        match self {
            CompareChoice::Off => "off",
            CompareChoice::EnergyVsPfl => "energy law vs Spong's PFL",
            CompareChoice::BookKVsRiccati => "book K vs Riccati",
            CompareChoice::IdealVsReal => "ideal vs real plant",
            CompareChoice::Given => "given on the command line",
        }
    }

    /// The scenario compared with `current` and the legend's two names (None when off).
    pub(crate) fn compared(self, current: &Scenario) -> Result<Option<(Scenario, [String; 2])>, ScenarioError> {
        let name = scenario_name(current);
        let sets: Vec<String> = match self {
            CompareChoice::Off | CompareChoice::Given => return Ok(None),
            CompareChoice::EnergyVsPfl => vec![match current.swing.law {
                SwingLaw::Pfl => "swing.law=energy".into(),
                SwingLaw::Energy | SwingLaw::PflEnergy | SwingLaw::Trajectory | SwingLaw::None => {
                    "swing.law=pfl".into()
                }
            }],
            CompareChoice::BookKVsRiccati => vec![match current.balance.law {
                BalanceLaw::Book => "balance.law=riccati".into(),
                BalanceLaw::Riccati | BalanceLaw::None => "balance.law=book".into(),
            }],
            CompareChoice::IdealVsReal => {
                let setup = current.setup()?;
                let ideal = pendubot_core::sim::is_book_loop(&setup.model, &setup.control_params, &setup.hardware);
                if !ideal {
                    // The current plant is real: compare it with the ideal one.
                    let plain = ideal_plant(current);
                    plain.setup()?;
                    let names = [name.clone(), format!("{name}, ideal plant")];
                    return Ok(Some((plain, names)));
                }
                REAL_PLANT.iter().map(|s| s.to_string()).collect()
            }
        };
        let mut other = current.clone();
        for s in &sets {
            other.set(s)?;
        }
        other.setup()?;
        Ok(Some((other, [name.clone(), with_sets(&name, &sets)])))
    }
}

/// `current` with the plant the model, ideal sensors and motor, and no friction; its
/// torque limit, its pulses and everything else kept.
fn ideal_plant(current: &Scenario) -> Scenario {
    Scenario {
        plant: Default::default(),
        friction: Default::default(),
        sensor: Default::default(),
        actuator: pendubot_core::scenario::ActuatorSection {
            torque_limit: current.actuator.torque_limit,
            ..Default::default()
        },
        ..current.clone()
    }
}

/// A scenario's name for a legend: its `name`, or "scenario" when it has none.
pub(crate) fn scenario_name(s: &Scenario) -> String {
    if s.name.is_empty() {
        "scenario".into()
    } else {
        s.name.clone()
    }
}

/// "name + KEY=VALUE KEY=VALUE": a scenario named by its changes.
pub fn with_sets(name: &str, sets: &[String]) -> String {
    if sets.is_empty() {
        name.to_string()
    } else {
        format!("{name} + {}", sets.join(" "))
    }
}

/// The compared run as the UI sees it.
pub struct CompareRun {
    /// The legend's names: the main run's, the compared run's.
    pub names: [String; 2],
    pub data: ViewData,
    /// Whether the worker has sent any of it (after that, a batch without it means the
    /// worker ended the comparison).
    received: bool,
}

/// The Compare window's state and the compared run.
#[derive(Default)]
pub(crate) struct ComparePanel {
    pub(crate) open: bool,
    pub(crate) choice: CompareChoice,
    pub(crate) run: Option<CompareRun>,
    /// Why the last choice could not start, in words.
    pub(crate) problem: Option<String>,
}

impl CompareRun {
    /// A comparison named `names`, nothing of it received yet.
    pub(super) fn new(names: [String; 2], data: ViewData) -> Self {
        Self {
            names,
            data,
            received: false,
        }
    }
}

impl ComparePanel {
    /// Takes the compared run's part of a batch from the worker.
    pub(super) fn ingest(&mut self, batch: &mut Batch) {
        match (batch.compare.take(), &mut self.run) {
            (Some(lane), Some(run)) => {
                run.received = true;
                run.data.ingest(*lane);
            }
            // The worker ended it (a new main run on another clock): so does the UI.
            (None, Some(run)) if run.received => {
                self.run = None;
                self.choice = CompareChoice::Off;
            }
            _ => {}
        }
    }

    /// What the plots draw over the main run.
    pub(super) fn overlay(&self) -> Option<Overlay<'_>> {
        self.run.as_ref().map(|r| Overlay {
            data: &r.data,
            names: [&r.names[0], &r.names[1]],
        })
    }

    /// The compared run's arm now, (q1, q2), for the arm view.
    pub(super) fn pose(&self) -> Option<[f64; 2]> {
        self.run
            .as_ref()
            .and_then(|r| r.data.latest)
            .map(|s| [s.state.q1, s.state.q2])
    }

    /// The choices, as the Compare window and the scenario menu list them.
    pub(super) fn menu_ui(&self, ui: &mut egui::Ui, shared: &mut Shared) {
        for choice in CompareChoice::MENU {
            if ui.selectable_label(self.choice == choice, choice.label()).clicked() {
                shared.act(Action::Compare(choice));
            }
        }
    }

    /// The Compare window (C).
    pub(super) fn window_ui(&mut self, ui: &mut egui::Ui, shared: &mut Shared) {
        let mut open = self.open;
        egui::Window::new("Compare")
            .open(&mut open)
            .default_width(320.0)
            .show(ui.ctx(), |ui| {
                ui.label("Run a second controller beside this one, from the same start, in lockstep:");
                self.menu_ui(ui, shared);
                if self.choice == CompareChoice::Given {
                    ui.label(RichText::new(CompareChoice::Given.label()).strong());
                }
                if let Some(p) = &self.problem {
                    ui.colored_label(egui::Color32::from_rgb(240, 90, 80), p);
                }
                if let Some(run) = &self.run {
                    ui.separator();
                    ui.label(format!("first: {}", run.names[0]));
                    ui.colored_label(compare_colour(), format!("second: {}", run.names[1]));
                }
            });
        self.open = open;
    }

    /// Both runs' modes, switch times and peak torques, for the indicators (`data`:
    /// the main run's).
    pub(super) fn indicators_ui(&self, ui: &mut egui::Ui, data: &ViewData) {
        let Some(run) = &self.run else {
            return;
        };
        ui.heading("Compare");
        let rows = [
            (&run.names[0], data, ui.visuals().text_color()),
            (&run.names[1], &run.data, compare_colour()),
        ];
        for (name, data, colour) in rows {
            ui.colored_label(colour, RichText::new(name.as_str()).strong());
            ui.label(run_summary(data));
        }
        ui.separator();
    }
}

/// A run's mode, switch times and peak torque in one line.
fn run_summary(data: &ViewData) -> String {
    let Some(snap) = &data.snapshot else {
        return "no samples yet".into();
    };
    let mode = match snap.sample.mode {
        Mode::Balance => "BALANCE",
        Mode::Swing => "SWING-UP",
    };
    let switches = &data.traces.switches;
    let when = if switches.is_empty() {
        "no switch yet".to_string()
    } else {
        let times: Vec<String> = switches.iter().map(|t| format!("{t:.3} s")).collect();
        format!("switched at {}", times.join(", "))
    };
    let stopped = snap.stopped.as_ref().map(|s| format!("; {s}")).unwrap_or_default();
    format!("{mode}, {when}; peak |tau| {:.3} N m{stopped}", snap.peak_tau)
}

/// The compared run's colour in the UI.
pub(crate) fn compare_colour() -> egui::Color32 {
    let [r, g, b] = pendubot_render::arm::COMPARE_RGB;
    egui::Color32::from_rgb(r, g, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ui::LabApp;

    #[test]
    fn each_menu_choice_compares_the_current_scenario_with_one_change() {
        let book = Scenario::preset("book-sim").expect("preset");
        let (pfl, names) = CompareChoice::EnergyVsPfl
            .compared(&book)
            .expect("valid")
            .expect("a comparison");
        assert_eq!(pfl.swing.law, SwingLaw::Pfl);
        assert_eq!(names, ["book-sim".to_string(), "book-sim + swing.law=pfl".to_string()]);
        assert_eq!(
            Scenario {
                swing: book.swing.clone(),
                ..pfl.clone()
            },
            book,
            "only the law changed"
        );
        // From PFL, the other way.
        let (energy, _) = CompareChoice::EnergyVsPfl.compared(&pfl).expect("valid").expect("some");
        assert_eq!(energy.swing.law, SwingLaw::Energy);
        let (k, _) = CompareChoice::BookKVsRiccati
            .compared(&book)
            .expect("valid")
            .expect("some");
        assert_eq!(k.balance.law, BalanceLaw::Book);
        // An ideal plant is compared with a real one, and a real one with the ideal one.
        let (real, names) = CompareChoice::IdealVsReal
            .compared(&book)
            .expect("valid")
            .expect("some");
        assert_eq!(real.plant.scale.theta5, 1.1);
        assert!(
            names[1].starts_with("book-sim + plant.scale.theta5=1.1 "),
            "{}",
            names[1]
        );
        let (ideal, names) = CompareChoice::IdealVsReal
            .compared(&real)
            .expect("valid")
            .expect("some");
        assert_eq!(ideal.plant, book.plant);
        assert_eq!(ideal.sensor, book.sensor);
        assert_eq!(names[1], "book-sim, ideal plant");
        assert!(CompareChoice::Off.compared(&book).expect("valid").is_none());
    }

    #[test]
    fn a_menu_comparison_follows_a_new_scenario_and_a_given_one_stays() {
        let book = Scenario::preset("book-sim").expect("preset");
        let mut app = LabApp::new(book.clone(), None);
        app.start_compare(CompareChoice::EnergyVsPfl);
        app.run_action(Action::LoadPreset("pfl"));
        let names = app.compare_run().map(|r| r.names.clone());
        assert_eq!(names, Some(["pfl".to_string(), "pfl + swing.law=energy".to_string()]));
        app.start_compare(CompareChoice::Off);
        assert!(app.compare_run().is_none());
        // One from the command line is kept beside the new scenario.
        let mut app = LabApp::new(book.clone(), None);
        app.set_compare(book, ["book-sim".into(), "other".into()]);
        app.run_action(Action::LoadPreset("hanging"));
        let names = app.compare_run().map(|r| r.names.clone());
        assert_eq!(names, Some(["hanging".to_string(), "other".to_string()]));
    }
}
