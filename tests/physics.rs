//! Physics invariants and the numbers of docs/physics.md.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix2, Vector2};
use pendubot_core::control::{
    Controller, EnergySwingUp, Gains, LinearBalancer, OpenLoop, lyapunov_matrix, solve_riccati,
};
use pendubot_core::model::{Model, ParamError, Params, Physical, State, controllable, wrap_angle};
use pendubot_core::sim::{SimConfig, Simulation};

const BOOK: Params = Params::BOOK;

#[test]
fn equilibrium_energies_match_5_16() {
    let p = BOOK;
    let [t4, t5] = [p.theta[3], p.theta[4]];
    let cases = [
        (State::new(FRAC_PI_2, 0.0, 0.0, 0.0), (t4 + t5) * p.g),
        (State::new(-FRAC_PI_2, 0.0, 0.0, 0.0), -(t4 + t5) * p.g),
        (State::new(-FRAC_PI_2, 0.0, std::f64::consts::PI, 0.0), (t5 - t4) * p.g),
        (State::new(FRAC_PI_2, 0.0, std::f64::consts::PI, 0.0), (t4 - t5) * p.g),
    ];
    for ((x, e), table) in cases.iter().zip(p.equilibrium_energies()) {
        assert!((p.energy(x) - e).abs() < 1e-12, "{x:?}");
        assert!((table - e).abs() < 1e-12);
        // Equilibria: zero acceleration with zero torque.
        let acc = p.accelerations(x, 0.0);
        assert!(acc.ddq1.abs() < 1e-9 && acc.ddq2.abs() < 1e-9, "{x:?}: {acc:?}");
    }
    assert!((p.energy_top() - 0.288 * 9.81).abs() < 1e-12);
}

#[test]
fn accelerations_agree_with_solving_d_ddq_directly() {
    let p = BOOK;
    let states = [
        State::new(0.3, 0.5, 1.0, -0.4),
        State::new(-2.0, 3.0, -4.0, 7.0),
        State::new(1.2, -6.0, 2.9, 0.1),
    ];
    for (x, tau) in states.iter().zip([0.0, 1.7, -3.2]) {
        let d = p.inertia(x.q2);
        let c = p.coriolis(x);
        let g = p.gravity(x);
        let dm = Matrix2::new(d[0][0], d[0][1], d[1][0], d[1][1]);
        let cm = Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1]);
        let rhs = Vector2::new(tau, 0.0) - cm * Vector2::new(x.dq1, x.dq2) - Vector2::new(g[0], g[1]);
        let ddq = dm.lu().solve(&rhs).expect("D is invertible");
        let acc = p.accelerations(x, tau);
        assert!((acc.ddq1 - ddq[0]).abs() < 1e-9 * (1.0 + ddq[0].abs()), "{x:?}");
        assert!((acc.ddq2 - ddq[1]).abs() < 1e-9 * (1.0 + ddq[1].abs()), "{x:?}");
        // D - 2C is skew-symmetric (5.11): dD/dt = -theta3 sin q2 dq2 [[2, 1], [1, 0]].
        let h = -p.theta[2] * x.q2.sin() * x.dq2;
        let ddot = Matrix2::new(2.0 * h, h, h, 0.0);
        let n = ddot - 2.0 * cm;
        assert!((n + n.transpose()).norm() < 1e-12);
    }
}

#[test]
fn friction_enters_as_joint_torques() {
    let mut m = Model::new(BOOK);
    m.friction = [0.05, 0.02];
    let x = State::new(0.4, 1.5, -0.7, 2.0);
    let terms = BOOK.terms(&x);
    let with = m.accelerations(&x, &terms, 0.8);
    let d = BOOK.inertia(x.q2);
    let c = BOOK.coriolis(&x);
    let g = BOOK.gravity(&x);
    let dm = Matrix2::new(d[0][0], d[0][1], d[1][0], d[1][1]);
    let cm = Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1]);
    let rhs =
        Vector2::new(0.8 - 0.05 * x.dq1, -0.02 * x.dq2) - cm * Vector2::new(x.dq1, x.dq2) - Vector2::new(g[0], g[1]);
    let ddq = dm.lu().solve(&rhs).expect("D is invertible");
    assert!((with.ddq1 - ddq[0]).abs() < 1e-9 && (with.ddq2 - ddq[1]).abs() < 1e-9);
}

