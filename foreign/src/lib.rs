//! Controllers from other toolchains as units of the network: an FMU (FMI
//! 2.0 or 3.0 co-simulation, [`desc`], [`bind`], [`fmi`]) or a C shared
//! library ([`clib`]), behind the [`bus::Controller`] trait ([`host`]) so
//! that the unit host runs them as the transport runs a Rust unit; and the
//! bindings other toolchains build against ([`bindings`]: the C header, the
//! Python module).
//!
//! The one crate that loads foreign code: its `unsafe` is the calls into
//! it, each block saying why it holds. [`desc`] and [`bind`] run none (the
//! launcher reads an FMU with them before anything starts).

pub mod bind;
pub mod bindings;
pub mod clib;
pub mod desc;
pub mod fmi;
pub mod host;

pub use bind::{Binding, Tunable, bind};
pub use desc::{FmuError, FmuFile, ModelDescription};
pub use host::{CmdFrame, FmuOptions, HostError, Hosted};
