//! What a command of the launcher ends with when it fails, and the two
//! small things every command shares: the stop flag and absolute paths.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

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

    /// Bad input, from any error that says what is wrong.
    pub fn input(e: impl std::fmt::Display) -> Failure {
        Failure::Input(e.to_string())
    }
}

/// The flag SIGINT and SIGTERM set, registered on the first call (one for
/// the process): a network of processes stops its units on it, the
/// in-process loop stops at the next check (every 16,384 ticks) and closes
/// its record.
pub fn stop_flag() -> Arc<AtomicBool> {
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
