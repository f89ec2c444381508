//! `launch sweep`: many runs from one file ([`plan`]), each a [`row`] into
//! its own directory, here N at a time ([`jobs`]) or one per call
//! (`--index`, a job array's task), and the table of them all ([`table`],
//! its figures in [`figures`], both written by [`collect`]).

pub mod collect;
pub mod figures;
pub mod jobs;
pub mod optimum_row;
pub mod plan;
pub mod row;
pub mod table;

pub use plan::{Plan, Row};
pub use row::{Outcome, PlanRecord, RowRecord, default_out, is_complete, row_dir, run_row, write_plan};
