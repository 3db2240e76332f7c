//! The desktop app's UI: it reads snapshots and samples from the worker and sends it
//! commands; it never touches the integrator's state. The same `LabApp::ui` builds the
//! window's frames and the headless path's.

pub mod data;
pub mod maps;
pub mod plots;
pub mod window;

use std::f64::consts::{FRAC_PI_2, PI};

use egui::{Color32, RichText, Vec2};

pub use data::ViewData;
pub use plots::History;

use crate::app::worker::{Batch, Command, TimeScale, Worker};
use crate::control::Mode;
use crate::render::{ArmCallback, ArmLayout, ArmPalette, ArmScene};
use crate::scenario::{BalanceLaw, PRESETS, Scenario, SwingLaw};
use crate::sim::{Sample, Simulation};
use crate::summary::Conditions;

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
    pub screenshot: bool,
    pub toggle_fullscreen: bool,
}

/// Which joint the user is dragging in the arm view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Drag {
    Link1,
    Link2,
}

pub struct LabApp {
    /// The scenario as edited; the worker runs the last valid version of it.
    pub scenario: Scenario,
    pub settings: Settings,
    pub view: ViewMode,
    pub data: ViewData,
    worker: Option<Worker>,
    conditions: Option<Conditions>,
    /// A problem with the edited scenario, in words (it is not sent until fixed).
    pub problem: Option<String>,
    pub status: String,
    pub file_path: String,
    pub requests: WindowRequests,
    drag: Option<Drag>,
    pub maps: maps::MapsPanel,
    applied_zoom: f32,
    applied_dark: Option<bool>,
}

fn fmt_time(t: f64) -> String {
    if t < 120.0 {
        format!("{t:.2} s")
    } else {
        format!("{:.0} min {:.1} s", (t / 60.0).floor(), t % 60.0)
    }
}

