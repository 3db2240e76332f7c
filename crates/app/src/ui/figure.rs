//! The book's figures 5.2, 5.3 and 5.4, redrawn from a run: the book's panels in the
//! book's layout, and under them one line per claim of the text, the book's value
//! beside ours, computed from the run shown (never typed in). The same drawing serves
//! `pendubot figure` (offscreen) and the app's Book window (the app's traces).

use egui::{Color32, RichText, Vec2, vec2};
use egui_plot::{Corner, GridInput, GridMark, Legend, Line, Plot, PlotPoints, VLine};

use super::data::ViewData;
use super::map_view::{mark_label, marks_125};
use super::plots::{Overlay, compare_colours, homoclinic, series, simplify, units_per_pixel};
use pendubot_core::control::EnergySwingUp;
use pendubot_core::model::Params;
use pendubot_core::scenario::{PlantSection, Scenario, ScenarioError, SpeedWord};
use pendubot_core::sim::{Trace, TraceSet};

/// One of the book's figures of chapter 5.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// 5.2: angles and speeds of the simulation.
    Angles,
    /// 5.3: energy, Lyapunov function, phase plot and control law of the simulation.
    Energy,
    /// 5.4: the experiment.
    Experiment,
}

impl Figure {
    pub const ALL: [Figure; 3] = [Figure::Angles, Figure::Energy, Figure::Experiment];

