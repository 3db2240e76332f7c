//! The built-in presets: the files under `assets/scenarios/`, compiled in.

/// The built-in presets: (name, TOML text).
pub const PRESETS: [(&str, &str); 8] = [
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
];

/// The scenario the app and the commands use when none is named.
pub const DEFAULT_PRESET: &str = "book-sim";

pub(crate) fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}
