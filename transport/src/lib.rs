//! The network's transport: how the units of a run reach each other over
//! iceoryx2 shared memory, on one machine, and nothing else. It holds the
//! services and their ports, the waits, the two runners (a controller's,
//! and the plant's loop with its observers), the run file every unit
//! reads, the clock, and the logs.
//! What the frames mean and what the plant decides about them is the
//! contract's (`bus`); a controller or the physics never depends on this
//! crate, only the unit binaries (`units`) do.
//!
//! Generic over the iceoryx2 service type: `ipc::Service` between
//! processes, `local::Service` between threads (the tests).

pub mod clock;
mod controller;
pub mod handover;
pub mod log;
pub mod messages;
pub mod monitor;
pub mod observe;
mod plant;
pub mod port;
pub mod run;
pub mod service;
mod settings;
pub mod speaker;
mod stream;
pub mod wait;

pub use controller::run_controller;
/// The service type between processes.
pub type Ipc = iceoryx2::prelude::ipc::Service;
/// The service type between threads of one process (tests).
pub type Local = iceoryx2::prelude::local::Service;
pub use observe::{Observer, Tick, Timing};
pub use plant::{MIN_ANSWER_WINDOW, PlantRun, run_plant};
pub use settings::{ControllerEnd, ControllerProbe, NetSettings, PlantEnd, PlantProbe};

/// Why a run could not go on.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("setting up {what}: {detail}")]
    Setup { what: String, detail: String },
    /// A service's payload layout differs from this build's.
    #[error(
        "service `{service}` carries a different payload layout than this build's `{type_name}` \
         (iceoryx2: IncompatibleTypes): this unit was built with interface hash {hash:016x}, \
         the network with another"
    )]
    IncompatibleTypes { service: String, type_name: &'static str, hash: u64 },
    /// The plant refused a unit before tick 0.
    #[error("{0}")]
    Refused(String),
    #[error("protocol error: {0}")]
    Protocol(String),
    #[error("stalled: {0}")]
    Stalled(String),
    #[error("termination requested")]
    Terminated,
}

impl From<bus::lockstep::Breach> for NetError {
    fn from(b: bus::lockstep::Breach) -> NetError {
        match b {
            bus::lockstep::Breach::Refused(m) => NetError::Refused(m),
            bus::lockstep::Breach::Protocol(m) => NetError::Protocol(m),
        }
    }
}

#[cfg(test)]
mod tests;