    /// The book's number, e.g. "5.2".
    pub fn number(self) -> &'static str {
        match self {
            Figure::Angles => "5.2",
            Figure::Energy => "5.3",
            Figure::Experiment => "5.4",
        }
    }

    pub fn parse(text: &str) -> Option<Figure> {
        Figure::ALL.into_iter().find(|f| f.number() == text)
    }

    /// The book's caption.
    pub(crate) fn caption(self) -> &'static str {
        match self {
            Figure::Angles | Figure::Energy => "Simulation results",
            Figure::Experiment => "Experimental results",
        }
    }

    /// The preset that runs what the book shows (section 5.7 or 5.8).
    pub fn preset(self) -> &'static str {
        match self {
            Figure::Angles | Figure::Energy => "book-sim",
            Figure::Experiment => "book-experiment",
        }
    }

    /// The book's time axis, seconds.
    pub fn span(self) -> f64 {
        match self {
            Figure::Angles | Figure::Energy => 200.0,
            Figure::Experiment => 25.0,
        }
    }

    /// The four panels, rows first, as the book lays them out.
    fn panels(self) -> [[Panel; 2]; 2] {
        use Quantity::*;
        match self {
            Figure::Angles => [
                [Panel::Time(Q1, "Angle q1"), Panel::Time(Dq1, "Angular velocity dq1")],
                [Panel::Time(Q2, "Angle q2"), Panel::Time(Dq2, "Angular velocity dq2")],
            ],
            Figure::Energy => [
                [
                    Panel::Time(EnergyError, "Energy function: E - E_top"),
                    Panel::Time(Lyapunov, "Lyapunov function: V"),
                ],
                [Panel::Phase("Phase plot of link 2"), Panel::Time(Tau, "Control law")],
            ],
            Figure::Experiment => [
                [Panel::Time(Q1, "Angle q1 [rad]"), Panel::Time(Q2, "Angle q2 [rad]")],
                [
                    Panel::Time(Dq1, "Angular velocity dq1 [rad/s]"),
                    Panel::Phase("Phase plot"),
                ],
            ],
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Quantity {
    Q1,
    Dq1,
    Q2,
    Dq2,
    EnergyError,
    Lyapunov,
    Tau,
}

impl Quantity {
    fn axis(self) -> &'static str {
        match self {
            Quantity::Q1 => "q1 [rad]",
            Quantity::Dq1 => "dq1 [rad/s]",
            Quantity::Q2 => "q2 [rad]",
            Quantity::Dq2 => "dq2 [rad/s]",
            Quantity::EnergyError => "E - E_top [J]",
            Quantity::Lyapunov => "V",
            Quantity::Tau => "tau1 [N m]",
        }
    }

    fn trace(self, t: &TraceSet) -> &Trace {
        match self {
            Quantity::Q1 => &t.q1,
            Quantity::Dq1 => &t.dq1,
            Quantity::Q2 => &t.q2,
            Quantity::Dq2 => &t.dq2,
            Quantity::EnergyError => &t.energy_error,
            Quantity::Lyapunov => &t.lyapunov,
            Quantity::Tau => &t.tau,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Panel {
    /// A quantity against time, with the panel's title.
    Time(Quantity, &'static str),
    /// Link 2's phase plot, q2 unwrapped against dq2.
    Phase(&'static str),
}

/// One claim of the text: its words, the book's value, and ours from the run shown.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    pub(crate) claim: String,
    pub(crate) book: String,
    pub(crate) ours: String,
}

impl Claim {
    /// The claim as one line of text (what `pendubot figure` prints).
    pub fn line(&self) -> String {
        format!("{}: book {}; ours {}", self.claim, self.book, self.ours)
    }

    fn new(claim: &str, book: &str, ours: String) -> Claim {
        Claim {
            claim: claim.to_string(),
            book: book.to_string(),
            ours,
        }
    }
}

/// What a figure draws: a run's traces over the book's span, and the claims.
pub struct FigureData<'a> {
    pub(crate) figure: Figure,
    /// The time axis shown, seconds (the book's, unless a test asks for less).
    pub(crate) span: f64,
    pub(crate) traces: &'a TraceSet,
    /// (t, q2 unwrapped, dq2), see [`ViewData::book_phase`].
    pub(crate) phase: &'a [[f64; 3]],
    pub(crate) params: Params,
    pub claims: Vec<Claim>,
    /// What the run shown is, and how it differs from the book's.
    pub(crate) note: String,
    /// A compared run drawn over this one (the app's Book window under `--compare`).
    pub compared: Option<Overlay<'a>>,
}

impl<'a> FigureData<'a> {
    /// The figure of the run in `data`, made from `scenario`, over `span` seconds.
    pub fn new(figure: Figure, span: f64, data: &'a ViewData, scenario: &Scenario) -> Result<Self, ScenarioError> {
        // The theory's conditions and the homoclinic orbit are the controller's model's.
        let (params, _) = scenario.control_model()?;
        let law = EnergySwingUp::new(params, scenario.gains()?);
        let x0 = scenario.initial_state()?;
        let traces = &data.traces;
        let run = Run { traces, span };
        let singular = law.singularity_free();
        let singular = format!(
            "kD/kE = {:.3} {} {:.3}: {}",
            singular.lhs,
            if singular.holds() { ">" } else { "<=" },
            singular.rhs,
            if singular.holds() { "holds" } else { "broken" }
        );
        let claims = match figure {
            Figure::Angles => vec![
                Claim::new(
                    "The first link q1 converges to pi/2",
                    "1.571 rad",
                    run.last(&traces.q1, "rad", 3),
                ),
                Claim::new(
                    "Switching to the linear controller occurs at about t = 160 s",
                    "about 160 s",
                    run.switch(),
                ),
                Claim::new(
                    "Then the system stops at its unstable top position",
                    "dq1 = dq2 = 0",
                    format!(
                        "dq1 = {}, dq2 = {} rad/s at t = {:.1} s",
                        num(traces.dq1.last()),
                        num(traces.dq2.last()),
                        run.now()
                    ),
                ),
            ],
            Figure::Energy => vec![
                Claim::new(
                    "The law brings the state to the homoclinic orbit (5.20)",
                    "q1 = pi/2, dq1 = 0, E = E_top",
                    match data.snapshot.as_ref().and_then(|s| s.switched) {
                        Some((t, x)) => format!(
                            "switch at t = {t:.1} s: q1 - pi/2 = {:.3}, dq1 = {:.3}, E - E_top = {:.4} J",
                            x.q1 - std::f64::consts::FRAC_PI_2,
                            x.dq1,
                            params.energy(&x) - params.energy_top()
                        ),
                        None => format!("no switch (t = {:.1} s)", run.now()),
                    },
                ),
                Claim::new(
                    "E - E_top goes to zero: E goes to the energy at the top",
                    "0 J",
                    run.last(&traces.energy_error, "J", 4),
                ),
                Claim::new(
                    "The control law tau1 is different from zero",
                    "small, nonzero",
                    run.range_before_switch(&traces.tau, "N m"),
                ),
                Claim::new(
                    "Then the control law is going to zero",
                    "0 N m",
                    run.last(&traces.tau, "N m", 4),
                ),
            ],
            Figure::Experiment => {
                let region = law.region(&x0);
                vec![
                    Claim::new(
                        "Switching to the linear controller occurs at t = 15 s",
                        "15 s",
                        run.switch(),
                    ),
                    Claim::new(
                        "dq1 reaches about -120 rad/s",
                        "about -120 rad/s",
                        run.range(&traces.dq1, "rad/s"),
                    ),
                    Claim::new("q2 winds to about -6 rad", "about -6 rad", run.range(&traces.q2, "rad")),
                    Claim::new("(5.29) broken by the experiment gains", "broken", singular),
                    Claim::new(
                        "The initial conditions lie outside the region (5.32)",
                        "V(0) >= kE c^2 / 2",
                        format!(
                            "V(0) = {:.2} {} {:.2}: {}",
                            region.rhs,
                            if region.holds() { "<" } else { ">=" },
                            region.lhs,
                            if region.holds() { "inside" } else { "outside" }
                        ),
                    ),
                ]
            }
        };
        let start = format!(
            "(q1, dq1, q2, dq2)(0) = ({:.3}, {:.3}, {:.3}, {:.3})",
            x0.q1, x0.dq1, x0.q2, x0.dq2
        );
        let note = match figure {
            Figure::Experiment => format!(
                "Book: an experiment on the real pendubot (Illinois). Ours: scenario {} simulated on {}, {start}, kP = {}, kD = {}, kE = {}.",
                scenario.name,
                match plant_words(scenario) {
                    words if words.is_empty() => "the ideal plant".to_string(),
                    words => format!("a guessed real plant ({words})"),
                },
                scenario.gains.kp,
                scenario.gains.kd,
                scenario.gains.ke
            ),
            _ => format!(
                "Book: MATLAB/SIMULINK. Ours: scenario {}, {start}, kP = {}, kD = {}, kE = {}.",
                scenario.name, scenario.gains.kp, scenario.gains.kd, scenario.gains.ke
            ),
        };
        Ok(FigureData {
            figure,
            span,
            traces,
            phase: &data.book_phase,
            params,
            claims,
            note,
            compared: None,
        })
    }
}

/// How a scenario's plant differs from the book's ideal loop, in a few words (empty:
/// it does not).
fn plant_words(s: &Scenario) -> String {
    let mut parts = Vec::new();
    if s.sim.control_period > 0.0 {
        parts.push(format!("control at {} Hz", (1.0 / s.sim.control_period).round()));
    }
    let se = &s.sensor;
    if se.encoder_counts > 0.0 {
        parts.push(format!("encoders of {} counts/rev", se.encoder_counts));
    }
    if se.speed == SpeedWord::Difference {
        parts.push("speeds by difference".to_string());
    }
    if [se.noise_q1, se.noise_q2, se.noise_dq1, se.noise_dq2] != [0.0; 4] {
        parts.push("sensor noise".to_string());
    }
    if se.delay > 0.0 {
        parts.push(format!("a delay of {} s", se.delay));
    }
    let a = &s.actuator;
    if a.response != 1.0 || a.time_constant > 0.0 || a.torque_noise > 0.0 {
        parts.push("a motor that lags or is noisy".to_string());
    }
    if a.torque_limit > 0.0 {
        parts.push(format!("torque limit {} N m", a.torque_limit));
    }
    if s.plant != PlantSection::default() {
        parts.push("a plant unlike the model".to_string());
    }
    let f = &s.friction;
    if [f.shoulder, f.elbow, f.coulomb_shoulder, f.coulomb_elbow] != [0.0; 4] {
        parts.push("joint friction".to_string());
    }
    if !s.disturbance.pulse.is_empty() {
        parts.push(format!("{} torque pulse(s)", s.disturbance.pulse.len()));
    }
    parts.join(", ")
}

/// A number for a claim: fixed digits, or an exponent for the very small.
fn num(v: f32) -> String {
    let v = f64::from(v);
    if v != 0.0 && v.abs() < 1e-3 {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}

/// The run behind a figure, read from its traces.
struct Run<'a> {
    traces: &'a TraceSet,
    span: f64,
}

impl Run<'_> {
    /// The time of the newest sample.
    fn now(&self) -> f64 {
        self.traces.last_time()
    }

    fn last(&self, trace: &Trace, unit: &str, digits: usize) -> String {
        if trace.is_empty() {
            return "no run yet".to_string();
        }
        let v = f64::from(trace.last());
        let v = if v != 0.0 && v.abs() < 10f64.powi(-(digits as i32)) {
            format!("{v:.2e}")
        } else {
            format!("{v:.digits$}")
        };
        format!("{v} {unit} at t = {:.1} s", self.now())
    }

    /// The smallest and largest values over the span.
    fn range(&self, trace: &Trace, unit: &str) -> String {
        match extremes(trace, self.span) {
            Some([lo, hi]) => format!("from {lo:.2} to {hi:.2} {unit}"),
            None => "no run yet".to_string(),
        }
    }

    /// As [`Self::range`], over the swing-up only (up to the switch, if any).
    fn range_before_switch(&self, trace: &Trace, unit: &str) -> String {
        let until = self.traces.switches.first().map_or(self.now(), |&t| t).min(self.span);
        let run = Run {
            traces: self.traces,
            span: until,
        };
        format!("{} before t = {until:.1} s", run.range(trace, unit))
    }

    fn switch(&self) -> String {
        let now = self.now();
        match self.traces.switches.first() {
            Some(&t) if t <= self.span + 1e-9 => format!("{t:.3} s"),
            Some(&t) => format!("never within {} s (at {t:.3} s)", self.span),
            None if now + 1e-9 >= self.span => format!("never within {} s", self.span),
            None => format!("not yet (t = {now:.1} s)"),
        }
    }
}

/// The extremes of `trace` over `[0, span]`, from its pyramid (every extreme survives
/// decimation); fine columns so that at most a few samples at the end are unread.
pub(crate) fn extremes(trace: &Trace, span: f64) -> Option<[f64; 2]> {
    let d = trace.decimate(0.0, span, pendubot_core::sim::LEVEL_CAPACITY / 4);
    d.points.iter().fold(None, |acc, p| {
        let [lo, hi] = acc.unwrap_or([p[1], p[1]]);
        Some([lo.min(p[1]), hi.max(p[1])])
    })
}

/// The figure filling `ui`: the caption, the four panels, the claims and the note.
pub(crate) fn figure_ui(ui: &mut egui::Ui, data: &FigureData) {
    let size = ui.available_size();
    let spacing = ui.spacing().item_spacing;
    let row = ui.text_style_height(&egui::TextStyle::Body) + spacing.y + 2.0;
    // The claims' grid (a header and a line each) and the note under the panels.
    let below = row * (data.claims.len() as f32 + 2.0) + 2.0 * spacing.y;
    let dark = ui.visuals().dark_mode;
    ui.vertical(|ui| {
        let caption = ui.label(
            RichText::new(format!("Figure {}: {}", data.figure.number(), data.figure.caption()))
                .size(15.0)
                .strong(),
        );
        let plots = (size.y - caption.rect.height() - below - spacing.y).max(160.0);
        // Room on the right for the last time mark's number, centred on the edge.
        let cell = vec2(
            ((size.x - spacing.x - 16.0) / 2.0).max(80.0),
            ((plots - spacing.y) / 2.0).max(80.0),
        );
        for (r, panels) in data.figure.panels().into_iter().enumerate() {
            ui.horizontal(|ui| {
                for (c, panel) in panels.into_iter().enumerate() {
                    ui.allocate_ui(cell, |ui| panel_ui(ui, data, panel, 2 * r + c, cell, dark));
                }
            });
        }
        claims_ui(ui, data);
        ui.label(RichText::new(&data.note).small());
    });
}

/// The figure as a whole frame (the headless path): white for print unless dark.
pub fn figure_frame_ui(ui: &mut egui::Ui, data: &FigureData) {
    super::look::print_frame_ui(ui, |ui| figure_ui(ui, data));
}

/// Time and angle marks far enough apart that egui_plot draws their numbers in full
/// (it fades x labels closer than 80 points).
fn x_marks(mut input: GridInput) -> Vec<GridMark> {
    input.base_step_size *= 1.5;
    marks_125(input)
}

fn line_colour(dark: bool) -> Color32 {
    if dark {
        Color32::from_rgb(110, 170, 250)
    } else {
        Color32::from_rgb(0, 60, 170)
    }
}

fn panel_ui(ui: &mut egui::Ui, data: &FigureData, panel: Panel, index: usize, cell: Vec2, dark: bool) {
    let title = match panel {
        Panel::Time(_, t) | Panel::Phase(t) => t,
    };
    ui.vertical(|ui| {
        let label = ui.label(RichText::new(title).strong());
        let height = (cell.y - label.rect.height() - ui.spacing().item_spacing.y).max(40.0);
        let ppp = f64::from(ui.ctx().pixels_per_point());
        let size_px = [f64::from(cell.x) * ppp, f64::from(height) * ppp];
        let plot = Plot::new(("figure", data.figure.number(), index))
            .width(cell.x)
            .height(height)
            .y_axis_min_width(40.0)
            .x_grid_spacer(x_marks)
            .y_grid_spacer(marks_125)
            .x_axis_formatter(mark_label)
            .y_axis_formatter(mark_label)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .allow_double_click_reset(false)
            .show_x(false)
            .show_y(false);
        // A legend of the two runs' names only where there are two.
        let plot = match &data.compared {
            Some(_) => plot.legend(Legend::default().position(Corner::LeftTop)),
            None => plot,
        };
        let names = data.compared.as_ref().map(|o| o.names);
        match panel {
            Panel::Time(quantity, _) => {
                plot.x_axis_label("Time [s]")
                    .y_axis_label(quantity.axis())
                    .show(ui, |plot| {
                        plot.set_plot_bounds_x(0.0..=data.span);
                        plot.set_auto_bounds([false, true]);
                        let points = series(quantity.trace(data.traces), 0.0, data.span, size_px, |v| v);
                        plot.line(
                            Line::new(names.map_or(quantity.axis(), |n| n[0]), PlotPoints::from(points))
                                .color(line_colour(dark))
                                .width(1.2),
                        );
                        if let Some(o) = &data.compared {
                            let points = series(quantity.trace(&o.data.traces), 0.0, data.span, size_px, |v| v);
                            plot.line(
                                Line::new(o.names[1], PlotPoints::from(points))
                                    .color(compare_colours()[0])
                                    .width(1.2),
                            );
                        }
                        for &t in data.traces.switches.iter().filter(|&&t| t <= data.span) {
                            plot.vline(
                                VLine::new("switched", t)
                                    .color(Color32::from_rgb(40, 160, 80))
                                    .width(1.0),
                            );
                        }
                    });
            }
            Panel::Phase(_) => {
                let path = phase_path(data.phase, data.span);
                let units = units_per_pixel(&path, None, size_px);
                let path = simplify(&path, units, 0.2);
                let (lo, hi) = path
                    .iter()
                    .fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
                plot.x_axis_label("Angle q2 [rad]")
                    .y_axis_label("dq2 [rad/s]")
                    .show(ui, |plot| {
                        // The homoclinic orbit (5.20) around every upright of link 2 the
                        // unwrapped path passes (a handful at most).
                        let turns = |x: f64| (x / std::f64::consts::TAU).round() as i64;
                        let (k0, k1) = (turns(lo), turns(hi));
                        if k1 - k0 < 8 {
                            let orbit = Color32::from_rgb(150, 150, 160);
                            for k in k0..=k1 {
                                let shift = k as f64 * std::f64::consts::TAU;
                                for half in homoclinic(&data.params, 128) {
                                    let half: Vec<[f64; 2]> = half.iter().map(|p| [p[0] + shift, p[1]]).collect();
                                    plot.line(
                                        Line::new("homoclinic orbit (5.20)", PlotPoints::from(half))
                                            .color(orbit)
                                            .width(1.0),
                                    );
                                }
                            }
                        }
                        plot.line(
                            Line::new(names.map_or("link 2", |n| n[0]), PlotPoints::from(path))
                                .color(line_colour(dark))
                                .width(1.0),
                        );
                        if let Some(o) = &data.compared {
                            let path = simplify(&phase_path(&o.data.book_phase, data.span), units, 0.2);
                            plot.line(
                                Line::new(o.names[1], PlotPoints::from(path))
                                    .color(compare_colours()[0])
                                    .width(1.0),
                            );
                        }
                    });
            }
        }
    });
}

fn claims_ui(ui: &mut egui::Ui, data: &FigureData) {
    egui::Grid::new(("figure claims", data.figure.number()))
        .num_columns(3)
        .spacing([16.0, 2.0])
        .striped(true)
        .show(ui, |ui| {
            ui.label(RichText::new("The text says").strong());
            ui.label(RichText::new("book").strong());
            ui.label(RichText::new("ours (this run)").strong());
            ui.end_row();
            for c in &data.claims {
                ui.label(&c.claim);
                ui.label(&c.book);
                ui.label(&c.ours);
                ui.end_row();
            }
        });
}

/// The phase path `(q2, dq2)` of samples `(t, q2, dq2)` up to the figure's span.
fn phase_path(phase: &[[f64; 3]], span: f64) -> Vec<[f64; 2]> {
    phase
        .iter()
        .filter(|p| p[0] <= span + 1e-9)
        .map(|p| [p[1], p[2]])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::headless::Recording;

    #[test]
    fn figures_parse_by_their_book_numbers() {
        for f in Figure::ALL {
            assert_eq!(Figure::parse(f.number()), Some(f));
        }
        assert_eq!(Figure::parse("5.9"), None);
        assert_eq!(Figure::parse("all"), None);
    }

    #[test]
    fn the_claims_are_the_runs_own_numbers() {
        // Link 1 a little below the top: the switch comes within seconds.
        let mut scenario = Scenario::preset("book-sim").expect("preset");
        scenario.set("initial.q1=1.2").expect("q1");
        let mut rec = Recording::new(scenario.clone()).expect("valid");
        rec.advance_to(5.0).expect("no divergence");
        let (t, _) = rec.sim.switched().expect("it switches");
        let data = FigureData::new(Figure::Angles, 5.0, rec.app.data(), &scenario).expect("figure");
        assert!(t > 1.0, "not at the start: {t}");
        assert_eq!(data.claims[1].ours, format!("{t:.3} s"));
        let last = rec.sim.state();
        assert_eq!(data.claims[0].ours, format!("{:.3} rad at t = 5.0 s", last.q1 as f32));
        // The extremes are those of the samples: link 2's speed over the run.
        let data = FigureData::new(Figure::Experiment, 5.0, rec.app.data(), &scenario).expect("figure");
        let [lo, hi] = extremes(&rec.app.data().traces.q2, 5.0).expect("extremes");
        assert_eq!(data.claims[2].ours, format!("from {lo:.2} to {hi:.2} rad"));
        assert!(lo <= 0.0 && hi >= 0.0, "the start is among them: {lo} {hi}");
        // (5.29) with the simulation gains holds, barely (0.200 > 0.192).
        assert_eq!(data.claims[3].ours, "kD/kE = 0.200 > 0.192: holds");
        // The state at the switch is the simulation's.
        let (_, x) = rec.sim.switched().expect("switched");
        let data = FigureData::new(Figure::Energy, 5.0, rec.app.data(), &scenario).expect("figure");
        let top = scenario.model().expect("model").params;
        let e = top.energy(&x) - top.energy_top();
        assert!(
            data.claims[0].ours.ends_with(&format!("E - E_top = {e:.4} J")),
            "{}",
            data.claims[0].ours
        );
        // Before the span is reached nothing is claimed about "never".
        let empty = Recording::new(scenario.clone()).expect("valid");
        let data = FigureData::new(Figure::Angles, 5.0, empty.app.data(), &scenario).expect("figure");
        assert_eq!(data.claims[1].ours, "not yet (t = 0.0 s)");
    }
}
