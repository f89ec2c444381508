//! Units on other hosts, over zenoh: its own crate and binaries, so that
//! `cargo build` of the core never compiles zenoh.
//!
//! Not iceoryx2's own link (`iceoryx2-link-tunnel` with its zenoh carrier):
//! it carries pub/sub and events, but only when its owner polls it
//! (`discover`, `propagate`), so a sample waits for the next poll (about
//! 20 ms round trip polled every millisecond, or a core spinning per host
//! with a p99 of 8 ms, measured here), and it forwards whole services. Ours
//! is a small gateway that forwards exactly what one remote unit needs and
//! wakes on arrival:
//!
//! ```text
//!  plant's host                                 unit's host
//!  plant ─ bus, calibrate, roster, tick ─▶ proxy ══ zenoh ══▶ agent ─▶ unit
//!  plant ◀─ frame, announce, done ──────── proxy ◀═ zenoh ═══ agent ◀─ unit
//! ```
//!
//! - [`proxy`]: `remote_unit`, the process the launcher
//!   starts in the unit's place on the plant's host: it asks the host's
//!   agent to start the unit, forwards its services both ways, copies its
//!   stderr to its own and ends with its exit status, so the launcher looks
//!   after it as after any unit.
//! - [`agent`]: `remote_agent` (or `launch agent`), on the unit's host: starts the binaries of
//!   its units dir it is asked for (nothing else), and stops them when the
//!   run ends or its launcher is gone.
//! - [`wire`]: the bytes on the link; [`link`]: the sessions (TLS with
//!   mutual authentication, or plaintext where asked) and keys; [`audit`]:
//!   who is on an agent's link;
//!   [`pingpong`]: the bare zenoh baseline of `launch bench latency`
//!   (`remote_unit ping`).

pub mod agent;
pub mod audit;
pub mod link;
pub mod pingpong;
pub mod proxy;
pub mod wire;
