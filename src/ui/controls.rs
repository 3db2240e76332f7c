//! The controls panel: gains, laws, the initial state, the switching box, the
//! balancer, the actuator and plant, and the scenario file. Every number row is one
//! [`slider_row_ui`].

use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::RangeInclusive;

use super::{Action, LabApp};
use crate::scenario::{BalanceLaw, SwingLaw};

/// One slider-plus-number row: what it sets, in which unit, over which range.
#[derive(Debug, Clone, PartialEq)]
pub struct SliderRow<'a> {
    pub label: &'a str,
    /// Shown after the label in parentheses; empty for none.
    pub unit: &'a str,
    pub range: RangeInclusive<f64>,
    /// A logarithmic slider (for gains spanning decades).
    pub logarithmic: bool,
}

impl<'a> SliderRow<'a> {
    pub fn new(label: &'a str, unit: &'a str, range: RangeInclusive<f64>) -> Self {
        Self {
            label,
            unit,
            range,
            logarithmic: false,
        }
    }

    pub fn logarithmic(self) -> Self {
        Self {
            logarithmic: true,
            ..self
        }
    }

    /// The text beside the slider.
    pub fn text(&self) -> String {
        if self.unit.is_empty() {
            self.label.to_string()
        } else {
            format!("{} ({})", self.label, self.unit)
        }
    }
}

/// A slider with its number field for `value`; true when the user changed it.
pub fn slider_row_ui(ui: &mut egui::Ui, row: SliderRow<'_>, value: &mut f64) -> bool {
    let text = row.text();
    ui.add(
        egui::Slider::new(value, row.range)
            .logarithmic(row.logarithmic)
            .text(text),
    )
    .changed()
}

impl LabApp {
    pub(super) fn controls_ui(&mut self, ui: &mut egui::Ui) {
        let mut edited = false;
        let s = &mut self.scenario;
        let mut row = |ui: &mut egui::Ui, row: SliderRow<'_>, value: &mut f64| {
            edited |= slider_row_ui(ui, row, value);
        };
        ui.heading("Swing-up gains (5.21)");
        row(ui, SliderRow::new("kP", "", 0.01..=50.0).logarithmic(), &mut s.gains.kp);
        row(ui, SliderRow::new("kD", "", 0.01..=10.0).logarithmic(), &mut s.gains.kd);
        row(ui, SliderRow::new("kE", "", 0.1..=100.0).logarithmic(), &mut s.gains.ke);
        let mut law_edited = false;
        ui.horizontal(|ui| {
            ui.label("swing-up law");
            law_edited |= ui
                .selectable_value(&mut s.swing.law, SwingLaw::Energy, "energy (5.33)")
                .changed();
            law_edited |= ui
                .selectable_value(&mut s.swing.law, SwingLaw::Pfl, "Spong's PFL")
                .changed();
        });
        if s.swing.law == SwingLaw::Pfl {
            row(ui, SliderRow::new("PFL kp", "", 1.0..=300.0), &mut s.swing.pfl_kp);
            row(ui, SliderRow::new("PFL kd", "", 0.0..=40.0), &mut s.swing.pfl_kd);
        }
        ui.separator();
        ui.heading("Initial state (resets)");
        ui.label("or drag the arm in the view");
        row(ui, SliderRow::new("q1", "rad", -PI..=PI), &mut s.initial.q1);
        row(ui, SliderRow::new("dq1", "rad/s", -10.0..=10.0), &mut s.initial.dq1);
        row(ui, SliderRow::new("q2", "rad", -PI..=PI), &mut s.initial.q2);
        row(ui, SliderRow::new("dq2", "rad/s", -10.0..=10.0), &mut s.initial.dq2);
        ui.horizontal(|ui| {
            if ui.button("horizontal at rest").clicked() {
                s.initial = Default::default();
                law_edited = true;
            }
            if ui.button("hanging at rest").clicked() {
                s.initial = Default::default();
                s.initial.q1 = -FRAC_PI_2;
                law_edited = true;
            }
        });
        ui.separator();
        ui.heading("Switching box");
        row(ui, SliderRow::new("|q1 - pi/2| <=", "", 0.01..=1.0), &mut s.switch.q1);
        row(ui, SliderRow::new("|dq1| <=", "", 0.01..=2.0), &mut s.switch.dq1);
        row(ui, SliderRow::new("|q2| <=", "", 0.01..=1.0), &mut s.switch.q2);
        row(ui, SliderRow::new("|dq2| <=", "", 0.01..=2.0), &mut s.switch.dq2);
        row(
            ui,
            SliderRow::new("e'Pe <= (0: off)", "", 0.0..=50.0),
            &mut s.switch.lyapunov_level,
        );
        ui.separator();
        ui.heading("Balancer");
        ui.horizontal(|ui| {
            law_edited |= ui
                .selectable_value(&mut s.balance.law, BalanceLaw::Riccati, "Riccati")
                .changed();
            law_edited |= ui
                .selectable_value(&mut s.balance.law, BalanceLaw::Book, "book K")
                .changed();
            law_edited |= ui
                .selectable_value(&mut s.balance.law, BalanceLaw::None, "none")
                .changed();
        });
        if s.balance.law == BalanceLaw::Riccati {
            ui.label("Q diagonal and R");
            ui.horizontal(|ui| {
                for v in [
                    &mut s.balance.q1,
                    &mut s.balance.dq1,
                    &mut s.balance.q2,
                    &mut s.balance.dq2,
                ] {
                    law_edited |= ui
                        .add(egui::DragValue::new(v).range(0.0..=1000.0).speed(0.05))
                        .changed();
                }
            });
            row(
                ui,
                SliderRow::new("R", "", 0.01..=100.0).logarithmic(),
                &mut s.balance.r,
            );
        }
        ui.separator();
        ui.heading("Actuator and plant");
        row(
            ui,
            SliderRow::new("torque limit N m (0: none)", "", 0.0..=20.0),
            &mut s.actuator.torque_limit,
        );
        row(
            ui,
            SliderRow::new("friction shoulder", "", 0.0..=0.05),
            &mut s.friction.shoulder,
        );
        row(
            ui,
            SliderRow::new("friction elbow", "", 0.0..=0.05),
            &mut s.friction.elbow,
        );
        let dt_ms = s.sim.dt * 1000.0;
        let mut hold = (s.sim.control_period / s.sim.dt).round() as u32;
        let hold_changed = ui
            .add(egui::Slider::new(&mut hold, 0..=50).text(format!("sampled control: x {dt_ms} ms (0: continuous)")))
            .changed();
        if hold_changed {
            s.sim.control_period = f64::from(hold) * s.sim.dt;
            law_edited = true;
        }
        if s.sim.control_period > 0.0 {
            ui.label(format!(
                "Zero-order hold at {:.0} Hz: V may grow (the book's proof assumes continuous feedback).",
                1.0 / s.sim.control_period
            ));
        }
        ui.separator();
        ui.heading("Scenario file");
        ui.text_edit_singleline(&mut self.file_path);
        let mut file = None;
        ui.horizontal(|ui| {
            if ui.button("Open").clicked() {
                file = Some(Action::Open(self.file_path.clone()));
            }
            if ui.button("Save").clicked() {
                file = Some(Action::Save(self.file_path.clone()));
            }
        });
        if !self.status.is_empty() {
            ui.label(&self.status);
        }
        if edited || law_edited {
            self.act(Action::Edited);
        }
        if let Some(action) = file {
            self.act(action);
        }
    }
}
