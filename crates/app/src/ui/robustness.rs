//! The Robustness window: the current scenario's score under a protocol, computed on
//! a background thread whenever the scenario changes (after a short pause, so that a
//! dragged slider starts one job, not one per frame). The deterministic criteria come
//! first (one run per level), then the repeated noisy ones; a newer change cancels
//! the job in flight. The UI only reads the latest finished pass.

use std::time::{Duration, Instant};

use super::Shared;
use crate::jobs::{Job, JobState, Outbox};
use crate::ui::robustness_picture::{Picture, picture_ui};
use pendubot_batch::robustness::{
    Engine, Protocol, RobustnessError, RunRecord, RunSpec, Scores, protocol_names, scores, why_overall_zero, why_zero,
};
use pendubot_core::scenario::Scenario;

/// How long the scenario must stay unchanged before a job starts.
pub(crate) const DEBOUNCE: Duration = Duration::from_millis(400);

/// A finished pass of a job: every record so far.
struct Pass {
    records: Vec<RunRecord>,
    /// Every criterion is in (the noisy ones too).
    full: bool,
}

/// The latest finished pass, as shown.
pub struct Outcome {
    pub scores: Scores,
    /// Why each criterion that is in scored 0 (None: it did not, or is not in yet), and
    /// why the overall score is 0: the report's sentences.
    pub(crate) why_zero: Vec<Option<String>>,
    pub(crate) why_overall_zero: Option<String>,
    /// Which criteria are in (the coarse pass leaves out the repeated ones).
    pub(crate) done: Vec<bool>,
    /// Every criterion is in.
    pub full: bool,
    picture: Picture,
}

pub struct RobustnessPanel {
    pub(crate) open: bool,
    /// The protocol's name (a built-in one).
    pub(crate) protocol: String,
    /// The user picked the protocol; until then it follows the scenario (see
    /// [`suggested_protocol`]).
    pub(crate) chosen: bool,
    /// The seed of the noise and pulse draws (the CLI's default).
    pub(crate) seed: u32,
    pub(crate) debounce: Duration,
    /// The scenario and protocol last seen, and when they last changed (None: no
    /// request pending).
    seen: Option<(Scenario, String)>,
    changed_at: Option<Instant>,
    /// The protocol, scenario name and nominal scenario of the job or result shown.
    target: Option<(Protocol, String, Scenario)>,
    /// The job in flight: its passes arrive in turn; dropping it cancels it.
    job: Option<Job<Pass, RobustnessError>>,
    /// The latest finished pass for `target`.
    pub outcome: Option<Outcome>,
    pub(crate) message: String,
}

/// The protocol the window opens on for `scenario`: `book` for a controller built for
/// the book's pendubot (its model's thetas are the book's), whose minutes-long
/// swing-ups no DFKI protocol's 10 s horizon sees the end of; `dfki-v1` for any other.
pub(crate) fn suggested_protocol(scenario: &Scenario) -> &'static str {
    let book = pendubot_core::model::Params::BOOK.theta;
    let built_for_book = scenario.model().is_ok_and(|m| {
        m.params
            .theta
            .iter()
            .zip(book)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * b.abs())
    });
    if built_for_book { "book" } else { "dfki-v1" }
}

impl Default for RobustnessPanel {
    fn default() -> Self {
        Self {
            open: false,
            protocol: "dfki-v1".into(),
            chosen: false,
            seed: 0,
            debounce: DEBOUNCE,
            seen: None,
            changed_at: None,
            target: None,
            job: None,
            outcome: None,
            message: String::new(),
        }
    }
}

impl RobustnessPanel {
    /// Picks the protocol, as the window's menu does: it no longer follows the
    /// scenario.
    pub fn choose_protocol(&mut self, name: &str) {
        self.protocol = name.to_string();
        self.chosen = true;
    }

    /// The protocol the window scores under.
    pub fn protocol(&self) -> &str {
        &self.protocol
    }

