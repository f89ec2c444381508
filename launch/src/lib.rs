//! The `launch` tool: runs a network of the plant and its ECUs from a network
//! file, records every signal and writes the run's summary; compares,
//! replays, swaps, reports and measures.
//!
//! - [`cli`]: the command line; [`commands`]: what each command does.
//! - [`spec`]: a network file and the command line resolved into what to run;
//!   [`network`]: network files.
//! - [`inprocess`]: the whole network in this one process.
//! - [`supervise`]: the network as one process per unit, and the launcher's
//!   watch over them (start, announcements, restarts, swaps, stop).
//! - [`sweep`]: many runs from one sweep file, here or as a cluster's tasks.
//! - [`compare`], [`replay`], [`latency`], [`bare`]: what the other commands run.

pub mod a2l;
pub mod bare;
pub mod cleanup;
pub mod cli;
pub mod commands;
pub mod compare;
pub mod inprocess;
pub mod iox_root;
pub mod latency;
pub mod monitor;
pub mod network;
pub mod progress;
#[cfg(feature = "remote")]
pub mod remote;
pub mod replay;
pub mod spec;
pub mod supervise;
pub mod sweep;
pub mod xcp_master;

use std::path::{Path, PathBuf};

/// What a launch built without remote units says when asked for one.
pub const NO_REMOTE: &str = "this launch was built without remote units (zenoh): build it with `cargo build --release --workspace --features launch/remote`";

/// A failure of the tool: bad input (exit 2) or a failure while running (exit 1).
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// A file or value the user gave cannot be used.
    #[error("{0}")]
    Input(String),
    #[error("{0:#}")]
    Runtime(#[from] anyhow::Error),
    /// Ctrl-C or SIGTERM.
    #[error("interrupted; every unit was stopped")]
    Interrupted,
}

impl Failure {
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Input(_) => 2,
            Failure::Runtime(_) => 1,
            Failure::Interrupted => 130,
        }
    }

    /// A failure while running, from its message.
    pub fn runtime(msg: impl std::fmt::Display) -> Failure {
        Failure::Runtime(anyhow::anyhow!("{msg}"))
    }
}

/// The flag SIGINT and SIGTERM set, registered on the first call (one for
/// the process): a network of processes stops its units on it, the
/// in-process loop stops at the next check (every 16,384 ticks) and closes
/// its record.
pub fn stop_flag() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            let _ = signal_hook::flag::register(sig, Arc::clone(&flag));
        }
        flag
    })
    .clone()
}

/// A path made absolute (against the working directory), as the units get it.
pub fn abs(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}
