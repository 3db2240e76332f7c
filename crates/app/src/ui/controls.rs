//! The controls panel: gains, laws, the initial state, the switching box, the
//! balancer, the sampling (the plant has its own window), and the scenario file. Every number row is one
//! [`slider_row_ui`].

use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::RangeInclusive;

use super::{Action, Shared, Window};
use pendubot_core::scenario::{BalanceLaw, Key, Scenario, SwingLaw, Value};

/// One slider-plus-number row for a numeric scenario key. The unit, the hover text
/// (the key's dotted name, for `--set`, and its meaning) and the bounds a typed number is
/// kept within come from the key's table; the label and the slider's span are the
/// panel's choice, inside the key's valid range.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SliderRow {
    pub(crate) key: Key,
    pub(crate) label: &'static str,
    /// The span the slider covers; a number typed in may go beyond it, within the key's
    /// valid range.
    pub(crate) span: RangeInclusive<f64>,
    /// A logarithmic slider (for gains spanning decades).
    pub(crate) logarithmic: bool,
}

impl SliderRow {
    pub(crate) const fn new(key: Key, label: &'static str, low: f64, high: f64, logarithmic: bool) -> Self {
        Self {
            key,
            label,
            span: RangeInclusive::new(low, high),
            logarithmic,
        }
    }

    /// The text beside the slider: the label and the key's unit.
    pub(crate) fn text(&self) -> String {
        match self.key.unit() {
            Some(unit) => format!("{} ({unit})", self.label),
            None => self.label.to_string(),
        }
    }

    /// The value kept in the key's valid range (an open lower end is kept just above it).
    fn within_range(&self, v: f64) -> f64 {
        let Some(range) = self.key.range() else {
            return v;
        };
        let low = if range.min_open { range.min.next_up() } else { range.min };
        v.clamp(low, range.max)
    }
}

/// A slider with its number field for `row.key` of `scenario`; true when the user
/// changed it. The value goes through the key's typed setter, so it is range-checked
/// like a `--set`.
pub(crate) fn slider_row_ui(ui: &mut egui::Ui, row: SliderRow, scenario: &mut Scenario) -> bool {
    let Some(mut value) = row.key.number(scenario) else {
        return false;
    };
    let changed = ui
        .add(
            egui::Slider::new(&mut value, row.span.clone())
                .logarithmic(row.logarithmic)
                .clamping(egui::SliderClamping::Never)
                .text(row.text()),
        )
        .on_hover_text(format!("{}: {}", row.key.name(), row.key.meaning()))
        .changed();
    // The setter refuses only a value outside the range, which `within_range` rules out.
    changed && row.key.set(scenario, Value::Number(row.within_range(value))).is_ok()
}

/// A bare number field for `key` of `scenario`, within the key's range, with the key's
/// name and meaning as its hover text; true when the user changed it.
fn drag_value_ui(ui: &mut egui::Ui, key: Key, scenario: &mut Scenario) -> bool {
    let (Some(mut value), Some(range)) = (key.number(scenario), key.range()) else {
        return false;
    };
    let changed = ui
        .add(
            egui::DragValue::new(&mut value)
                .range(range.min..=range.max)
                .speed(0.05),
        )
        .on_hover_text(format!("{}: {}", key.name(), key.meaning()))
        .changed();
    changed && key.set(scenario, Value::Number(value)).is_ok()
}

/// The panel's rows, section by section: a key, its label and the slider's span.
const GAINS: [SliderRow; 3] = [
    SliderRow::new(Key::GainsKp, "kP", 0.01, 50.0, true),
    SliderRow::new(Key::GainsKd, "kD", 0.01, 10.0, true),
    SliderRow::new(Key::GainsKe, "kE", 0.1, 100.0, true),
];
const PFL: [SliderRow; 2] = [
    SliderRow::new(Key::SwingPflKp, "PFL kp", 1.0, 300.0, false),
    SliderRow::new(Key::SwingPflKd, "PFL kd", 0.0, 40.0, false),
];
const PFL_ENERGY: [SliderRow; 5] = [
    SliderRow::new(Key::SwingPflEnergyKpos, "k1 (q1)", 0.0, 10.0, false),
    SliderRow::new(Key::SwingPflEnergyKvel, "k2 (dq1)", 0.0, 10.0, false),
    SliderRow::new(Key::SwingPflEnergyKen, "k3 (energy)", 0.0, 5.0, false),
    SliderRow::new(Key::SwingPflEnergyKick, "kick at rest", 0.0, 6.0, false),
    SliderRow::new(Key::SwingPflEnergyCatch, "LQR catch y'Sy <=", 0.1, 100.0, true),
];
const INITIAL: [SliderRow; 4] = [
    SliderRow::new(Key::InitialQ1, "q1", -PI, PI, false),
    SliderRow::new(Key::InitialDq1, "dq1", -10.0, 10.0, false),
    SliderRow::new(Key::InitialQ2, "q2", -PI, PI, false),
    SliderRow::new(Key::InitialDq2, "dq2", -10.0, 10.0, false),
];
const SWITCH: [SliderRow; 5] = [
    SliderRow::new(Key::SwitchQ1, "|q1 - pi/2| <=", 0.01, 1.0, false),
    SliderRow::new(Key::SwitchDq1, "|dq1| <=", 0.01, 2.0, false),
    SliderRow::new(Key::SwitchQ2, "|q2| <=", 0.01, 1.0, false),
    SliderRow::new(Key::SwitchDq2, "|dq2| <=", 0.01, 2.0, false),
    SliderRow::new(Key::SwitchLyapunovLevel, "e'Pe <= (0: off)", 0.0, 50.0, false),
];
const RICCATI_R: [SliderRow; 1] = [SliderRow::new(Key::BalanceR, "R", 0.01, 100.0, true)];
/// The controls panel's own state: the scenario file's path as typed.
pub(super) struct ControlsPanel {
    file_path: String,
}