    #[cfg(test)]
    pub(crate) fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// The protocol of the job or result shown.
    #[cfg(test)]
    pub(crate) fn shown_protocol(&self) -> Option<&Protocol> {
        self.target.as_ref().map(|(p, _, _)| p)
    }

    /// Notes `current`; once it has stayed the same for the debounce time, starts a
    /// job for it unless the protocol sees no difference from the one shown.
    fn watch(&mut self, ctx: &egui::Context, current: &Scenario) {
        let now = Instant::now();
        let unchanged = self
            .seen
            .as_ref()
            .is_some_and(|(s, p)| s == current && *p == self.protocol);
        if !unchanged {
            // The first look computes at once; later changes wait for a pause.
            self.changed_at = Some(if self.seen.is_none() { now - self.debounce } else { now });
            self.seen = Some((current.clone(), self.protocol.clone()));
        }
        if let Some(at) = self.changed_at {
            let waited = now.duration_since(at);
            if waited >= self.debounce {
                self.changed_at = None;
                self.request(current);
            } else {
                ctx.request_repaint_after(self.debounce - waited);
            }
        }
    }

    /// Starts a job for `scenario` unless the one shown is for the same nominal
    /// scenario (the protocol owns the plant, start and step: a change there is moot).
    fn request(&mut self, scenario: &Scenario) {
        let protocol = match Protocol::load(&self.protocol) {
            Ok(p) => p,
            Err(e) => {
                self.fail(e.to_string());
                return;
            }
        };
        let engine = match Engine::new(protocol.clone(), scenario, self.seed) {
            Ok(e) => e,
            Err(e) => {
                self.fail(e.to_string());
                return;
            }
        };
        if let Some((p, _, nominal)) = &self.target
            && *p == protocol
            && nominal == engine.nominal()
        {
            return;
        }
        let name = if scenario.name.is_empty() {
            "the edited scenario".to_string()
        } else {
            scenario.name.clone()
        };
        self.target = Some((protocol, name, engine.nominal().clone()));
        self.outcome = None;
        self.start(engine);
    }

    fn fail(&mut self, message: String) {
        self.job = None;
        self.target = None;
        self.outcome = None;
        self.message = message;
    }

    fn start(&mut self, engine: Engine) {
        // A job replaced is dropped here, which cancels it.
        self.job = None;
        let spawned = Job::spawn("robustness", move |stop, out: &Outbox<Pass, RobustnessError>| {
            // The job's token ends the runs, within a few thousand steps of a run.
            let engine = engine.stopped_by(stop.clone());
            let repeated = |s: &RunSpec| engine.protocol().criteria[s.criterion].repetitions > 1;
            let (noisy, deterministic): (Vec<RunSpec>, Vec<RunSpec>) = engine.specs().into_iter().partition(repeated);
            let mut records = Vec::with_capacity(noisy.len() + deterministic.len());
            for (specs, full) in [(deterministic, false), (noisy, true)] {
                if specs.is_empty() && !full {
                    continue;
                }
                records.extend(engine.run_cpu_specs(&specs, &mut |_: &[RunRecord]| Ok(()))?);
                let pass = Pass {
                    records: records.clone(),
                    full,
                };
                if !out.send(pass) {
                    break;
                }
            }
            Ok(())
        });
        match spawned {
            Ok(job) => {
                self.message = String::new();
                self.job = Some(job);
            }
            Err(e) => self.message = e.to_string(),
        }
    }

