//! The theory's conditions for a scenario, and the report of a finished run, in words.

use std::fmt::Write;

use nalgebra::Complex;

use crate::control::{BalancerChoice, Condition, Controller, SwingUp};
use crate::model::{State, controllable};
use crate::scenario::{Scenario, Setup};
use crate::sim::Simulation;

/// What the theory says about a scenario before it runs.
#[derive(Debug, Clone)]
pub struct Conditions {
    /// (5.29): no singularity of the energy law.
    pub singularity_free: Condition,
    /// (5.30)-(5.32): V(0) < kE c^2 / 2 keeps the motion away from the other equilibria.
    pub region: Condition,
    pub controllable: bool,
    /// V(0).
    pub lyapunov0: f64,
    pub energy_error0: f64,
    /// The balancing gain and the closed loop's eigenvalues (None: no balancer).
    pub balancer: Option<([f64; 4], Vec<Complex<f64>>)>,
}

impl Conditions {
    pub fn of(setup: &Setup) -> Conditions {
        let params = setup.model.params;
        let lin = params.linearization();
        let energy = setup.supervisor.energy;
        let x0 = setup.initial;
        let balancer = setup
            .supervisor
            .balancer
            .map(|b| (b.k, b.closed_loop_eigenvalues(&lin)));
        Conditions {
            singularity_free: energy.singularity_free(),
            region: energy.region(&x0),
            controllable: controllable(&lin),
            lyapunov0: energy.lyapunov(&x0, params.energy(&x0)),
            energy_error0: params.energy(&x0) - params.energy_top(),
            balancer,
        }
    }
}

fn fmt_state(x: &State) -> String {
    format!(
        "q1 = {:.4}, dq1 = {:.4}, q2 = {:.4} (wrapped {:.4}), dq2 = {:.4}",
        x.q1,
        x.dq1,
        x.q2,
        crate::model::wrap_angle(x.q2),
        x.dq2
    )
}

fn fmt_eigs(e: &[Complex<f64>]) -> String {
    e.iter()
        .map(|l| {
            if l.im.abs() < 1e-9 {
                format!("{:.3}", l.re)
            } else {
                format!("{:.3}{:+.3}i", l.re, l.im)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The report `pendubot simulate` prints.
pub fn report(scenario: &Scenario, setup: &Setup, sim: &Simulation) -> String {
    let c = Conditions::of(setup);
    let p = setup.model.params;
    let mut s = String::new();
    let name = if scenario.name.is_empty() {
        "(unnamed)"
    } else {
        &scenario.name
    };
    let _ = writeln!(s, "scenario        {name}");
    if !scenario.description.is_empty() {
        let _ = writeln!(s, "                {}", scenario.description);
    }
    let t = p.theta;
    let _ = writeln!(
        s,
        "parameters      theta = ({}, {}, {}, {}, {}), g = {}",
        t[0], t[1], t[2], t[3], t[4], p.g
    );
    let g = setup.supervisor.energy.gains;
    let law = match setup.supervisor.swing {
        SwingUp::Energy => format!("energy (5.33), kP = {}, kD = {}, kE = {}", g.kp, g.kd, g.ke),
        SwingUp::Pfl(pfl) => format!(
            "Spong's PFL, kp = {}, kd = {} (V uses kP = {}, kD = {}, kE = {})",
            pfl.kp, pfl.kd, g.kp, g.kd, g.ke
        ),
    };
    let _ = writeln!(s, "swing-up        {law}");
    match (&c.balancer, scenario.balancer_choice()) {
        (Some((k, eig)), choice) => {
            let what = match choice {
                BalancerChoice::Riccati { q, r } => {
                    format!("Riccati LQR, Q = diag({}, {}, {}, {}), R = {r}", q[0], q[1], q[2], q[3])
                }
                _ => "the book's gains, sign-corrected".to_string(),
            };
            let _ = writeln!(s, "balancer        {what}");
            let _ = writeln!(
                s,
                "                tau = -K e, K = [{:.4}, {:.4}, {:.4}, {:.4}]; eigenvalues of A - BK: {}",
                k[0],
                k[1],
                k[2],
                k[3],
                fmt_eigs(eig)
            );
        }
        (None, _) => {
            let _ = writeln!(s, "balancer        none: the swing-up runs for the whole duration");
        }
    }
    let _ = writeln!(s, "conditions");
    let sf = c.singularity_free;
    let _ = writeln!(
        s,
        "  (5.29) no singularity      {}: kD/kE = {:.4} {} 2 (theta4 + theta5) g theta1 = {:.4}",
        if sf.holds() { "holds" } else { "FAILS" },
        sf.lhs,
        if sf.holds() { ">" } else { "<=" },
        sf.rhs
    );
    let r = c.region;
    let _ = writeln!(
        s,
        "  (5.32) V(0) < kE c^2 / 2   {}: V(0) = {:.4} {} {:.4}{}",
        if r.holds() { "holds" } else { "fails" },
        r.rhs,
        if r.holds() { "<" } else { ">=" },
        r.lhs,
        if r.holds() {
            ""
        } else {
            " (the region is conservative: the swing-up may still succeed)"
        }
    );
    let _ = writeln!(
        s,
        "  (A, B) controllable        {}",
        if c.controllable { "yes" } else { "NO" }
    );
    let _ = writeln!(s, "V(0)            {:.6}", c.lyapunov0);
    let _ = writeln!(s, "E(0) - E_top    {:.6}", c.energy_error0);
    match sim.switched() {
        Some((t, x)) => {
            let _ = writeln!(s, "switched        at t = {t:.3} s, {}", fmt_state(&x));
        }
        None => {
            let _ = writeln!(s, "switched        never");
        }
    }
    if let Some(d) = sim.diverged() {
        let _ = writeln!(s, "DIVERGED        {d}");
    }
    let x = sim.state();
    let terms = p.terms(&x);
    let _ = writeln!(
        s,
        "final           t = {:.3} s, mode {}, {}",
        sim.time(),
        sim.controller.mode().as_str(),
        fmt_state(&x)
    );
    let _ = writeln!(s, "final E - E_top {:.6e}", terms.energy - p.energy_top());
    let _ = writeln!(s, "final V         {:.6e}", sim.controller.lyapunov(&x, &terms));
    let _ = writeln!(s, "peak |tau|      {:.4} N m", sim.peak_tau());
    if sim.min_denominator().is_finite() {
        let note = if sim.min_denominator() > 0.0 {
            "it stayed positive"
        } else {
            "it crossed zero: the law was singular, as (5.29) warns"
        };
        let _ = writeln!(
            s,
            "min denominator {:.6} (the smallest seen, of (5.33); {note})",
            sim.min_denominator()
        );
    }
    s
}
