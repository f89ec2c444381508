//! The `launch` tool: runs a network of the plant and its ECUs from a network
//! file, records every signal and writes the run's summary.

pub mod bare;
pub mod cleanup;
pub mod compare;
pub mod inprocess;
pub mod latency;
pub mod network;
pub mod process;
pub mod replay;
pub mod run;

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
}