    /// Takes in finished passes.
    pub(crate) fn poll(&mut self, ctx: &egui::Context) {
        let (Some(job), Some((protocol, name, _))) = (&self.job, &self.target) else {
            return;
        };
        let delivered = job.poll();
        let mut done = false;
        for pass in delivered.results {
            let scores = scores(protocol, &pass.records);
            let done_criteria: Vec<bool> = (0..protocol.criteria.len())
                .map(|c| pass.full || pass.records.iter().any(|r| r.spec.criterion == c))
                .collect();
            let mut picture = Picture::new(protocol, name, &pass.records, &scores);
            for (panel, (criterion, &in_)) in picture
                .panels
                .iter_mut()
                .zip(protocol.criteria.iter().zip(&done_criteria))
            {
                if !in_ {
                    panel.title = format!("{}: computing ...", criterion.title);
                    // No runs yet: no curve rather than a row of zeros.
                    panel.curves.clear();
                }
            }
            if !pass.full {
                picture.caption = format!("{} on {name}: the repeated criteria are computing ...", protocol.name);
            }
            done = pass.full;
            let why: Vec<Option<String>> = (0..protocol.criteria.len())
                .map(|c| why_zero(protocol, &pass.records, &scores, c).filter(|_| done_criteria[c]))
                .collect();
            let overall_why = why_overall_zero(protocol, &pass.records, &scores).filter(|_| pass.full);
            self.outcome = Some(Outcome {
                why_zero: why,
                why_overall_zero: overall_why,
                scores,
                done: done_criteria,
                full: pass.full,
                picture,
            });
        }
        match delivered.state {
            JobState::Running => {}
            JobState::Finished => done = true,
            JobState::Failed(e) => {
                self.message = format!("the protocol failed: {e}");
                done = true;
            }
        }
        if done {
            self.job = None;
        } else {
            ctx.request_repaint_after(Duration::from_millis(100));
        }
    }

    /// The Robustness window: the scenario's score under a protocol, in the background.
    pub(super) fn window_ui(&mut self, ui: &mut egui::Ui, shared: &Shared) {
        let mut open = self.open;
        egui::Window::new("Robustness")
            .open(&mut open)
            .default_width(860.0)
            .default_height(740.0)
            .show(ui.ctx(), |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.ui(ui, &shared.edited.scenario));
            });
        self.open = open;
    }

    /// The window's contents for the edited scenario `current`.
    pub(crate) fn ui(&mut self, ui: &mut egui::Ui, current: &Scenario) {
        self.poll(ui.ctx());
        if !self.chosen {
            self.protocol = suggested_protocol(current).to_string();
        }
        self.watch(ui.ctx(), current);
        ui.horizontal(|ui| {
            ui.label("protocol");
            egui::ComboBox::from_id_salt("robustness protocol")
                .selected_text(self.protocol.clone())
                .show_ui(ui, |ui| {
                    for name in robustness_protocols() {
                        if ui.selectable_label(self.protocol == name, name).clicked() {
                            self.choose_protocol(name);
                        }
                    }
                });
            ui.label(format!("seed {}", self.seed));
        });
        if let Some((protocol, name, _)) = &self.target {
            let state = match (&self.job, &self.outcome) {
                (Some(_), None) => format!("computing {} on {name} ...", protocol.name),
                (Some(_), Some(_)) => format!(
                    "computing {} on {name} ... (deterministic criteria in, the repeated ones running)",
                    protocol.name
                ),
                (None, _) => format!(
                    "{} on {name}: {} runs of {} steps at most",
                    protocol.name,
                    protocol.runs(),
                    protocol.steps()
                ),
            };
            ui.label(state);
        }
        if !self.message.is_empty() {
            ui.colored_label(ui.visuals().error_fg_color, &self.message);
        }
        let Some((protocol, _, _)) = &self.target else {
            return;
        };
        // The protocol's columns, with their scores as they come.
        egui::Grid::new("robustness scores").num_columns(3).show(ui, |ui| {
            for (c, criterion) in protocol.criteria.iter().enumerate() {
                ui.label(&criterion.title);
                let score = self
                    .outcome
                    .as_ref()
                    .filter(|o| o.done.get(c).copied().unwrap_or(false))
                    .and_then(|o| o.scores.criteria.get(c));
                match score {
                    Some(s) => {
                        ui.add(
                            egui::ProgressBar::new(s.score as f32)
                                .desired_width(200.0)
                                .text(format!("{:.1} %", 100.0 * s.score)),
                        );
                        ui.label(format!("{} of {}", s.passed, s.of));
                    }
                    None => {
                        ui.label("computing ...");
                        ui.label("");
                    }
                }
                ui.end_row();
            }
            ui.label(egui::RichText::new("Overall").strong());
            match self.outcome.as_ref().filter(|o| o.full) {
                Some(o) => {
                    ui.add(
                        egui::ProgressBar::new(o.scores.overall as f32)
                            .desired_width(200.0)
                            .text(format!("{:.1} %", 100.0 * o.scores.overall)),
                    );
                }
                None => {
                    ui.label("computing ...");
                }
            }
            ui.end_row();
        });
        // Where a score is 0, the report's sentence says why.
        if let Some(o) = &self.outcome {
            let reasons = protocol
                .criteria
                .iter()
                .zip(&o.why_zero)
                .filter_map(|(c, why)| why.as_ref().map(|w| (c.title.as_str(), w)));
            match &o.why_overall_zero {
                // One shared reason is said once: "every criterion is 0: ...".
                Some(why) => {
                    let mut chars = why.chars();
                    let first: String = chars.next().map(|c| c.to_uppercase().collect()).unwrap_or_default();
                    ui.label(format!("{first}{}.", chars.as_str()));
                }
                None => {
                    for (title, why) in reasons {
                        ui.label(format!("{title} is 0: {why}."));
                    }
                }
            }
        }
        if let Some(o) = &self.outcome {
            ui.separator();
            // The picture as `pendubot robustness --out` draws it.
            let width = ui.available_width().max(600.0);
            ui.allocate_ui(egui::vec2(width, (0.55 * width).max(330.0)), |ui| {
                picture_ui(ui, &o.picture)
            });
        }
    }
}

