//! Reusable control and model blocks. No IO, no clocks, no IPC: every block is
//! a plain value stepped with an explicit `dt_s`.
//!
//! - [`Pi`]: PI controller with output limits and anti-windup by conditional
//!   integration (the integrator freezes while the output is saturated in the
//!   direction the error pushes).
//! - [`RateLimiter`], [`FirstOrderLag`]: signal shaping.
//! - [`Table1d`], [`Table2d`]: lookup tables, linear/bilinear, clamped at the edges.
//! - [`transforms`]: Clarke and Park transforms in the convention of the report's Eq. 26.

pub mod filters;
pub mod foc;
pub mod pi;
pub mod table;
pub mod transforms;

pub use filters::{FirstOrderLag, RateLimiter};
pub use pi::{Pi, PiGains};
pub use table::{Table1d, Table2d, TableError};
