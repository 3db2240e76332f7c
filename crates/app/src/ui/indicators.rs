//! The indicators panel: what the run is doing now, and the book's conditions for the
//! scenario as edited.

use egui::{Color32, RichText};

use super::compare::ComparePanel;
use super::{Action, Shared, WorkerLink};
use crate::worker::TimeScale;
use pendubot_core::control::Mode;
use pendubot_core::summary::RegionVerdict;

fn fmt_time(t: f64) -> String {
    if t < 120.0 {
        format!("{t:.2} s")
    } else {
        format!("{:.0} min {:.1} s", (t / 60.0).floor(), t % 60.0)
    }
}

/// The indicators of the run (`link`: whether it runs live) and of the scenario as
/// edited, `compare`'s run beside it.
pub(super) fn indicators_ui(ui: &mut egui::Ui, shared: &mut Shared, link: &WorkerLink, compare: &ComparePanel) {
    let warn = Color32::from_rgb(240, 150, 60);
    let bad = Color32::from_rgb(240, 90, 80);
    let good = Color32::from_rgb(100, 200, 120);
    if let Some(gone) = link.gone() {
        ui.colored_label(bad, RichText::new(format!("No live simulation: {gone}.")).strong());
        ui.separator();
    }
    if let Some(p) = &shared.edited.problem {
        ui.colored_label(bad, format!("This change is not applied: {p}"));
        ui.separator();
    }
    compare.indicators_ui(ui, &shared.data);
    let snap = shared.data.snapshot.clone();
    if let Some(snap) = &snap {
        if let Some(why) = &snap.refused {
            ui.colored_label(bad, why);
            ui.separator();
        }
        if let Some(why) = &snap.stopped {
            ui.colored_label(bad, RichText::new(why.to_string()).strong());
            if ui.button("Reset").clicked() {
                shared.act(Action::Reset);
            }
            ui.separator();
        }
        ui.heading("Mode");
        // The latest switch: after a re-engaged swing-up, not the first.
        let since = shared
            .data
            .traces
            .switches
            .last()
            .copied()
            .or(snap.switched.map(|s| s.0));
        match (snap.sample.mode, since) {
            (Mode::Balance, Some(t)) => {
                ui.colored_label(
                    good,
                    RichText::new(format!("BALANCE since t = {}", fmt_time(t))).strong(),
                );
            }
            _ => {
                ui.label(RichText::new("SWING-UP").strong());
            }
        }
        if snap.reswings > 0 {
            let times = if snap.reswings == 1 { "once" } else { "times" };
            let n = if snap.reswings == 1 {
                String::new()
            } else {
                format!("{} ", snap.reswings)
            };
            ui.colored_label(
                warn,
                format!("The balancer lost the arm {n}{times}; the swing-up took over again."),
            );
        }
        ui.label(format!("simulated time {}", fmt_time(snap.sample.t)));
        if link.is_live() {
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
                ui.label("denominator of (5.33): not in use (balancing, or another law)");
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
    if let Some(c) = &shared.edited.conditions {
        if !c.energy_law {
            ui.label("The swing-up is not the energy law: these conditions are about (5.33) and its V.");
        }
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
        // Only a guarantee is good news; without one the start is worth a look.
        let colour = if c.region_verdict == RegionVerdict::Guaranteed {
            good
        } else {
            warn
        };
        ui.colored_label(colour, c.region_verdict.sentence());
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
            None => match c.own_catch {
                Some((k, level)) => {
                    ui.label(format!(
                        "its own LQR catch where y'Sy <= {level}: K = [{:.2}, {:.2}, {:.2}, {:.2}]",
                        k[0], k[1], k[2], k[3]
                    ));
                }
                None => {
                    ui.label("no balancer: the swing-up runs for ever");
                }
            },
        }
    }
}