impl LabApp {
    /// An app driven by a worker thread.
    pub fn new(scenario: Scenario, worker: Option<Worker>) -> Self {
        let setup = scenario.setup().ok();
        let lengths = setup
            .as_ref()
            .map(|s| s.model.lengths)
            .unwrap_or(crate::model::Params::BOOK.default_lengths());
        let dt = scenario.sim.dt;
        Self {
            conditions: setup.as_ref().map(Conditions::of),
            data: ViewData::new(dt, lengths),
            scenario,
            settings: Settings::default(),
            view: ViewMode::Full,
            worker,
            problem: None,
            status: String::new(),
            file_path: String::from("scenario.toml"),
            requests: WindowRequests::default(),
            drag: None,
            maps: maps::MapsPanel::default(),
            applied_zoom: 0.0,
            applied_dark: None,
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
        use crate::control::Controller;
        if let Some((t, _)) = sim.switched()
            && self.data.traces.switches.last() != Some(&t)
        {
            self.data.traces.switches.push(t);
        }
        let terms = sim.model.params.terms(&sim.state());
        self.data.snapshot = Some(crate::app::worker::Snapshot {
            generation: 0,
            sample: sim.sample(),
            running: false,
            time_scale: TimeScale::Factor(1.0),
            real_time_factor: 0.0,
            behind: false,
            switched: sim.switched(),
            peak_tau: sim.peak_tau(),
            min_denominator: sim.min_denominator(),
            denominator_now: sim.controller.denominator(&sim.state(), &terms),
            gains: sim.controller.energy.gains,
            dt: sim.config.dt,
            stopped: sim.diverged().map(|d| format!("The simulation diverged: {d}.")),
        });
    }

    fn send(&self, command: Command) {
        if let Some(w) = &self.worker {
            w.send(command);
        }
    }

    /// Takes in whatever the worker has sent.
    pub fn poll_worker(&mut self) {
        let batches: Vec<Batch> = match &self.worker {
            Some(w) => w.drain(),
            None => return,
        };
        for b in batches {
            self.data.ingest(b);
        }
    }

    /// Waits (up to `timeout`) for the next batch; for tests.
    pub fn wait_for_worker(&mut self, timeout: std::time::Duration) -> bool {
        let batch = self.worker.as_ref().and_then(|w| w.recv_timeout(timeout));
        match batch {
            Some(b) => {
                self.data.ingest(b);
                true
            }
            None => false,
        }
    }

    /// After an edit: validate, then send (a changed initial state resets the run).
    fn scenario_edited(&mut self) {
        match self.scenario.setup() {
            Ok(setup) => {
                self.problem = None;
                self.conditions = Some(Conditions::of(&setup));
                self.data.set_lengths(setup.model.lengths);
                self.send(Command::Update(Box::new(self.scenario.clone())));
            }
            Err(e) => self.problem = Some(e.to_string()),
        }
    }

    fn load_scenario(&mut self, scenario: Scenario, what: &str) {
        match scenario.setup() {
            Ok(setup) => {
                self.conditions = Some(Conditions::of(&setup));
                self.data.set_lengths(setup.model.lengths);
                self.scenario = scenario;
                self.problem = None;
                self.status = format!("Loaded {what}.");
                self.send(Command::Load(Box::new(self.scenario.clone())));
                self.send(Command::Play);
            }
            Err(e) => self.status = format!("Could not load {what}: {e}"),
        }
    }

    pub fn running(&self) -> bool {
        self.data.snapshot.as_ref().is_some_and(|s| s.running)
    }

    fn toggle_play(&mut self) {
        self.send(if self.running() { Command::Pause } else { Command::Play });
    }

    fn reset(&mut self) {
        self.send(Command::Reset);
        self.send(Command::Play);
    }

    fn set_time_scale(&mut self, factor: f64) {
        self.settings.time_scale = factor.clamp(0.1, 100.0);
        self.send(Command::SetTimeScale(self.settings.time_scale()));
    }

    fn shortcuts(&mut self, ui: &mut egui::Ui) {
        // No shortcuts while typing into a field.
        if ui.ctx().egui_wants_keyboard_input() {
            return;
        }
        use egui::{Key, Modifiers};
        let (space, r, s, plus, minus, f, shot, help, esc, m) = ui.input_mut(|i| {
            (
                i.consume_key(Modifiers::NONE, Key::Space),
                i.consume_key(Modifiers::NONE, Key::R),
                i.consume_key(Modifiers::NONE, Key::S),
                i.consume_key(Modifiers::NONE, Key::Plus)
                    || i.consume_key(Modifiers::NONE, Key::Equals)
                    || i.consume_key(Modifiers::SHIFT, Key::Equals),
                i.consume_key(Modifiers::NONE, Key::Minus),
                i.consume_key(Modifiers::NONE, Key::F),
                i.consume_key(Modifiers::COMMAND, Key::S),
                i.consume_key(Modifiers::NONE, Key::H) || i.consume_key(Modifiers::NONE, Key::F1),
                i.consume_key(Modifiers::NONE, Key::Escape),
                i.consume_key(Modifiers::NONE, Key::M),
            )
        });
        if m {
            self.maps.open = !self.maps.open;
        }
        if space {
            self.toggle_play();
        }
        if r {
            self.reset();
        }
        if s {
            self.send(Command::Pause);
            self.send(Command::Step(1));
        }
        if plus {
            self.set_time_scale(next_scale(self.settings.time_scale, true));
        }
        if minus {
            self.set_time_scale(next_scale(self.settings.time_scale, false));
        }
        if f {
            self.requests.toggle_fullscreen = true;
        }
        if shot {
            self.requests.screenshot = true;
        }
        if help {
            self.settings.show_help = !self.settings.show_help;
        }
        if esc {
            self.settings.show_help = false;
        }
    }

    fn apply_style(&mut self, ctx: &egui::Context) {
        if self.applied_dark != Some(self.settings.dark) {
            ctx.set_theme(if self.settings.dark {
                egui::Theme::Dark
            } else {
                egui::Theme::Light
            });
            self.applied_dark = Some(self.settings.dark);
        }
        if self.applied_zoom != self.settings.ui_scale {
            ctx.set_zoom_factor(self.settings.ui_scale);
            self.applied_zoom = self.settings.ui_scale;
        }
    }

    /// The whole frame.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        self.apply_style(ui.ctx());
        self.poll_worker();
        self.shortcuts(ui);
        match self.view {
            ViewMode::Full => self.full_ui(ui),
            ViewMode::Arm => {
                egui::CentralPanel::default()
                    .frame(bare(egui::Frame::central_panel(ui.style())))
                    .show(ui, |ui| self.arm_ui(ui));
            }
            ViewMode::Phase => {
                egui::CentralPanel::default()
                    .frame(bare(egui::Frame::central_panel(ui.style())))
                    .show(ui, |ui| {
                        plots::phase_ui(ui, &self.data, &self.params(), self.settings.history)
                    });
            }
            ViewMode::Traces => {
                egui::CentralPanel::default()
                    .frame(bare(egui::Frame::central_panel(ui.style())))
                    .show(ui, |ui| {
                        plots::traces_ui(ui, &self.data, self.settings.history, self.settings.log_v)
                    });
            }
        }
        if self.settings.show_help {
            self.help_ui(ui.ctx());
        }
        if self.maps.open {
            self.maps_ui(ui.ctx());
        }
        if self.running() {
            ui.ctx().request_repaint();
        }
    }

