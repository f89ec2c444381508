//! The contract's tests, one test binary: the frames' layout and units, the
//! interface hash, the tick contract's decisions one tick at a time, and
//! the dependency graph Cargo enforces.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod frames;
mod graph;
mod hash;
mod lockstep;
