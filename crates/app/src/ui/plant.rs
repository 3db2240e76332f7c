//! The Plant window: the controller's model beside the simulated plant (the error of
//! each parameter in percent), the rotor, friction, the sensors, the motor, the seed
//! and the re-engaging switch. Every row is a scenario key; a change acts at once on
//! the running simulation, as the gains do.

use egui::RichText;

use super::controls::{SliderRow, slider_row_ui};
use super::{Action, Shared};
use pendubot_core::scenario::{Key, Kind, PlantSection, ScaleSection, Scenario, Setup, Value};

/// The plant's own thetas as scale factors on the model's, one per theta.
const SCALES: [Key; 5] = [
    Key::PlantScaleTheta1,
    Key::PlantScaleTheta2,
    Key::PlantScaleTheta3,
    Key::PlantScaleTheta4,
    Key::PlantScaleTheta5,
];
const ROTOR: [SliderRow; 2] = [
    SliderRow::new(Key::PlantRotorInertia, "rotor inertia Ir", 0.0, 1e-3, false),
    SliderRow::new(Key::PlantGearRatio, "gear ratio", 0.0, 50.0, false),
];
const FRICTION: [SliderRow; 5] = [
    SliderRow::new(Key::FrictionShoulder, "viscous shoulder", 0.0, 0.05, false),
    SliderRow::new(Key::FrictionElbow, "viscous elbow", 0.0, 0.05, false),
    SliderRow::new(Key::FrictionCoulombShoulder, "Coulomb shoulder", 0.0, 0.2, false),
    SliderRow::new(Key::FrictionCoulombElbow, "Coulomb elbow", 0.0, 0.2, false),
    SliderRow::new(Key::FrictionCoulombSteepness, "Coulomb steepness k", 1.0, 1000.0, true),
];
const SENSOR: [SliderRow; 5] = [
    SliderRow::new(Key::SensorSpeedCutoff, "speed low-pass, 0: none", 0.0, 200.0, false),
    SliderRow::new(Key::SensorNoiseQ1, "noise q1", 0.0, 0.05, false),
    SliderRow::new(Key::SensorNoiseQ2, "noise q2", 0.0, 0.05, false),
    SliderRow::new(Key::SensorNoiseDq1, "noise dq1", 0.0, 2.0, false),
    SliderRow::new(Key::SensorNoiseDq2, "noise dq2", 0.0, 2.0, false),
];
const MOTOR: [SliderRow; 3] = [
    SliderRow::new(Key::ActuatorTorqueLimit, "torque limit, 0: none", 0.0, 20.0, false),
    SliderRow::new(Key::ActuatorResponse, "response k per step", 0.05, 2.0, false),
    SliderRow::new(Key::ActuatorTorqueNoise, "torque noise", 0.0, 0.5, false),
];
const SEED: [SliderRow; 1] = [SliderRow::new(Key::PlantSeed, "seed", 0.0, 1000.0, false)];
const LOST: [SliderRow; 5] = [
    SliderRow::new(Key::SwitchLostQ1, "lost: |q1 - pi/2| >", 0.05, 3.0, false),
    SliderRow::new(Key::SwitchLostDq1, "lost: |dq1| >", 0.1, 30.0, false),
    SliderRow::new(Key::SwitchLostQ2, "lost: |q2| >", 0.05, 3.0, false),
    SliderRow::new(Key::SwitchLostDq2, "lost: |dq2| >", 0.1, 30.0, false),
    SliderRow::new(Key::SwitchLostLevel, "lost: e'Pe > (0: off)", 0.0, 1000.0, false),
];

/// The plant's error against the controller's model, in percent, as the panel shows it.
pub(crate) fn error_text(model: f64, plant: f64) -> String {
    if model == plant {
        "0 %".to_string()
    } else {
        format!("{:+.1} %", 100.0 * (plant / model - 1.0))
    }
}