#[test]
fn energy_is_conserved_without_torque() {
    let x0 = State::new(0.3, 0.5, 1.0, -0.4);
    let mut sim = Simulation::new(Model::new(BOOK), OpenLoop(|_| 0.0), SimConfig::default(), x0);
    let e0 = BOOK.energy(&x0);
    sim.run_until(10.0, |_, _| {}).expect("no divergence");
    assert_eq!(sim.steps(), 10_000);
    let drift = (BOOK.energy(&sim.state()) - e0).abs() / e0.abs();
    assert!(drift < 1e-7, "relative drift {drift:e}");
    // And the motion was not trivial.
    assert!(sim.state().q2.abs() > 0.1);
}

#[test]
fn passivity_energy_change_equals_work_of_the_motor() {
    // An arbitrary torque signal: dE/dt = dq1 tau (5.15).
    let tau = |t: f64| 0.3 * (3.0 * t).sin() + 0.1 * (7.3 * t).cos();
    let x0 = State::new(-1.0, 0.0, 0.5, 0.0);
    let mut sim = Simulation::new(Model::new(BOOK), OpenLoop(tau), SimConfig::default(), x0);
    sim.run_until(10.0, |_, _| {}).expect("no divergence");
    let de = BOOK.energy(&sim.state()) - BOOK.energy(&x0);
    assert!(sim.work().abs() > 0.1, "the motor did work: {}", sim.work());
    assert!(
        (de - sim.work()).abs() < 1e-6 * sim.work().abs().max(1.0),
        "dE = {de}, work = {}",
        sim.work()
    );
}

#[test]
fn closed_loop_lyapunov_falls_by_the_integral_of_dq1_squared() {
    // (5.26): dV/dt = -dq1^2 under continuous feedback.
    let ctl = EnergySwingUp::new(BOOK, Gains::BOOK_SIMULATION);
    let x0 = State::new(0.0, 0.0, 0.0, 0.0);
    let v0 = ctl.lyapunov(&x0, BOOK.energy(&x0));
    assert!((v0 - 21.19).abs() < 0.01, "V(0) = {v0}");
    let mut sim = Simulation::new(Model::new(BOOK), ctl, SimConfig::default(), x0);
    sim.run_until(100.0, |_, _| {}).expect("no divergence");
    let x = sim.state();
    let v = ctl.lyapunov(&x, BOOK.energy(&x));
    let predicted = v0 - sim.dissipation();
    assert!(v < 0.5 * v0, "V fell: {v0} -> {v}");
    assert!(
        (v - predicted).abs() < 1e-4 * v0,
        "V = {v}, V(0) - int dq1^2 = {predicted}"
    );
}

#[test]
fn sampled_control_breaks_the_lyapunov_decrease() {
    // docs/physics.md, fact 2: with a zero-order hold at 1 ms, V grows from
    // (pi/2 - 0.1, 0, 1, 0).
    let ctl = EnergySwingUp::new(BOOK, Gains::BOOK_SIMULATION);
    let x0 = State::new(FRAC_PI_2 - 0.1, 0.0, 1.0, 0.0);
    let config = SimConfig {
        hold_steps: Some(1),
        ..SimConfig::default()
    };
    let v0 = ctl.lyapunov(&x0, BOOK.energy(&x0));
    let mut sampled = Simulation::new(Model::new(BOOK), ctl, config, x0);
    sampled.run_until(50.0, |_, _| {}).expect("no divergence");
    let x = sampled.state();
    let v_sampled = ctl.lyapunov(&x, BOOK.energy(&x));
    let mut continuous = Simulation::new(Model::new(BOOK), ctl, SimConfig::default(), x0);
    continuous.run_until(50.0, |_, _| {}).expect("no divergence");
    let y = continuous.state();
    let v_cont = ctl.lyapunov(&y, BOOK.energy(&y));
    assert!((v0 - 0.20).abs() < 0.01, "V(0) = {v0}");
    assert!(v_sampled > 1.5 * v0, "sampled V grows: {v0} -> {v_sampled}");
    assert!(v_cont < v0, "continuous V falls: {v0} -> {v_cont}");
}

