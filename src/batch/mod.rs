//! Many pendubots at once: basin and gain maps (CPU with rayon, GPU compute).

pub mod cli;