/// Buttons for a word key (one per word); true when the user picked another.
fn word_row_ui(ui: &mut egui::Ui, key: Key, label: &str, scenario: &mut Scenario) -> bool {
    let (Kind::Word(words), Value::Word(now)) = (key.kind(), key.get(scenario)) else {
        return false;
    };
    let mut picked = None;
    ui.horizontal(|ui| {
        ui.label(label)
            .on_hover_text(format!("{}: {}", key.name(), key.meaning()));
        for w in words {
            if ui.selectable_label(now == *w, *w).clicked() && now != *w {
                picked = Some(*w);
            }
        }
    });
    picked.is_some_and(|w| key.set(scenario, Value::Word(w)).is_ok())
}

/// A checkbox for a flag key; true when the user changed it.
fn flag_row_ui(ui: &mut egui::Ui, key: Key, label: &str, scenario: &mut Scenario) -> bool {
    let Value::Flag(mut on) = key.get(scenario) else {
        return false;
    };
    let changed = ui
        .checkbox(&mut on, label)
        .on_hover_text(format!("{}: {}", key.name(), key.meaning()))
        .changed();
    changed && key.set(scenario, Value::Flag(on)).is_ok()
}

/// A slider in whole numbers of `unit` (a number of control periods, of counts) for
/// `key`, whose value is that number times `unit`; true when the user changed it.
fn whole_row_ui(ui: &mut egui::Ui, key: Key, text: String, max: f64, unit: f64, scenario: &mut Scenario) -> bool {
    let Some(value) = key.number(scenario) else {
        return false;
    };
    let mut n = (value / unit).round();
    let changed = ui
        .add(
            egui::Slider::new(&mut n, 0.0..=max)
                .integer()
                .clamping(egui::SliderClamping::Never)
                .text(text),
        )
        .on_hover_text(format!("{}: {}", key.name(), key.meaning()))
        .changed();
    changed && key.set(scenario, Value::Number(n.max(0.0) * unit)).is_ok()
}

/// The model-and-plant table: each theta (and g) of the controller's model, of the
/// plant, the error in percent, and the plant's scale factor (a key).
fn parameters_ui(ui: &mut egui::Ui, setup: Option<&Setup>, scenario: &mut Scenario) -> bool {
    let mut edited = false;
    egui::Grid::new("plant parameters")
        .num_columns(5)
        .striped(true)
        .show(ui, |ui| {
            for h in ["", "model", "plant", "error", "scale"] {
                ui.label(RichText::new(h).strong());
            }
            ui.end_row();
            for (i, key) in SCALES.into_iter().enumerate() {
                ui.label(format!("theta{}", i + 1));
                match setup {
                    Some(s) => {
                        let (model, plant) = (s.control_params.theta[i], s.model.params.theta[i]);
                        ui.label(format!("{model:.5}"));
                        ui.label(format!("{plant:.5}"));
                        ui.label(error_text(model, plant));
                    }
                    None => {
                        for _ in 0..3 {
                            ui.label("-");
                        }
                    }
                }
                if let Some(mut v) = key.number(scenario) {
                    let changed = ui
                        .add(egui::DragValue::new(&mut v).range(0.01..=100.0).speed(0.002))
                        .on_hover_text(format!("{}: {}", key.name(), key.meaning()))
                        .changed();
                    edited |= changed && key.set(scenario, Value::Number(v)).is_ok();
                }
                ui.end_row();
            }
            if let Some(s) = setup {
                ui.label("g");
                ui.label(format!("{:.3}", s.control_params.g));
                ui.label(format!("{:.3}", s.model.params.g));
                ui.label(error_text(s.control_params.g, s.model.params.g));
                ui.end_row();
            }
        });
    edited
}

/// The Plant window's own state.
#[derive(Debug, Clone, Default)]
pub(crate) struct PlantPanel {
    pub(crate) open: bool,
}