/// The protocols the window scores: the robustness ones (a performance protocol scores
/// one run, which `pendubot leaderboard` ranks).
pub(crate) fn robustness_protocols() -> Vec<&'static str> {
    protocol_names()
        .into_iter()
        .filter(|name| Protocol::load(name).is_ok_and(|p| p.performance().is_none()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stop_of(panel: &RobustnessPanel) -> pendubot_core::cancel::Stop {
        panel.job.as_ref().map(|j| j.stop().clone()).expect("a job in flight")
    }

    #[test]
    fn a_gain_change_supersedes_the_job_and_a_change_the_protocol_owns_does_not() {
        let mut panel = RobustnessPanel::default();
        let mut scenario = Scenario::preset("dfki-energy-pfl").expect("preset");
        panel.request(&scenario);
        let first = stop_of(&panel);
        // The protocol owns the start: the same nominal scenario, the same job (a job
        // replaced would be dropped, which stops its token).
        scenario.set("initial.q1=0.3").expect("q1");
        panel.request(&scenario);
        assert!(!first.is_stopped(), "no new job");
        assert!(!stop_of(&panel).is_stopped());
        // A gain is the controller's: a new job, the old one cancelled.
        scenario.set("gains.ke=7").expect("kE");
        panel.request(&scenario);
        let second = stop_of(&panel);
        assert!(first.is_stopped(), "the old job is cancelled");
        assert!(!second.is_stopped(), "a new job");
        drop(panel);
        assert!(second.is_stopped(), "closing the app cancels it too");
    }

    #[test]
    fn the_window_opens_on_the_book_protocol_for_the_books_pendubot_and_dfki_v1_else() {
        for (preset, protocol) in [
            ("book-sim", "book"),
            ("hanging", "book"),
            ("dfki-pendubot", "dfki-v1"),
            ("dfki-energy-pfl", "dfki-v1"),
        ] {
            let scenario = Scenario::preset(preset).expect("preset");
            assert_eq!(suggested_protocol(&scenario), protocol, "{preset}");
        }
    }

    #[test]
    fn each_built_in_protocol_starts_a_job_on_the_preset() {
        let scenario = Scenario::preset("dfki-energy-pfl").expect("preset");
        for name in robustness_protocols() {
            let mut panel = RobustnessPanel {
                protocol: name.to_string(),
                ..RobustnessPanel::default()
            };
            panel.request(&scenario);
            assert!(panel.busy(), "{name}: {}", panel.message);
            assert_eq!(panel.shown_protocol().map(|p| p.name.as_str()), Some(name));
        }
    }
}