    fn params(&self) -> crate::model::Params {
        self.scenario
            .model()
            .map(|m| m.params)
            .unwrap_or(crate::model::Params::BOOK)
    }

    fn full_ui(&mut self, ui: &mut egui::Ui) {
        let width = ui.available_width();
        egui::Panel::top("toolbar")
            .frame(bare(egui::Frame::side_top_panel(ui.style())))
            .show(ui, |ui| self.toolbar_ui(ui));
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
                            plots::phase_ui(&mut cols[1], &self.data, &self.params(), self.settings.history);
                        });
                    } else {
                        self.arm_ui(ui);
                    }
                });
                plots::traces_ui(ui, &self.data, self.settings.history, self.settings.log_v);
            });
    }

    fn toolbar_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            let running = self.running();
            if ui
                .button(if running { "Pause" } else { "Play" })
                .on_hover_text("Space")
                .clicked()
            {
                self.toggle_play();
            }
            if ui.button("Step").on_hover_text("S: one step of dt").clicked() {
                self.send(Command::Pause);
                self.send(Command::Step(1));
            }
            if ui.button("Reset").on_hover_text("R").clicked() {
                self.reset();
            }
            ui.separator();
            let mut chosen = None;
            egui::ComboBox::from_label("scenario")
                .selected_text(if self.scenario.name.is_empty() {
                    "scenario"
                } else {
                    &self.scenario.name
                })
                .show_ui(ui, |ui| {
                    for (name, _) in PRESETS {
                        if ui.selectable_label(self.scenario.name == name, name).clicked() {
                            chosen = Some(name);
                        }
                    }
                });
            if let Some(name) = chosen
                && let Ok(s) = Scenario::preset(name)
            {
                self.load_scenario(s, &format!("preset {name}"));
            }
            ui.separator();
            ui.label("time scale");
            let mut scale = self.settings.time_scale;
            let slider = egui::Slider::new(&mut scale, 0.1..=100.0).logarithmic(true).suffix("x");
            if ui.add_enabled(!self.settings.as_fast_as_possible, slider).changed() {
                self.set_time_scale(scale);
            }
            if ui
                .checkbox(&mut self.settings.as_fast_as_possible, "as fast as possible")
                .changed()
            {
                self.send(Command::SetTimeScale(self.settings.time_scale()));
            }
            ui.separator();
            let mut everything = self.settings.history == History::Everything;
            ui.label("history");
            if ui.selectable_label(!everything, "last 30 s").clicked() {
                everything = false;
                self.settings.history = History::LastSeconds(30.0);
            }
            if ui.selectable_label(everything, "everything").clicked() {
                self.settings.history = History::Everything;
            }
            ui.checkbox(&mut self.settings.log_v, "log V");
            ui.separator();
            if ui.button(if self.settings.dark { "Light" } else { "Dark" }).clicked() {
                self.settings.dark = !self.settings.dark;
            }
            ui.label("UI scale");
            ui.add(
                egui::DragValue::new(&mut self.settings.ui_scale)
                    .range(0.5..=3.0)
                    .speed(0.01),
            );
            if ui.button("Maps (M)").clicked() {
                self.maps.open = !self.maps.open;
            }
            if ui.button("Help (H)").clicked() {
                self.settings.show_help = !self.settings.show_help;
            }
        });
    }

    fn controls_ui(&mut self, ui: &mut egui::Ui) {
        let mut edited = false;
        let s = &mut self.scenario;
        ui.heading("Swing-up gains (5.21)");
        edited |= ui
            .add(
                egui::Slider::new(&mut s.gains.kp, 0.01..=50.0)
                    .logarithmic(true)
                    .text("kP"),
            )
            .changed();
        edited |= ui
            .add(
                egui::Slider::new(&mut s.gains.kd, 0.01..=10.0)
                    .logarithmic(true)
                    .text("kD"),
            )
            .changed();
        edited |= ui
            .add(
                egui::Slider::new(&mut s.gains.ke, 0.1..=100.0)
                    .logarithmic(true)
                    .text("kE"),
            )
            .changed();
        ui.horizontal(|ui| {
            ui.label("swing-up law");
            edited |= ui
                .selectable_value(&mut s.swing.law, SwingLaw::Energy, "energy (5.33)")
                .changed();
            edited |= ui
                .selectable_value(&mut s.swing.law, SwingLaw::Pfl, "Spong's PFL")
                .changed();
        });
        if s.swing.law == SwingLaw::Pfl {
            edited |= ui
                .add(egui::Slider::new(&mut s.swing.pfl_kp, 1.0..=300.0).text("PFL kp"))
                .changed();
            edited |= ui
                .add(egui::Slider::new(&mut s.swing.pfl_kd, 0.0..=40.0).text("PFL kd"))
                .changed();
        }
        ui.separator();
        ui.heading("Initial state (resets)");
        ui.label("or drag the arm in the view");
        edited |= ui
            .add(egui::Slider::new(&mut s.initial.q1, -PI..=PI).text("q1 (rad)"))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.initial.dq1, -10.0..=10.0).text("dq1 (rad/s)"))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.initial.q2, -PI..=PI).text("q2 (rad)"))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.initial.dq2, -10.0..=10.0).text("dq2 (rad/s)"))
            .changed();
        ui.horizontal(|ui| {
            if ui.button("horizontal at rest").clicked() {
                s.initial = Default::default();
                edited = true;
            }
            if ui.button("hanging at rest").clicked() {
                s.initial = Default::default();
                s.initial.q1 = -FRAC_PI_2;
                edited = true;
            }
        });
        ui.separator();
        ui.heading("Switching box");
        edited |= ui
            .add(egui::Slider::new(&mut s.switch.q1, 0.01..=1.0).text("|q1 - pi/2| <="))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.switch.dq1, 0.01..=2.0).text("|dq1| <="))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.switch.q2, 0.01..=1.0).text("|q2| <="))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.switch.dq2, 0.01..=2.0).text("|dq2| <="))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.switch.lyapunov_level, 0.0..=50.0).text("e'Pe <= (0: off)"))
            .changed();
        ui.separator();
        ui.heading("Balancer");
        ui.horizontal(|ui| {
            edited |= ui
                .selectable_value(&mut s.balance.law, BalanceLaw::Riccati, "Riccati")
                .changed();
            edited |= ui
                .selectable_value(&mut s.balance.law, BalanceLaw::Book, "book K")
                .changed();
            edited |= ui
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
                    edited |= ui
                        .add(egui::DragValue::new(v).range(0.0..=1000.0).speed(0.05))
                        .changed();
                }
            });
            edited |= ui
                .add(
                    egui::Slider::new(&mut s.balance.r, 0.01..=100.0)
                        .logarithmic(true)
                        .text("R"),
                )
                .changed();
        }
        ui.separator();
        ui.heading("Actuator and plant");
        edited |= ui
            .add(egui::Slider::new(&mut s.actuator.torque_limit, 0.0..=20.0).text("torque limit N m (0: none)"))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.friction.shoulder, 0.0..=0.05).text("friction shoulder"))
            .changed();
        edited |= ui
            .add(egui::Slider::new(&mut s.friction.elbow, 0.0..=0.05).text("friction elbow"))
            .changed();
        let dt_ms = s.sim.dt * 1000.0;
        let mut hold = (s.sim.control_period / s.sim.dt).round() as u32;
        let hold_changed = ui
            .add(egui::Slider::new(&mut hold, 0..=50).text(format!("sampled control: x {dt_ms} ms (0: continuous)")))
            .changed();
        if hold_changed {
            s.sim.control_period = f64::from(hold) * s.sim.dt;
            edited = true;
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
        ui.horizontal(|ui| {
            if ui.button("Open").clicked() {
                let path = self.file_path.clone();
                match Scenario::load(&path) {
                    Ok(s) => self.load_scenario(s, &path),
                    Err(e) => self.status = format!("Could not open {path}: {e}"),
                }
            }
            if ui.button("Save").clicked() {
                let path = std::path::PathBuf::from(&self.file_path);
                let text = self.scenario.to_toml();
                self.status = match crate::export::write_atomic(&path, |w| {
                    use std::io::Write;
                    w.write_all(text.as_bytes())?;
                    Ok(())
                }) {
                    Ok(()) => format!("Saved {}.", path.display()),
                    Err(e) => format!("Could not save: {e:#}"),
                };
            }
        });
        if !self.status.is_empty() {
            ui.label(&self.status);
        }
        if edited {
            self.scenario_edited();
        }
    }

    fn indicators_ui(&mut self, ui: &mut egui::Ui) {
        let warn = Color32::from_rgb(240, 150, 60);
        let bad = Color32::from_rgb(240, 90, 80);
        let good = Color32::from_rgb(100, 200, 120);
        if let Some(p) = &self.problem {
            ui.colored_label(bad, format!("This change is not applied: {p}"));
            ui.separator();
        }
        let snap = self.data.snapshot.clone();
        if let Some(snap) = &snap {
            if let Some(why) = &snap.stopped {
                ui.colored_label(bad, RichText::new(why).strong());
                if ui.button("Reset").clicked() {
                    self.reset();
                }
                ui.separator();
            }
            ui.heading("Mode");
            match (snap.sample.mode, snap.switched) {
                (Mode::Balance, Some((t, _))) => {
                    ui.colored_label(
                        good,
                        RichText::new(format!("BALANCE since t = {}", fmt_time(t))).strong(),
                    );
                }
                _ => {
                    ui.label(RichText::new("SWING-UP").strong());
                }
            }
            ui.label(format!("simulated time {}", fmt_time(snap.sample.t)));
            if self.worker.is_some() {
                let achieved = snap.real_time_factor;
                let wanted = match snap.time_scale {
                    TimeScale::Factor(f) => format!("{f:.1}x asked"),
                    TimeScale::AsFastAsPossible => "as fast as possible".to_string(),
                };
                ui.label(format!("real-time factor {achieved:.1}x ({wanted})"));
            } else {
                ui.label("rendered offline (no live simulation)");
            }
            if snap.behind {
                ui.colored_label(warn, "The simulation cannot keep this pace: it runs as fast as it can.");
            }
            ui.separator();
            ui.heading("Now");
            ui.label(format!("V = {:.5}", snap.sample.lyapunov));
            ui.label(format!("E - E_top = {:+.5} J", snap.sample.energy_error));
            ui.label(format!("tau = {:+.4} N m (peak {:.3})", snap.sample.tau, snap.peak_tau));
            match snap.denominator_now {
                Some(m) if m > 0.0 => {
                    ui.label(format!("denominator of (5.33): {m:.5} (positive: the law is defined)"));
                }
                Some(m) => {
                    ui.colored_label(
                        bad,
                        format!("denominator of (5.33): {m:.5}. It has crossed zero: the torque blows up."),
                    );
                }
                None => {
                    ui.label("denominator of (5.33): not in use (balancing or PFL)");
                }
            }
            if snap.min_denominator.is_finite() {
                ui.label(format!("smallest denominator so far: {:.5}", snap.min_denominator));
            }
            ui.label(format!(
                "gains in use: kP = {}, kD = {}, kE = {}",
                snap.gains.kp, snap.gains.kd, snap.gains.ke
            ));
        }
        ui.separator();
        ui.heading("Conditions");
        if let Some(c) = &self.conditions {
            let sf = c.singularity_free;
            if sf.holds() {
                ui.colored_label(good, "(5.29) holds: the swing-up law can never divide by zero.");
            } else {
                ui.colored_label(
                    bad,
                    "(5.29) is broken: kD/kE is too small, so the swing-up law can divide by zero and the torque can blow up.",
                );
            }
            ui.label(format!(
                "kD/kE = {:.4} vs 2 (theta4+theta5) g theta1 = {:.4}",
                sf.lhs, sf.rhs
            ));
            let r = c.region;
            let (words, tone) = c.region_verdict.indicator();
            let colour = match tone {
                crate::summary::Tone::Good => good,
                crate::summary::Tone::Warning => warn,
                crate::summary::Tone::Bad => bad,
            };
            ui.colored_label(colour, words);
            ui.label(format!("V(0) = {:.4} vs kE c^2/2 = {:.4}", r.rhs, r.lhs));
            if !c.controllable {
                ui.colored_label(bad, "(A, B) is not controllable: no linear balancer exists.");
            }
            match &c.balancer {
                Some((k, _)) => {
                    ui.label(format!(
                        "balancer K = [{:.2}, {:.2}, {:.2}, {:.2}]",
                        k[0], k[1], k[2], k[3]
                    ));
                }
                None => {
                    ui.label("no balancer: the swing-up runs for ever");
                }
            }
        }
    }

    /// The arm view, drawn by our pipeline through a paint callback; drag a link to
    /// pose the initial state.
    fn arm_ui(&mut self, ui: &mut egui::Ui) {
        let size = ui.available_size().max(Vec2::splat(32.0));
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::drag());
        let lengths = self
            .scenario
            .model()
            .map(|m| m.lengths)
            .unwrap_or(crate::model::Params::BOOK.default_lengths());
        let layout = ArmLayout::new(glam::Vec2::new(rect.width(), rect.height()), lengths);
        let (mut q1, mut q2, tau) = match self.data.latest {
            Some(s) => (s.state.q1, s.state.q2, s.tau),
            None => (self.scenario.initial.q1, self.scenario.initial.q2, 0.0),
        };
        // Dragging poses the initial state: near the elbow moves link 1, else link 2.
        if let Some(pos) = response.interact_pointer_pos() {
            let p = glam::Vec2::new(pos.x - rect.left(), pos.y - rect.top());
            if response.drag_started() {
                // Start from the pose on screen: grab the link nearer the pointer.
                self.scenario.initial.q1 = crate::model::wrap_angle(q1);
                self.scenario.initial.q2 = crate::model::wrap_angle(q2);
                let (elbow, tip) = layout.joints(lengths, q1, q2);
                self.drag = Some(if p.distance(elbow) < p.distance(tip) {
                    Drag::Link1
                } else {
                    Drag::Link2
                });
                self.send(Command::Pause);
            }
            let d = (p - layout.shoulder) / layout.scale;
            let world = glam::DVec2::new(f64::from(d.x), -f64::from(d.y));
            match self.drag {
                Some(Drag::Link1) => self.scenario.initial.q1 = world.y.atan2(world.x),
                Some(Drag::Link2) => {
                    let q1 = self.scenario.initial.q1;
                    let e = glam::DVec2::from(crate::model::joints(lengths, q1, 0.0).0);
                    let rel = world - e;
                    self.scenario.initial.q2 = crate::model::wrap_angle(rel.y.atan2(rel.x) - q1);
                }
                None => {}
            }
            self.scenario.initial.dq1 = 0.0;
            self.scenario.initial.dq2 = 0.0;
        }
        if self.drag.is_some() {
            q1 = self.scenario.initial.q1;
            q2 = self.scenario.initial.q2;
            if response.drag_stopped() {
                self.drag = None;
                self.scenario_edited();
                self.send(Command::Play);
            }
        }
        let visuals = ui.visuals();
        ui.painter().rect_filled(rect, 4.0, visuals.extreme_bg_color);
        let trail: Vec<[f64; 2]> = if self.drag.is_some() {
            Vec::new()
        } else {
            self.data.trail.iter().map(|p| [p[1], p[2]]).collect()
        };
        let scene = ArmScene {
            lengths,
            q1,
            q2,
            tau,
            tau_full_scale: 5.0,
            trail,
            palette: ArmPalette::new(visuals.dark_mode),
            show_ghost: true,
        };
        let shapes = scene.shapes(layout.size);
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            ArmCallback {
                shapes,
                size_points: layout.size,
            },
        ));
        ui.painter().text(
            rect.left_top() + Vec2::new(8.0, 6.0),
            egui::Align2::LEFT_TOP,
            format!("tau = {tau:+.2} N m"),
            egui::FontId::proportional(13.0),
            visuals.text_color(),
        );
    }

    /// The Maps window: which starts or gains swing up, computed in the background.
    fn maps_ui(&mut self, ctx: &egui::Context) {
        let mut open = self.maps.open;
        let mut load = None;
        let current = self.scenario.clone();
        egui::Window::new("Maps")
            .open(&mut open)
            .default_width(420.0)
            .default_height(520.0)
            .show(ctx, |ui| {
                load = self.maps.ui(ui, &current);
            });
        self.maps.open = open;
        if let Some(s) = load {
            self.load_scenario(s, "the run of a map cell");
        }
    }

    fn help_ui(&mut self, ctx: &egui::Context) {
        let mut open = self.settings.show_help;
        egui::Window::new("Keys")
            .open(&mut open)
            .collapsible(false)
            .resizable(false)
            .anchor(egui::Align2::CENTER_CENTER, [0.0, 0.0])
            .show(ctx, |ui| {
                egui::Grid::new("keys").num_columns(2).show(ui, |ui| {
                    for (k, what) in [
                        ("Space", "play / pause"),
                        ("R", "reset to the initial state"),
                        ("S", "single step"),
                        ("+ / -", "time scale up / down"),
                        ("F", "fullscreen"),
                        ("Ctrl+S", "screenshot of the window (PNG)"),
                        ("M", "maps: which starts or gains swing up"),
                        ("H or F1", "this help"),
                        ("drag the arm", "pose the initial state"),
                    ] {
                        ui.label(RichText::new(k).strong());
                        ui.label(what);
                        ui.end_row();
                    }
                });
            });
        self.settings.show_help = open;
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
