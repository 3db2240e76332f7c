//! Pendubot Lab's command line: one module a command, over the layer crates
//! (`pendubot-core`, `pendubot-batch`, `pendubot-render`, `pendubot-app`).

pub mod cli;
