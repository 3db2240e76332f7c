// Many closed-loop pendubots at once, one invocation per run, in F (f32, or f64 where
// the adapter has it: src/batch/shader.rs writes that module from this one): the same RK4 as
// the core simulator (src/sim/mod.rs), the control evaluated at every stage (or held),
// the energy swing-up (5.33) or Spong's PFL, the supervisor's switching box and the
// linear balancer. Fantoni and Lozano 2002, ch. 5; formulas in docs/physics.md.
// A cell with a real plant (its own parameters, rotor, Coulomb friction, sensors, motor,
// pulses, re-engaging) takes `general` instead, the core's general path
// (src/sim/general.rs, src/sim/hardware.rs); the book's cells take the ideal path.

alias F = f32;

const PI: F = 3.14159265358979;
const TAU: F = 6.28318530717959;
const HALF_PI: F = 1.57079632679490;
const RUNAWAY_SPEED: F = 1000.0;
const NO_DENOMINATOR: F = 3.0e38;

struct Dispatch {
    cell_count: u32,
    step_begin: u32,
    step_end: u32,
    // vec4s of `memory` per cell (0: no cell of the batch has a real plant, and
    // `plants` and `memory` hold one unused element each).
    memory_stride: u32,
}

// Everything that may vary from cell to cell (src/batch/gpu.rs: CellGpu).
struct Cell {
    theta: vec4<F>,     // theta1..theta4 (5.1)
    theta5_g_b: vec4<F>, // theta5, g, friction b1, b2
    gains: vec4<F>,     // kP, kD, kE (5.21), torque limit (0: none)
    k: vec4<F>,         // balancer: tau1 = -K e
    bounds: vec4<F>,    // switching box on |e| (angles wrapped)
    p0: vec4<F>,        // the balancer's Lyapunov matrix P, by columns
    p1: vec4<F>,
    p2: vec4<F>,
    p3: vec4<F>,
    misc: vec4<F>,      // sublevel e^T P e <= level (0: off), dt, PFL kp, PFL kd
    flags: vec4<u32>,     // steps in all, hold steps (0: continuous), law (0 energy, 1 PFL, 2 pfl-energy, 3 none), has balancer
    judge: vec4<F>,     // a success box on |e| (angles wrapped), for a judged run
    pfl: vec4<F>,       // pfl-energy: k1, k2, k3, kick (its LQR row in k, its S in p, its level in misc.x)
    judge_flags: vec4<u32>, // the success test: 0 none, 1 any (the run stops at its first state inside), 2 final
}

// The run's state between dispatches (src/batch/gpu.rs: RunGpu).
struct Run {
    x: vec4<F>,      // q1, dq1, q2 (wrapped), dq2
    comp: vec4<F>,   // Kahan compensation of x
    stats: vec4<F>,  // peak |tau|, smallest denominator of (5.33), held tau, unused
    flags: vec4<u32>,  // mode (0 swing, 1 balance), diverged (0 no, 1 non-finite, 2 runaway), switch step, switched (0 no, 1 yes)
    verdict: vec4<u32>, // judged: was inside (0 no, 1 yes), its first step, the last state inside, stopped (0 no, 1 yes)
}

@group(0) @binding(0) var<uniform> dispatch: Dispatch;
@group(0) @binding(1) var<storage, read> cells: array<Cell>;
@group(0) @binding(2) var<storage, read_write> runs: array<Run>;
@group(0) @binding(3) var<storage, read> plants: array<Plant>;
@group(0) @binding(4) var<storage, read_write> memory: array<vec4<F>>;

const MAX_PULSES: u32 = 8u;

// A cell's real plant and what lies between it and the controller (src/batch/real.rs:
// PlantGpu). The cell's own thetas are then the controller's model.
struct Plant {
    head: PlantHead,
    pulses: array<vec4<F>, MAX_PULSES>, // centre, width, amplitude, joint (0 shoulder, 1 elbow)
}