impl PlantPanel {
    /// The Plant window (T).
    pub(super) fn window_ui(&mut self, ui: &mut egui::Ui, shared: &mut Shared) {
        let mut open = self.open;
        egui::Window::new("Plant")
            .open(&mut open)
            .default_width(350.0)
            .default_height((ui.ctx().content_rect().height() - 80.0).max(200.0))
            .default_pos(ui.ctx().content_rect().right_top() + egui::vec2(-370.0, 40.0))
            .vscroll(true)
            .show(ui.ctx(), |ui| plant_ui(ui, shared));
        self.open = open;
    }
}

fn plant_ui(ui: &mut egui::Ui, shared: &mut Shared) {
    let edited_scenario = &mut shared.edited;
    if let Some(p) = &edited_scenario.problem {
        ui.colored_label(egui::Color32::from_rgb(240, 90, 80), format!("Not applied: {p}"));
    }
    let s = &mut edited_scenario.scenario;
    let mut edited = false;
    let mut row = |ui: &mut egui::Ui, s: &mut Scenario, r: SliderRow| edited |= slider_row_ui(ui, r, s);
    ui.heading("The controller's model and the plant");
    ui.label("model: params.*; plant: plant.* (hover a scale for its key)");
    let mut table_edited = parameters_ui(ui, edited_scenario.setup.as_ref(), s);
    if ui
        .button("plant = model")
        .on_hover_text("drop the plant's own parameters, scales and rotor")
        .clicked()
    {
        s.plant = PlantSection {
            seed: s.plant.seed,
            scale: ScaleSection::default(),
            ..PlantSection::default()
        };
        table_edited = true;
    }
    for r in ROTOR {
        row(ui, s, r);
    }
    ui.separator();
    ui.heading("Friction");
    for r in FRICTION {
        row(ui, s, r);
    }
    ui.separator();
    ui.heading("Sensors");
    // The delay is a whole number of control periods (the step, when continuous).
    let period = if s.sim.control_period > 0.0 {
        s.sim.control_period
    } else {
        s.sim.dt
    };
    let mut words = whole_row_ui(
        ui,
        Key::SensorEncoderCounts,
        "encoder counts per rev, 0: exact".into(),
        16384.0,
        1.0,
        s,
    );
    words |= word_row_ui(ui, Key::SensorSpeed, "speeds", s);
    for r in SENSOR {
        row(ui, s, r);
    }
    words |= whole_row_ui(
        ui,
        Key::SensorDelay,
        format!("delay: x {} ms", super::plots::compact(period * 1000.0)),
        50.0,
        period,
        s,
    );
    ui.separator();
    ui.heading("Motor");
    for r in MOTOR {
        row(ui, s, r);
    }
    ui.separator();
    ui.heading("Noise and switching");
    for r in SEED {
        row(ui, s, r);
    }
    words |= flag_row_ui(ui, Key::SwitchReswing, "re-engage the swing-up when the arm is lost", s);
    if s.switch.reswing {
        for r in LOST {
            row(ui, s, r);
        }
    }
    if let Some(setup) = &edited_scenario.setup
        && setup.hardware.is_sampled()
    {
        let period = setup.config.hold_steps.map_or(1, u64::from) as f64 * setup.config.dt;
        ui.label(format!(
            "The controller runs sampled every {} ms, on what it measures.",
            super::plots::compact(period * 1000.0)
        ));
    }
    if edited || table_edited || words {
        shared.act(Action::Edited);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_slider_spans_values_its_key_accepts() {
        for row in ROTOR
            .iter()
            .chain(&FRICTION)
            .chain(&SENSOR)
            .chain(&MOTOR)
            .chain(&SEED)
            .chain(&LOST)
        {
            let range = row.key.range().expect("a numeric key");
            for v in [*row.span.start(), *row.span.end()] {
                assert!(
                    range.contains(v),
                    "{}: the slider reaches {v}, outside {range}",
                    row.key
                );
            }
        }
    }

    #[test]
    fn the_error_is_in_percent_of_the_model() {
        assert_eq!(error_text(0.073, 0.073 * 1.1), "+10.0 %");
        assert_eq!(error_text(2.0, 1.0), "-50.0 %");
        assert_eq!(error_text(0.5, 0.5), "0 %");
    }
}
