//! The built-in presets: the files under `assets/scenarios/`, compiled in.

/// The built-in presets: (name, TOML text).
pub const PRESETS: [(&str, &str); 13] = [
    ("book-sim", include_str!("../../../../assets/scenarios/book-sim.toml")),
    (
        "book-sim-book-k",
        include_str!("../../../../assets/scenarios/book-sim-book-k.toml"),
    ),
    (
        "book-experiment",
        include_str!("../../../../assets/scenarios/book-experiment.toml"),
    ),
    ("hanging", include_str!("../../../../assets/scenarios/hanging.toml")),
    ("pfl", include_str!("../../../../assets/scenarios/pfl.toml")),
    (
        "dfki-pendubot",
        include_str!("../../../../assets/scenarios/dfki-pendubot.toml"),
    ),
    (
        "dfki-pendubot-friction",
        include_str!("../../../../assets/scenarios/dfki-pendubot-friction.toml"),
    ),
    (
        "dfki-energy-pfl",
        include_str!("../../../../assets/scenarios/dfki-energy-pfl.toml"),
    ),
    (
        "dfki-tvlqr",
        include_str!("../../../../assets/scenarios/dfki-tvlqr.toml"),
    ),
    (
        "dfki-book-law-v1",
        include_str!("../../../../assets/scenarios/dfki-book-law-v1.toml"),
    ),
    (
        "dfki-book-law-v2",
        include_str!("../../../../assets/scenarios/dfki-book-law-v2.toml"),
    ),
    (
        "dfki-book-law-perf-v1",
        include_str!("../../../../assets/scenarios/dfki-book-law-perf-v1.toml"),
    ),
    (
        "dfki-book-law-perf-v2",
        include_str!("../../../../assets/scenarios/dfki-book-law-perf-v2.toml"),
    ),
];

/// The built-in trajectories: (name, CSV text), as `swing.trajectory` names them.
pub const TRAJECTORIES: [(&str, &str); 1] = [(
    "dfki-ilqr-pendubot",
    include_str!("../../../../assets/trajectories/dfki-ilqr-pendubot/trajectory.csv"),
)];

/// The scenario the app and the commands use when none is named.
pub const DEFAULT_PRESET: &str = "book-sim";

pub(crate) fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}