// All of the plant but its pulses: what the general path copies and passes around (the
// pulses are read where they are, in storage).
struct PlantHead {
    theta: vec4<F>,       // the plant's theta1..theta4
    theta5_g_k: vec4<F>,  // theta5, g, Coulomb steepness k, D22 - D12 at cos q2 = 0
    friction: vec4<F>,    // viscous b1, b2, Coulomb cf1, cf2
    mass: vec4<F>,        // D11, D12, D22 at cos q2 = 0 (rotor included), their determinant
    sensor: vec4<F>,      // an encoder count in rad (0: exact), low-pass a (0: none), control period, unused
    noise: vec4<F>,       // standard deviations on the measured q1, q2, dq1, dq2
    motor: vec4<F>,       // response k, torque noise, lost level (0: none), unused
    lost: vec4<F>,        // the lost box on |e|
    lost_p0: vec4<F>,     // the lost level's Lyapunov matrix, by columns
    lost_p1: vec4<F>,
    lost_p2: vec4<F>,
    lost_p3: vec4<F>,
    flags: vec4<u32>,       // seed, delay in control periods, options (below), pulses
}

// PlantHead.flags.z
const REAL: u32 = 1u;          // the cell takes the general path
const SAMPLED: u32 = 2u;       // the controller runs at control instants
const EXACT: u32 = 4u;         // the controller reads the true state
const DIFFERENCE: u32 = 8u;    // speeds by backward difference
const SENSOR_NOISE: u32 = 16u; // some sensor noise is not zero
const LOST_RULE: u32 = 32u;    // the supervisor may give the arm up

struct Terms {
    s1: F, c1: F, s2: F, c2: F, s12: F, c12: F,
    delta: F,   // theta1 theta2 - theta3^2 cos^2 q2 (5.18)
    f: F,       // F of (5.17)
    energy: F,  // E (5.13)
}

fn wrap(a: F) -> F {
    let w = a - TAU * floor((a + PI) / TAU);
    return select(w, w + TAU, w <= -PI);
}

