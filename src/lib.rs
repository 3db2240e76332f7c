//! Pendubot Lab: the energy-based swing-up of Fantoni and Lozano (2002, ch. 5) for the
//! pendubot, with a linear balancer at the top; simulated, and shown on the GPU.
//!
//! Data flows one way, and each module imports only those listed before it (a test,
//! `tests/layout.rs`, holds the tree to this order):
//! [`model`] -> [`control`] -> [`sim`] -> [`scenario`] -> [`summary`], [`export`] ->
//! [`gpu`] -> [`batch`] -> [`robustness`] -> [`app`] (the worker thread) -> [`render`] ->
//! [`ui`] -> [`cli`].

pub mod app;
pub mod batch;
pub mod cli;
pub mod control;
pub mod export;
pub mod gpu;
pub mod model;
pub mod render;
pub mod robustness;
pub mod scenario;
pub mod sim;
pub mod summary;
pub mod ui;
