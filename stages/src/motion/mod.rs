//! Stages that move particles without solving for pressure.

pub mod ballistic;