#[test]
fn linearization_matches_physics_md_and_finite_differences() {
    let lin = BOOK.linearization();
    let a = lin.a;
    for (got, want) in [
        (a[(1, 0)], 59.086),
        (a[(1, 2)], -22.035),
        (a[(3, 0)], -49.065),
        (a[(3, 2)], 96.953),
    ] {
        assert!((got - want).abs() < 1e-3, "{got} vs {want}");
    }
    assert!((lin.b[1] - 38.462).abs() < 1e-3 && (lin.b[3] + 69.231).abs() < 1e-3);
    assert!(controllable(&lin));
    // Finite differences of the nonlinear vector field about the top.
    let f = |e: [f64; 4], tau: f64| {
        let x = State::new(FRAC_PI_2 + e[0], e[1], e[2], e[3]);
        let acc = BOOK.accelerations(&x, tau);
        [e[1], acc.ddq1, e[3], acc.ddq2]
    };
    let h = 1e-6;
    for j in 0..4 {
        let mut ep = [0.0; 4];
        let mut em = [0.0; 4];
        ep[j] = h;
        em[j] = -h;
        let (fp, fm) = (f(ep, 0.0), f(em, 0.0));
        for i in 0..4 {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            assert!(
                (fd - a[(i, j)]).abs() < 1e-5 * (1.0 + a[(i, j)].abs()),
                "A[{i},{j}]: {fd} vs {}",
                a[(i, j)]
            );
        }
    }
    let (fp, fm) = (f([0.0; 4], h), f([0.0; 4], -h));
    for i in 0..4 {
        let fd = (fp[i] - fm[i]) / (2.0 * h);
        assert!((fd - lin.b[i]).abs() < 1e-5 * (1.0 + lin.b[i].abs()));
    }
}

#[test]
fn riccati_gain_stabilizes_and_solves_the_equation() {
    let lin = BOOK.linearization();
    let q = [1.0; 4];
    let ric = solve_riccati(&lin, &q, 1.0).expect("a stabilizing solution");
    let residual = ric.residual(&lin, &q, 1.0).norm();
    assert!(residual < 1e-9, "residual {residual:e}");
    assert!(ric.eigenvalues.iter().all(|l| l.re < 0.0));
    for (got, want) in ric.k.iter().zip([-45.23, -8.20, -44.80, -5.93]) {
        assert!((got - want).abs() < 0.01, "K = {:?}", ric.k);
    }
    let mut re: Vec<f64> = ric.eigenvalues.iter().map(|l| l.re).collect();
    re.sort_by(f64::total_cmp);
    for (got, want) in re.iter().zip([-80.66, -6.22, -6.22, -1.76]) {
        assert!((got - want).abs() < 0.01, "eigenvalues {:?}", ric.eigenvalues);
    }
    // P is symmetric positive definite.
    assert!((ric.p - ric.p.transpose()).norm() < 1e-9);
    assert!(ric.p.symmetric_eigenvalues().iter().all(|l| *l > 0.0));
}

#[test]
fn riccati_rejects_bad_weights() {
    let lin = BOOK.linearization();
    assert!(solve_riccati(&lin, &[1.0; 4], 0.0).is_err());
    assert!(solve_riccati(&lin, &[1.0, -1.0, 1.0, 1.0], 1.0).is_err());
}

