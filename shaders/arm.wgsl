// The arm view: every shape is an instance, drawn as a quad around its bounds; the
// fragment shader evaluates the shape's signed distance in pixels and antialiases
// its edge over one pixel. Positions arrive in points relative to the view's top-left
// corner; `ppp` (pixels per point) makes the edge one physical pixel on HiDPI.

struct Globals {
    size_points: vec2<f32>,
    ppp: f32,
    _pad: f32,
};

struct Shape {
    // 0: capsule from a to b with radius r; 1: arc about a (radius r, thickness
    // p.x, start angle p.y, signed sweep p.z); 2: rounded box centred at a,
    // half-size b, corner radius r.
    @location(0) kind: u32,
    @location(1) a: vec2<f32>,
    @location(2) b: vec2<f32>,
    @location(3) r: f32,
    @location(4) p: vec4<f32>,
    @location(5) color: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;

struct VsOut {
    @builtin(position) position: vec4<f32>,
    @location(0) pixel: vec2<f32>,
    @location(1) @interpolate(flat) kind: u32,
    @location(2) @interpolate(flat) a: vec2<f32>,
    @location(3) @interpolate(flat) b: vec2<f32>,
    @location(4) @interpolate(flat) r: f32,
    @location(5) @interpolate(flat) p: vec4<f32>,
    @location(6) @interpolate(flat) color: vec4<f32>,
};

fn bounds(s: Shape) -> vec4<f32> {
    var lo: vec2<f32>;
    var hi: vec2<f32>;
    if s.kind == 0u {
        lo = min(s.a, s.b) - vec2<f32>(s.r);
        hi = max(s.a, s.b) + vec2<f32>(s.r);
    } else if s.kind == 1u {
        let e = s.r + 0.5 * s.p.x;
        lo = s.a - vec2<f32>(e);
        hi = s.a + vec2<f32>(e);
    } else {
        lo = s.a - s.b;
        hi = s.a + s.b;
    }
    return vec4<f32>(lo, hi);
}

@vertex
fn vs_main(@builtin(vertex_index) v: u32, s: Shape) -> VsOut {
    let corners = array<vec2<f32>, 6>(
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 0.0), vec2<f32>(0.0, 1.0),
        vec2<f32>(0.0, 1.0), vec2<f32>(1.0, 0.0), vec2<f32>(1.0, 1.0),
    );
    let ppp = globals.ppp;
    // One pixel and a half of margin for the antialiased edge.
    let margin = 1.5 / ppp;
    let c = corners[v];
    var pt: vec2<f32>;
    if s.kind == 0u {
        // A capsule gets a quad along its axis: a diagonal link then covers only its
        // own pixels, not its whole bounding box (software rasterizers feel this).
        let ab = s.b - s.a;
        let len = length(ab);
        var u = vec2<f32>(1.0, 0.0);
        if len > 0.0 {
            u = ab / len;
        }
        let n = vec2<f32>(-u.y, u.x);
        let e = s.r + margin;
        let along = mix(-e, len + e, c.x);
        let across = mix(-e, e, c.y);
        pt = s.a + u * along + n * across;
    } else {
        let bb = bounds(s);
        pt = mix(bb.xy - vec2<f32>(margin), bb.zw + vec2<f32>(margin), c);
    }
    var out: VsOut;
    let ndc = pt / globals.size_points * 2.0 - 1.0;
    out.position = vec4<f32>(ndc.x, -ndc.y, 0.0, 1.0);
    out.pixel = pt * ppp;
    out.kind = s.kind;
    out.a = s.a * ppp;
    out.b = s.b * ppp;
    out.r = s.r * ppp;
    out.p = vec4<f32>(s.p.x * ppp, s.p.y, s.p.z, s.p.w);
    out.color = s.color;
    return out;
}

fn sd_capsule(q: vec2<f32>, a: vec2<f32>, b: vec2<f32>, r: f32) -> f32 {
    let pa = q - a;
    let ba = b - a;
    let len2 = dot(ba, ba);
    var h = 0.0;
    if len2 > 0.0 {
        h = clamp(dot(pa, ba) / len2, 0.0, 1.0);
    }
    return length(pa - ba * h) - r;
}

const PI: f32 = 3.14159265358979;

fn sd_arc(q: vec2<f32>, c: vec2<f32>, radius: f32, thickness: f32, start: f32, sweep: f32) -> f32 {
    let d = q - c;
    // Angles grow counter-clockwise on screen (y points down in pixels).
    let ang = atan2(-d.y, d.x);
    // Position along the sweep, in radians from the start, in [0, 2 pi).
    var rel = (ang - start) * sign(sweep);
    rel = rel - 2.0 * PI * floor(rel / (2.0 * PI));
    let ring = abs(length(d) - radius) - 0.5 * thickness;
    let span = abs(sweep);
    if rel <= span {
        return ring;
    }
    // Outside the sweep: distance to the nearer end cap.
    let e0 = c + radius * vec2<f32>(cos(start), -sin(start));
    let end = start + sweep;
    let e1 = c + radius * vec2<f32>(cos(end), -sin(end));
    return min(length(q - e0), length(q - e1)) - 0.5 * thickness;
}

fn sd_box(q: vec2<f32>, c: vec2<f32>, half: vec2<f32>, r: f32) -> f32 {
    let d = abs(q - c) - half + vec2<f32>(r);
    return length(max(d, vec2<f32>(0.0))) + min(max(d.x, d.y), 0.0) - r;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    var d: f32;
    if in.kind == 0u {
        d = sd_capsule(in.pixel, in.a, in.b, in.r);
    } else if in.kind == 1u {
        d = sd_arc(in.pixel, in.a, in.r, in.p.x, in.p.y, in.p.z);
    } else {
        d = sd_box(in.pixel, in.a, in.b, in.r);
    }
    let coverage = clamp(0.5 - d, 0.0, 1.0);
    let alpha = in.color.a * coverage;
    // Premultiplied alpha, as egui's target expects.
    return vec4<f32>(in.color.rgb * alpha, alpha);
}
