//! The launcher's library, under the thin `launch` CLI: everything a run
//! needs but its physics and its transport.
//!
//! - [`network`]: network files; [`spec`]: a network file and the command
//!   line's overrides resolved into what to run; [`builds`]: where each
//!   unit's build lives (the one owner of that question).
//! - [`in_process`]: the whole network in this one process (the engine is
//!   the `inprocess` crate); [`supervise`]: the network as one process per
//!   unit, and the launcher's watch over them; [`iox_root`], [`cleanup`]:
//!   the run's iceoryx2 root and what dead runs left.
//! - [`compare`], [`replay`]: two runs side by side, one unit fed from a
//!   record; [`latency`], [`bare`]: the benches and the bare tick loop.

pub mod bare;
pub mod builds;
pub mod cleanup;
pub mod compare;
mod failure;
pub mod hosts;
pub mod in_process;
pub mod iox_root;
pub mod latency;
pub mod network;
pub mod progress;
pub mod replay;
pub mod spec;
pub mod supervise;

pub use failure::{Failure, abs, stop_flag};
