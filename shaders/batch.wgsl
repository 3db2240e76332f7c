// Many closed-loop pendubots at once, one invocation per run, in f32: the same RK4 as
// the core simulator (src/sim/mod.rs), the control evaluated at every stage (or held),
// the energy swing-up (5.33) or Spong's PFL, the supervisor's switching box and the
// linear balancer. Fantoni and Lozano 2002, ch. 5; formulas in shared/physics.md.

const PI: f32 = 3.14159265358979;
const TAU: f32 = 6.28318530717959;
const HALF_PI: f32 = 1.57079632679490;
const RUNAWAY_SPEED: f32 = 1000.0;
const NO_DENOMINATOR: f32 = 3.0e38;

struct Dispatch {
    cell_count: u32,
    step_begin: u32,
    step_end: u32,
    _pad: u32,
}

// Everything that may vary from cell to cell (src/batch/gpu.rs: CellGpu).
struct Cell {
    theta: vec4<f32>,     // theta1..theta4 (5.1)
    theta5_g_b: vec4<f32>, // theta5, g, friction b1, b2
    gains: vec4<f32>,     // kP, kD, kE (5.21), torque limit (0: none)
    k: vec4<f32>,         // balancer: tau1 = -K e
    bounds: vec4<f32>,    // switching box on |e| (angles wrapped)
    p0: vec4<f32>,        // the balancer's Lyapunov matrix P, by columns
    p1: vec4<f32>,
    p2: vec4<f32>,
    p3: vec4<f32>,
    misc: vec4<f32>,      // sublevel e^T P e <= level (0: off), dt, PFL kp, PFL kd
    flags: vec4<u32>,     // steps in all, hold steps (0: continuous), law (0 energy, 1 PFL), has balancer
}

// The run's state between dispatches (src/batch/gpu.rs: RunGpu).
struct Run {
    x: vec4<f32>,      // q1, dq1, q2 (wrapped), dq2
    comp: vec4<f32>,   // Kahan compensation of x
    stats: vec4<f32>,  // peak |tau|, smallest denominator of (5.33), held tau, unused
    flags: vec4<u32>,  // mode (0 swing, 1 balance), diverged (0 no, 1 non-finite, 2 runaway), switch step, switched (0 no, 1 yes)
}

@group(0) @binding(0) var<uniform> dispatch: Dispatch;
@group(0) @binding(1) var<storage, read> cells: array<Cell>;
@group(0) @binding(2) var<storage, read_write> runs: array<Run>;

struct Terms {
    s1: f32, c1: f32, s2: f32, c2: f32, s12: f32, c12: f32,
    delta: f32,   // theta1 theta2 - theta3^2 cos^2 q2 (5.18)
    f: f32,       // F of (5.17)
    energy: f32,  // E (5.13)
}

fn wrap(a: f32) -> f32 {
    let w = a - TAU * floor((a + PI) / TAU);
    return select(w, w + TAU, w <= -PI);
}

fn terms(c: Cell, x: vec4<f32>) -> Terms {
    let t1 = c.theta.x; let t2 = c.theta.y; let t3 = c.theta.z; let t4 = c.theta.w;
    let t5 = c.theta5_g_b.x; let g = c.theta5_g_b.y;
    var t: Terms;
    t.s1 = sin(x.x); t.c1 = cos(x.x);
    t.s2 = sin(x.z); t.c2 = cos(x.z);
    t.s12 = t.s1 * t.c2 + t.c1 * t.s2;
    t.c12 = t.c1 * t.c2 - t.s1 * t.s2;
    t.delta = t1 * t2 - t3 * t3 * t.c2 * t.c2;
    let w12 = x.y + x.w;
    t.f = t2 * t3 * t.s2 * w12 * w12 + t3 * t3 * t.c2 * t.s2 * x.y * x.y - t2 * t4 * g * t.c1
        + t3 * t5 * g * t.c2 * t.c12;
    // E = 1/2 dq^T D dq + theta4 g sin q1 + theta5 g sin(q1 + q2)   (5.13)
    let kinetic = 0.5 * ((t1 + t2 + 2.0 * t3 * t.c2) * x.y * x.y
        + 2.0 * (t2 + t3 * t.c2) * x.y * x.w + t2 * x.w * x.w);
    t.energy = kinetic + t4 * g * t.s1 + t5 * g * t.s12;
    return t;
}

fn error_from_top(x: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(wrap(x.x - HALF_PI), x.y, wrap(x.z), x.w);
}

// The denominator of (5.33): Delta kE E~ + kD theta2.
fn denominator(c: Cell, t: Terms) -> f32 {
    let e_top = (c.theta.w + c.theta5_g_b.x) * c.theta5_g_b.y;
    return t.delta * c.gains.z * (t.energy - e_top) + c.gains.y * c.theta.y;
}

// The swing-up torque; `lowest` takes the denominator of (5.33) where the energy law
// runs, so that the smallest is taken at every stage where the law is evaluated.
fn swing_torque(c: Cell, x: vec4<f32>, t: Terms, lowest: ptr<function, f32>) -> f32 {
    if c.flags.z == 0u {
        // tau1 = -(kD F + Delta (dq1 + kP q1~)) / (Delta kE E~ + kD theta2)   (5.33)
        let q1 = x.x - HALF_PI;
        let d = denominator(c, t);
        *lowest = min(*lowest, d);
        return -(c.gains.y * t.f + t.delta * (x.y + c.gains.x * q1)) / d;
    }
    // Spong and Block's PFL: ddq1 = v, v = kp (pi/2 - q1) - kd dq1, with
    // ddq1 = (theta2 tau1 + F) / Delta (5.17) solved for tau1.
    let v = c.misc.z * (HALF_PI - x.x) - c.misc.w * x.y;
    return (t.delta * v - t.f) / c.theta.y;
}