#[test]
fn the_book_gain_stabilizes_only_with_the_corrected_sign() {
    let lin = BOOK.linearization();
    let printed = [16.46, 3.13, 16.24, 2.07];
    let as_printed = LinearBalancer { k: printed }.closed_loop_eigenvalues(&lin);
    let max_re = as_printed.iter().map(|l| l.re).fold(f64::MIN, f64::max);
    assert!((max_re - 40.3).abs() < 0.1, "tau = -K e is unstable: {as_printed:?}");
    let corrected = LinearBalancer::BOOK.closed_loop_eigenvalues(&lin);
    assert!(corrected.iter().all(|l| l.re < 0.0), "{corrected:?}");
    let mut re: Vec<f64> = corrected.iter().map(|l| l.re).collect();
    re.sort_by(f64::total_cmp);
    for (got, want) in re.iter().zip([-7.57, -5.73, -5.73, -3.89]) {
        assert!((got - want).abs() < 0.01, "{corrected:?}");
    }
    assert!(lyapunov_matrix(&lin, &printed, &[1.0; 4], 1.0).is_none());
    assert!(lyapunov_matrix(&lin, &LinearBalancer::BOOK.k, &[1.0; 4], 1.0).is_some());
}

#[test]
fn conditions_of_the_book_gains() {
    let sim = EnergySwingUp::new(BOOK, Gains::BOOK_SIMULATION);
    let c = sim.singularity_free();
    assert!(c.holds() && (c.lhs - 0.2).abs() < 1e-12 && (c.rhs - 0.19212).abs() < 1e-4);
    let exp = EnergySwingUp::new(
        BOOK,
        Gains {
            kp: 10.0,
            kd: 1.0,
            ke: 32.0,
        },
    );
    assert!(!exp.singularity_free().holds());
    // Figure 5.2's start breaks V(0) < kE c^2 / 2 (bound 5.13, c = 1.432).
    let r = sim.region(&State::new(0.0, 0.0, 0.0, 0.0));
    assert!(!r.holds() && (r.lhs - 5.13).abs() < 0.01 && (r.rhs - 21.19).abs() < 0.01);
    assert!((BOOK.energy_band() - 1.432).abs() < 1e-3);
    let near = sim.region(&State::new(FRAC_PI_2 - 0.1, 0.0, 1.0, 0.0));
    assert!(near.holds());
    let x = State::new(0.0, 0.0, 0.0, 0.0);
    assert!((BOOK.energy(&x) - BOOK.energy_top() + 2.825).abs() < 1e-3);
    // The controller's denominator is kD theta2 + Delta kE E~.
    let terms = BOOK.terms(&x);
    assert!(Controller::denominator(&sim, &x, &terms).is_some());
}

#[test]
fn parameter_validation_names_the_field() {
    let bad = |theta: [f64; 5]| Params::new(theta, 9.81).unwrap_err();
    assert!(matches!(
        bad([f64::NAN, 0.0125, 0.01, 0.215, 0.073]),
        ParamError::NotFinite { field: "theta1", .. }
    ));
    assert!(matches!(
        bad([0.034, -0.0125, 0.01, 0.215, 0.073]),
        ParamError::NotPositive { field: "theta2", .. }
    ));
    assert!(matches!(
        bad([0.034, 0.0125, 0.03, 0.215, 0.073]),
        ParamError::NotPositiveDefinite { .. }
    ));
    let phys = Physical {
        m1: 1.0,
        m2: 0.5,
        l1: 0.2,
        l2: 0.3,
        lc1: 0.25,
        lc2: 0.15,
        i1: 0.01,
        i2: 0.005,
        g: 9.81,
    };
    let err = Params::from_physical(&phys).unwrap_err();
    assert!(err.to_string().contains("lc1"), "{err}");
    let ok = Params::from_physical(&Physical { lc1: 0.1, ..phys }).expect("valid");
    assert!((ok.theta[2] - 0.5 * 0.2 * 0.15).abs() < 1e-15);
    let [l1, l2] = BOOK.default_lengths();
    assert!((l1 - 0.137).abs() < 1e-3 && (l2 - 0.257).abs() < 1e-3);
}

#[test]
fn wrap_angle_is_in_the_half_open_interval() {
    use std::f64::consts::PI;
    assert_eq!(wrap_angle(PI), PI);
    assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
    assert!((wrap_angle(-5.98) - (-5.98 + 2.0 * PI)).abs() < 1e-12);
    assert!((wrap_angle(7.0) - (7.0 - 2.0 * PI)).abs() < 1e-12);
}