fn terms(c: Cell, x: vec4<F>) -> Terms {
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

fn error_from_top(x: vec4<F>) -> vec4<F> {
    return vec4<F>(wrap(x.x - HALF_PI), x.y, wrap(x.z), x.w);
}

// The denominator of (5.33): Delta kE E~ + kD theta2.
fn denominator(c: Cell, t: Terms) -> F {
    let e_top = (c.theta.w + c.theta5_g_b.x) * c.theta5_g_b.y;
    return t.delta * c.gains.z * (t.energy - e_top) + c.gains.y * c.theta.y;
}

// The swing-up torque; `lowest` takes the denominator of (5.33) where the energy law
// runs, so that the smallest is taken at every stage where the law is evaluated.
fn swing_torque(c: Cell, x: vec4<F>, t: Terms, lowest: ptr<function, F>) -> F {
    if c.flags.z == 3u {
        // No swing-up law: the passive pendubot.
        return 0.0;
    }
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

// Energy PFL's error from the top in its coordinates (src/control/pfl_energy.rs):
// q1 - pi with its q1 (ours + pi/2) in [0, 2 pi), q2 in [-pi, pi).
fn pfl_error(x: vec4<F>) -> vec4<F> {
    let a = x.x + HALF_PI;
    let q1 = a - TAU * floor(a / TAU);
    let b = x.z + PI;
    let q2 = b - TAU * floor(b / TAU) - PI;
    return vec4<F>(q1 - PI, x.y, q2, x.w);
}

// Its LQR takes over where y^T S y <= level (no latch).
fn pfl_catches(c: Cell, y: vec4<F>) -> bool {
    let sy = c.p0 * y.x + c.p1 * y.y + c.p2 * y.z + c.p3 * y.w;
    return dot(y, sy) <= c.misc.x;
}

// PflEnergy::torque: the LQR where it catches; the kick at rest hanging (the test as
// published, only q1 in absolute value); else the collocated PFL with energy shaping,
// ddq1 = v = -k1 (q1 - pi) - k2 dq1 + k3 dq2 (E - E_top) on the controller's model.
fn pfl_energy_torque(c: Cell, x: vec4<F>, t: Terms) -> F {
    let y = pfl_error(x);
    if pfl_catches(c, y) {
        return -dot(c.k, y);
    }
    if abs(y.x + PI) < 0.01 && y.z < 0.01 && x.y < 0.01 && x.w < 0.01 {
        return c.pfl.w;
    }
    let e_top = (c.theta.w + c.theta5_g_b.x) * c.theta5_g_b.y;
    let v = -c.pfl.x * y.x - c.pfl.y * x.y + c.pfl.z * x.w * (t.energy - e_top);
    return (t.delta * v - t.f) / c.theta.y;
}

// The success test on the true state x after `step` steps: whether it is inside the
// box, the first step it was; under `any` the run stops there (robustness Judge).
fn judge(c: Cell, run: Run, x: vec4<F>, step: u32) -> Run {
    var r = run;
    if c.judge_flags.x == 0u {
        return r;
    }
    let inside = all(abs(error_from_top(x)) <= c.judge);
    r.verdict.z = select(0u, 1u, inside);
    if inside && r.verdict.x == 0u {
        r.verdict.x = 1u;
        r.verdict.y = step;
    }
    if inside && c.judge_flags.x == 1u {
        r.verdict.w = 1u;
    }
    return r;
}

// The supervisor's torque in `mode`, as its law asks for it.
fn law(c: Cell, mode: u32, x: vec4<F>, t: Terms, lowest: ptr<function, F>) -> F {
    if c.flags.z == 2u {
        // Energy PFL brings its own catch and has no balancer.
        return pfl_energy_torque(c, x, t);
    }
    if mode == 1u {
        return -dot(c.k, error_from_top(x));
    }
    return swing_torque(c, x, t, lowest);
}

// The supervisor's torque in `mode`, saturated.
fn control(c: Cell, mode: u32, x: vec4<F>, t: Terms, lowest: ptr<function, F>) -> F {
    var tau = law(c, mode, x, t, lowest);
    let limit = c.gains.w;
    if limit > 0.0 {
        tau = clamp(tau, -limit, limit);
    }
    return tau;
}

// (ddq1, ddq2) of (5.17)-(5.18), plus viscous friction.
fn accelerations(c: Cell, x: vec4<F>, t: Terms, tau: F) -> vec2<F> {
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
    return vec2<F>(ddq1, ddq2);
}

fn derivative(c: Cell, mode: u32, x: vec4<F>, held: bool, held_tau: F, lowest: ptr<function, F>) -> vec4<F> {
    let t = terms(c, x);
    var tau = held_tau;
    if !held {
        tau = control(c, mode, x, t, lowest);
    }
    let a = accelerations(c, x, t, tau);
    return vec4<F>(x.y, a.x, x.w, a.y);
}

fn not_finite(v: F) -> bool {
    return (bitcast<u32>(v) & 0x7f800000u) == 0x7f800000u;
}

fn admits(c: Cell, x: vec4<F>) -> bool {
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

// The end of an RK4 step, both paths: x += the step's increment, compensated (Kahan)
// against f32 round-off; a non-finite state or a runaway speed ends the run (false).
// Only sin and cos of q2 enter the dynamics, and the box and balancer wrap it: keeping
// it in (-pi, pi] keeps f32 precise while link 2 spins.
fn advance(r: ptr<function, Run>, x: vec4<F>, step: vec4<F>) -> bool {
    let inc = step - (*r).comp;
    let next = x + inc;
    (*r).comp = (next - x) - inc;
    if not_finite(next.x) || not_finite(next.y) || not_finite(next.z) || not_finite(next.w) {
        (*r).flags.y = 1u;
        return false;
    }
    if max(abs(next.y), abs(next.w)) > RUNAWAY_SPEED {
        (*r).flags.y = 2u;
        return false;
    }
    var y = next;
    if abs(y.z) > PI {
        y.z = wrap(y.z);
        (*r).comp.z = 0.0;
    }
    (*r).x = y;
    return true;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= dispatch.cell_count {
        return;
    }
    if dispatch.memory_stride != 0u && (plants[i].head.flags.z & REAL) != 0u {
        general(i);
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
    if dispatch.step_begin == 0u {
        r = judge(c, r, r.x, 0u);
    }
    var lowest = r.stats.y;
    for (var k = dispatch.step_begin; k < end; k = k + 1u) {
        if r.flags.y != 0u || r.verdict.w != 0u {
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
        let k1 = vec4<F>(x.y, a1.x, x.w, a1.y);
        r.stats.x = max(r.stats.x, abs(tau0));
        let k2 = derivative(c, mode, x + 0.5 * dt * k1, held, r.stats.z, &lowest);
        let k3 = derivative(c, mode, x + 0.5 * dt * k2, held, r.stats.z, &lowest);
        let k4 = derivative(c, mode, x + dt * k3, held, r.stats.z, &lowest);
        if !advance(&r, x, (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)) {
            break;
        }
        let y = r.x;
        if mode == 0u && c.flags.w != 0u && admits(c, y) {
            r.flags.x = 1u;
            r.flags.z = k + 1u;
            r.flags.w = 1u;
        }
        r = judge(c, r, y, k + 1u);
    }
    r.stats.y = lowest;
    runs[i] = r;
}

// ---- The noise: the core's generator (src/sim/noise.rs), word for word ----

// Jarzynski and Olano's pcg4d (JCGT 9(3), 2020).
fn pcg4d(w: vec4<u32>) -> vec4<u32> {
    var v = w * 1664525u + 1013904223u;
    v.x += v.y * v.w; v.y += v.z * v.x; v.z += v.x * v.y; v.w += v.y * v.z;
    v = v ^ (v >> vec4<u32>(16u));
    v.x += v.y * v.w; v.y += v.z * v.x; v.z += v.x * v.y; v.w += v.y * v.z;
    return v;
}

// The words for a seed, a control instant (below 2^32 here) and a channel (0 sensor,
// 1 torque), as `sim::gaussians` hashes them.
fn noise_words(seed: u32, instant: u32, channel: u32) -> vec4<u32> {
    return pcg4d(vec4<u32>(seed, instant, channel, 0x9e3779b9u));
}

// A uniform number in (0, 1) from a word's top 24 bits.
fn to_uniform(word: u32) -> F {
    return F(word >> 8u) * (1.0 / 16777216.0) + (0.5 / 16777216.0);
}

// Four standard normal numbers by Box-Muller on (w0, w1) and (w2, w3).
fn gaussians(w: vec4<u32>) -> vec4<F> {
    let r0 = sqrt(-2.0 * log(to_uniform(w.x)));
    let a0 = TAU * to_uniform(w.y);
    let r1 = sqrt(-2.0 * log(to_uniform(w.z)));
    let a1 = TAU * to_uniform(w.w);
    return vec4<F>(r0 * cos(a0), r0 * sin(a0), r1 * cos(a1), r1 * sin(a1));
}

// A readback of the generator for the tests: invocation i draws for the seed
// `step_begin`, the instant `step_end + i` and the channel `memory_stride`.
@compute @workgroup_size(64)
fn noise(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= dispatch.cell_count {
        return;
    }
    let w = noise_words(dispatch.step_begin, dispatch.step_end + i, dispatch.memory_stride);
    var r: Run;
    r.flags = w;
    r.x = gaussians(w);
    runs[i] = r;
}

// ---- The general path: a real plant (src/sim/general.rs) ----

// The plant's accelerations in full: D ddq = tau + bias - friction, D with the rotor's
// inertia, Coulomb friction cf atan(k dq) beside the viscous one.
fn plant_accelerations(p: PlantHead, x: vec4<F>, tau: vec2<F>) -> vec2<F> {
    let t3 = p.theta.z; let t4 = p.theta.w;
    let t5 = p.theta5_g_k.x; let g = p.theta5_g_k.y; let steep = p.theta5_g_k.z;
    let s1 = sin(x.x); let c1 = cos(x.x);
    let s2 = sin(x.z); let c2 = cos(x.z);
    let c12 = c1 * c2 - s1 * s2;
    let d11 = p.mass.x + 2.0 * t3 * c2;
    let d12 = p.mass.y + t3 * c2;
    let d22 = p.mass.z;
    // det D = det0 + 2 theta3 cos q2 (D22 - D12)0 - theta3^2 cos^2 q2, without the
    // cancellation of d11 d22 - d12^2 in f32 (the rotor leaves (D22 - D12)0 small).
    let det = p.mass.w + t3 * c2 * (2.0 * p.theta5_g_k.w - t3 * c2);
    let h = t3 * s2;
    let g2 = t5 * g * c12;
    let bias1 = h * x.w * (2.0 * x.y + x.w) - (t4 * g * c1 + g2);
    let bias2 = -(h * x.y * x.y + g2);
    let f1 = p.friction.x * x.y + p.friction.z * atan(steep * x.y);
    let f2 = p.friction.y * x.w + p.friction.w * atan(steep * x.w);
    let u1 = tau.x + bias1 - f1;
    let u2 = tau.y + bias2 - f2;
    let inv = 1.0 / det;
    return vec2<F>((d22 * u1 - d12 * u2) * inv, (d11 * u2 - d12 * u1) * inv);
}

// The torques of cell i's pulses at time t on (shoulder, elbow); zero beyond 8 widths.
fn pulse_torques(i: u32, t: F) -> vec2<F> {
    var tau = vec2<F>(0.0);
    let n = min(plants[i].head.flags.w, MAX_PULSES);
    for (var j = 0u; j < n; j = j + 1u) {
        let q = plants[i].pulses[j];
        let s = (t - q.x) / q.y;
        if abs(s) <= 8.0 {
            let v = q.z * exp(-0.5 * s * s);
            if q.w == 0.0 {
                tau.x += v;
            } else {
                tau.y += v;
            }
        }
    }
    return tau;
}

fn general_derivative(i: u32, p: PlantHead, x: vec4<F>, t: F, tau: F) -> vec4<F> {
    let d = pulse_torques(i, t);
    let a = plant_accelerations(p, x, vec2<F>(tau + d.x, d.y));
    return vec4<F>(x.y, a.x, x.w, a.y);
}

// The motor's torque at a stage: held under sampled control, else the law at the stage
// on the true state (in the controller's model), saturated.
fn stage_torque(c: Cell, mode: u32, y: vec4<F>, sampled: bool, held: F, lowest: ptr<function, F>) -> F {
    if sampled {
        return held;
    }
    return control(c, mode, y, terms(c, y), lowest);
}

// The core's rounding to the nearest count, halves away from zero.
fn quantize(q: F, count: F) -> F {
    if count == 0.0 {
        return q;
    }
    let v = q / count;
    return sign(v) * floor(abs(v) + 0.5) * count;
}

// The measurement at control instant j of the true state x (src/sim/hardware.rs
// Instruments::measure): delayed, quantized, noisy, speeds measured or differenced.
// `base` is the cell's first vec4 of `memory`: the difference's last angles and the
// filter's output, then the ring of the last delay + 1 true states.
fn measure(p: PlantHead, base: u32, j: u32, x: vec4<F>) -> vec4<F> {
    let delay = p.flags.y;
    let ring = delay + 1u;
    memory[base + 1u + j % ring] = x;
    // Before the run has `delay` instants of history the sensor reads the first.
    let oldest = select(0u, j - delay, j >= delay);
    let seen = memory[base + 1u + oldest % ring];
    var z = vec4<F>(0.0);
    if (p.flags.z & SENSOR_NOISE) != 0u {
        z = gaussians(noise_words(p.flags.x, j, 0u));
    }
    let q1 = quantize(seen.x, p.sensor.x) + p.noise.x * z.x;
    let q2 = quantize(seen.z, p.sensor.x) + p.noise.y * z.y;
    var speeds = vec2<F>(seen.y, seen.w);
    if (p.flags.z & DIFFERENCE) != 0u {
        var m = memory[base];
        var raw = vec2<F>(0.0);
        if j > 0u {
            // q2 is kept wrapped here: its difference is wrapped too.
            raw = vec2<F>(q1 - m.x, wrap(q2 - m.y)) / p.sensor.z;
        }
        let a = p.sensor.y;
        var filtered = raw;
        if a > 0.0 && j > 0u {
            filtered = m.zw + a * (raw - m.zw);
        }
        m = vec4<F>(q1, q2, filtered);
        memory[base] = m;
        speeds = filtered;
    }
    return vec4<F>(q1, speeds.x + p.noise.z * z.z, q2, speeds.y + p.noise.w * z.w);
}

// The motor at control instant j asked for `desired` after applying `applied`: its
// response, its noise, the saturation, in that order (Instruments::actuate).
fn actuate(c: Cell, p: PlantHead, j: u32, desired: F, applied: F) -> F {
    var u = desired;
    if p.motor.x != 1.0 {
        u = applied + p.motor.x * (desired - applied);
    }
    if p.motor.y != 0.0 {
        u += p.motor.y * gaussians(noise_words(p.flags.x, j, 1u)).x;
    }
    let limit = c.gains.w;
    if limit > 0.0 {
        u = clamp(u, -limit, limit);
    }
    return u;
}

// LostRule::is_lost: outside the lost box, or above the lost level.
fn is_lost(p: PlantHead, x: vec4<F>) -> bool {
    let e = error_from_top(x);
    if any(abs(e) > p.lost) {
        return true;
    }
    let level = p.motor.z;
    if level > 0.0 {
        let pe = p.lost_p0 * e.x + p.lost_p1 * e.y + p.lost_p2 * e.z + p.lost_p3 * e.w;
        return dot(e, pe) > level;
    }
    return false;
}

// The supervisor's after_step on x at step `step`: switch (the first switch is the
// one recorded), or give the arm up.
fn decide(c: Cell, p: PlantHead, run: Run, x: vec4<F>, step: u32) -> Run {
    var r = run;
    if c.flags.z == 2u {
        // Energy PFL's mode: whether its LQR has the arm (no latch).
        let caught = pfl_catches(c, pfl_error(x));
        r.flags.x = select(0u, 1u, caught);
        if caught && r.flags.w == 0u {
            r.flags.z = step;
            r.flags.w = 1u;
        }
        return r;
    }
    if r.flags.x == 0u {
        if c.flags.w != 0u && admits(c, x) {
            r.flags.x = 1u;
            if r.flags.w == 0u {
                r.flags.z = step;
                r.flags.w = 1u;
            }
        }
    } else if (p.flags.z & LOST_RULE) != 0u && is_lost(p, x) {
        r.flags.x = 0u;
    }
    return r;
}

fn general(i: u32) {
    let c = cells[i];
    let p = plants[i].head;
    var r = runs[i];
    let dt = c.misc.y;
    let sampled = (p.flags.z & SAMPLED) != 0u;
    let exact = (p.flags.z & EXACT) != 0u;
    let period = max(c.flags.y, 1u);
    let base = i * dispatch.memory_stride;
    let end = min(dispatch.step_end, c.flags.x);
    // Through exact sensors the rule sees the initial state; otherwise the first
    // measurement.
    if dispatch.step_begin == 0u && exact {
        r = decide(c, p, r, r.x, 0u);
    }
    if dispatch.step_begin == 0u {
        r = judge(c, r, r.x, 0u);
    }
    var lowest = r.stats.y;
    for (var k = dispatch.step_begin; k < end; k = k + 1u) {
        if r.flags.y != 0u || r.verdict.w != 0u {
            break;
        }
        let x = r.x;
        let t = F(k) * dt;
        if sampled && k % period == 0u {
            // A control instant: measure, decide on what is read, ask the law, drive
            // the motor (stats.z is the torque it applied last).
            let j = k / period;
            var seen = x;
            if !exact {
                seen = measure(p, base, j, x);
                r = decide(c, p, r, seen, k);
            }
            let desired = law(c, r.flags.x, seen, terms(c, seen), &lowest);
            r.stats.z = actuate(c, p, j, desired, r.stats.z);
        }
        let mode = r.flags.x;
        let held = r.stats.z;
        let tau0 = stage_torque(c, mode, x, sampled, held, &lowest);
        r.stats.x = max(r.stats.x, abs(tau0));
        let k1 = general_derivative(i, p, x, t, tau0);
        let y2 = x + 0.5 * dt * k1;
        let k2 = general_derivative(i, p, y2, t + 0.5 * dt, stage_torque(c, mode, y2, sampled, held, &lowest));
        let y3 = x + 0.5 * dt * k2;
        let k3 = general_derivative(i, p, y3, t + 0.5 * dt, stage_torque(c, mode, y3, sampled, held, &lowest));
        let y4 = x + dt * k3;
        let k4 = general_derivative(i, p, y4, t + dt, stage_torque(c, mode, y4, sampled, held, &lowest));
        if !advance(&r, x, (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)) {
            break;
        }
        let y = r.x;
        if exact {
            r = decide(c, p, r, y, k + 1u);
        }
        r = judge(c, r, y, k + 1u);
    }
    r.stats.y = lowest;
    runs[i] = r;
}