// The supervisor's torque in `mode`, saturated.
fn control(c: Cell, mode: u32, x: vec4<f32>, t: Terms, lowest: ptr<function, f32>) -> f32 {
    var tau: f32;
    if mode == 1u {
        tau = -dot(c.k, error_from_top(x));
    } else {
        tau = swing_torque(c, x, t, lowest);
    }
    let limit = c.gains.w;
    if limit > 0.0 {
        tau = clamp(tau, -limit, limit);
    }
    return tau;
}

// (ddq1, ddq2) of (5.17)-(5.18), plus viscous friction.
fn accelerations(c: Cell, x: vec4<f32>, t: Terms, tau: f32) -> vec2<f32> {
    let t1 = c.theta.x; let t2 = c.theta.y; let t3 = c.theta.z; let t4 = c.theta.w;
    let t5 = c.theta5_g_b.x; let g = c.theta5_g_b.y;
    let b1 = c.theta5_g_b.z; let b2 = c.theta5_g_b.w;
    let d12 = t2 + t3 * t.c2;
    let d11 = t1 + t2 + 2.0 * t3 * t.c2;
    let u1 = tau - b1 * x.y;
    let u2 = -b2 * x.w;
    let w12 = x.y + x.w;
    let inv = 1.0 / t.delta;
    let ddq1 = (t2 * u1 + t.f - d12 * u2) * inv;
    let ddq2 = (-t3 * d12 * t.s2 * w12 * w12 - t3 * (t1 + t3 * t.c2) * t.s2 * x.y * x.y
        + d12 * (t4 * g * t.c1 - u1) - (t1 + t3 * t.c2) * t5 * g * t.c12 + d11 * u2) * inv;
    return vec2<f32>(ddq1, ddq2);
}

fn derivative(c: Cell, mode: u32, x: vec4<f32>, held: bool, held_tau: f32, lowest: ptr<function, f32>) -> vec4<f32> {
    let t = terms(c, x);
    var tau = held_tau;
    if !held {
        tau = control(c, mode, x, t, lowest);
    }
    let a = accelerations(c, x, t, tau);
    return vec4<f32>(x.y, a.x, x.w, a.y);
}

fn not_finite(v: f32) -> bool {
    return (bitcast<u32>(v) & 0x7f800000u) == 0x7f800000u;
}

fn admits(c: Cell, x: vec4<f32>) -> bool {
    let e = error_from_top(x);
    if any(abs(e) > c.bounds) {
        return false;
    }
    let level = c.misc.x;
    if level > 0.0 {
        let pe = c.p0 * e.x + c.p1 * e.y + c.p2 * e.z + c.p3 * e.w;
        return dot(e, pe) <= level;
    }
    return true;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= dispatch.cell_count {
        return;
    }
    let c = cells[i];
    var r = runs[i];
    let dt = c.misc.y;
    let hold = c.flags.y;
    let end = min(dispatch.step_end, c.flags.x);
    // The switching rule is checked on the initial state too, as the core does.
    if dispatch.step_begin == 0u && r.flags.x == 0u && c.flags.w != 0u && admits(c, r.x) {
        r.flags.x = 1u;
        r.flags.z = 0u;
        r.flags.w = 1u;
    }
    var lowest = r.stats.y;
    for (var k = dispatch.step_begin; k < end; k = k + 1u) {
        if r.flags.y != 0u {
            break;
        }
        let x = r.x;
        let mode = r.flags.x;
        let t0 = terms(c, x);
        let held = hold > 0u;
        if held && k % hold == 0u {
            r.stats.z = control(c, mode, x, t0, &lowest);
        }
        // RK4 with the control at every stage (or held over the step).
        var tau0 = r.stats.z;
        if !held {
            tau0 = control(c, mode, x, t0, &lowest);
        }
        let a1 = accelerations(c, x, t0, tau0);
        let k1 = vec4<f32>(x.y, a1.x, x.w, a1.y);
        r.stats.x = max(r.stats.x, abs(tau0));
        let k2 = derivative(c, mode, x + 0.5 * dt * k1, held, r.stats.z, &lowest);
        let k3 = derivative(c, mode, x + 0.5 * dt * k2, held, r.stats.z, &lowest);
        let k4 = derivative(c, mode, x + dt * k3, held, r.stats.z, &lowest);
        // x += dt/6 (k1 + 2 k2 + 2 k3 + k4), compensated (Kahan) against f32 round-off.
        let inc = (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4) - r.comp;
        let next = x + inc;
        r.comp = (next - x) - inc;
        if not_finite(next.x) || not_finite(next.y) || not_finite(next.z) || not_finite(next.w) {
            r.flags.y = 1u;
            break;
        }
        if max(abs(next.y), abs(next.w)) > RUNAWAY_SPEED {
            r.flags.y = 2u;
            break;
        }
        // Only sin and cos of q2 enter the dynamics, and the box and balancer wrap it:
        // keeping it in (-pi, pi] keeps f32 precise while link 2 spins.
        var y = next;
        if abs(y.z) > PI {
            y.z = wrap(y.z);
            r.comp.z = 0.0;
        }
        r.x = y;
        if mode == 0u && c.flags.w != 0u && admits(c, y) {
            r.flags.x = 1u;
            r.flags.z = k + 1u;
            r.flags.w = 1u;
        }
    }
    r.stats.y = lowest;
    runs[i] = r;
}