#[test]
fn simulation_is_deterministic() {
    let run = || {
        let ctl = EnergySwingUp::new(BOOK, Gains::BOOK_SIMULATION);
        let mut sim = Simulation::new(
            Model::new(BOOK),
            ctl,
            SimConfig::default(),
            State::new(0.0, 0.0, 0.0, 0.0),
        );
        sim.run_until(5.0, |_, _| {}).expect("no divergence");
        sim.state().to_array().map(f64::to_bits)
    };
    assert_eq!(run(), run());
}

#[test]
fn denominator_and_numerator_of_5_33_match_their_definitions() {
    let ctl = EnergySwingUp::new(
        BOOK,
        Gains {
            kp: 10.0,
            kd: 1.0,
            ke: 32.0,
        },
    );
    for k in 0..500 {
        let f = k as f64;
        let x = State::new(
            (0.37 * f).sin() * 4.0,
            (0.11 * f).cos() * 9.0,
            (0.23 * f).sin() * 6.0,
            (0.05 * f).cos() * 15.0,
        );
        let terms = BOOK.terms(&x);
        let [t1, t2, t3, t4, t5] = BOOK.theta;
        let delta = t1 * t2 - (t3 * x.q2.cos()).powi(2);
        let e = BOOK.energy(&x) - BOOK.energy_top();
        let den = delta * 32.0 * e + 1.0 * t2;
        assert!(
            (ctl.denominator(&x, &terms) - den).abs() < 1e-12 * (1.0 + den.abs()),
            "{x:?}"
        );
        // F of (5.17), as the book prints it.
        let (s2, c2, c1, c12) = (x.q2.sin(), x.q2.cos(), x.q1.cos(), (x.q1 + x.q2).cos());
        let big_f = t2 * t3 * s2 * (x.dq1 + x.dq2).powi(2) + t3 * t3 * c2 * s2 * x.dq1 * x.dq1 - t2 * t4 * BOOK.g * c1
            + t3 * t5 * BOOK.g * c2 * c12;
        let num = 1.0 * big_f + delta * (x.dq1 + 10.0 * (x.q1 - FRAC_PI_2));
        assert!((terms.f - big_f).abs() < 1e-12 * (1.0 + big_f.abs()), "{x:?}");
        assert!(
            (ctl.numerator(&x, &terms) - num).abs() < 1e-12 * (1.0 + num.abs()),
            "{x:?}"
        );
    }
}

#[test]
fn a_start_inside_the_switching_box_is_balanced_from_t_0() {
    use pendubot_core::control::Mode;
    use pendubot_core::scenario::Scenario;
    let mut scenario = Scenario::preset("book-sim").expect("preset");
    scenario.set("initial.q1=1.6").expect("q1");
    scenario.set("initial.q2=0.1").expect("q2");
    let setup = scenario.setup().expect("valid");
    let x0 = setup.initial;
    let mut sim = setup.simulation();
    // Checked before any step: the switch is at t = 0, not after one swing-up step.
    assert_eq!(sim.switched(), Some((0.0, x0)));
    assert_eq!(sim.controller.mode(), Mode::Balance);
    let k = setup.supervisor.balancer.expect("a balancer").k;
    let e = x0.error_from_top();
    let balancer_tau = -(k[0] * e[0] + k[1] * e[1] + k[2] * e[2] + k[3] * e[3]);
    assert_eq!(sim.torque_now(), balancer_tau);
    sim.step().expect("a step");
    assert_eq!(sim.switched(), Some((0.0, x0)));
    assert_eq!(sim.min_denominator(), f64::INFINITY, "the energy law never ran");
    // A start outside the box still swings up first.
    let hanging = Scenario::preset("hanging").expect("preset").setup().expect("valid");
    let sim = hanging.simulation();
    assert_eq!((sim.switched(), sim.controller.mode()), (None, Mode::Swing));
}