impl Default for ControlsPanel {
    fn default() -> Self {
        Self {
            file_path: String::from("scenario.toml"),
        }
    }
}

impl ControlsPanel {
    pub(super) fn ui(&mut self, ui: &mut egui::Ui, shared: &mut Shared) {
        let mut edited = false;
        let s = &mut shared.edited.scenario;
        let mut row = |ui: &mut egui::Ui, s: &mut Scenario, row: SliderRow| {
            edited |= slider_row_ui(ui, row, s);
        };
        ui.heading("Swing-up gains (5.21)");
        for r in GAINS {
            row(ui, s, r);
        }
        let mut law_edited = false;
        ui.horizontal(|ui| {
            ui.label("swing-up law");
            law_edited |= ui
                .selectable_value(&mut s.swing.law, SwingLaw::Energy, "energy (5.33)")
                .changed();
            law_edited |= ui
                .selectable_value(&mut s.swing.law, SwingLaw::Pfl, "Spong's PFL")
                .changed();
            law_edited |= ui
                .selectable_value(&mut s.swing.law, SwingLaw::PflEnergy, "Energy PFL")
                .on_hover_text("the DFKI platform's Energy PFL, with its own LQR catch from the balancer's weights")
                .changed();
            law_edited |= ui
                .selectable_value(&mut s.swing.law, SwingLaw::None, "none")
                .on_hover_text("no torque while swinging: the passive pendubot, its energy constant")
                .changed();
        });
        match s.swing.law {
            SwingLaw::Pfl => {
                for r in PFL {
                    row(ui, s, r);
                }
            }
            SwingLaw::PflEnergy => {
                for r in PFL_ENERGY {
                    row(ui, s, r);
                }
            }
            // A trajectory law is set in the scenario file (swing.trajectory, [tracking]).
            SwingLaw::Energy | SwingLaw::Trajectory | SwingLaw::None => {}
        }
        ui.separator();
        ui.heading("Initial state (resets)");
        ui.label("or drag the arm in the view");
        for r in INITIAL {
            row(ui, s, r);
        }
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
        for r in SWITCH {
            row(ui, s, r);
        }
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
                for key in [Key::BalanceQ1, Key::BalanceDq1, Key::BalanceQ2, Key::BalanceDq2] {
                    law_edited |= drag_value_ui(ui, key, s);
                }
            });
            for r in RICCATI_R {
                row(ui, s, r);
            }
        }
        ui.separator();
        ui.heading("Sampling");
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
        if ui.button("Plant (T): model error, friction, sensors, motor").clicked() {
            shared.act(Action::Toggle(Window::Plant));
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
        if !shared.status.is_empty() {
            ui.label(&shared.status);
        }
        if edited || law_edited {
            shared.act(Action::Edited);
        }
        if let Some(action) = file {
            shared.act(action);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [&[SliderRow]; 6] = [&GAINS, &PFL, &PFL_ENERGY, &INITIAL, &SWITCH, &RICCATI_R];

    #[test]
    fn every_slider_spans_values_its_key_accepts() {
        for row in ALL.iter().flat_map(|rows| rows.iter()) {
            let range = row.key.range().expect("a numeric key");
            let (low, high) = (*row.span.start(), *row.span.end());
            assert!(low < high, "{}", row.key);
            for v in [low, high] {
                assert!(
                    range.contains(v) || (range.min_open && v == range.min),
                    "{}: the slider reaches {v}, outside {range}",
                    row.key
                );
            }
        }
    }

    #[test]
    fn a_typed_number_is_kept_in_the_keys_range_and_the_unit_comes_from_the_key() {
        let row = GAINS[2].clone();
        assert_eq!(row.key, Key::GainsKe);
        assert_eq!(row.within_range(1e308), Key::GainsKe.range().expect("a range").max);
        assert!(row.within_range(-1.0) > 0.0);
        assert_eq!(SWITCH[0].text(), "|q1 - pi/2| <= (rad)");
        assert_eq!(GAINS[0].text(), "kP");
        assert_eq!(INITIAL[1].text(), "dq1 (rad/s)");
    }
}
