//! The launcher's integration tests, one test binary (linked once; its
//! tests run side by side, each run with an iceoryx2 root of its own test,
//! `common::iox_root`): real networks of processes, the command line, the
//! records read by the reference readers, the faults and the hardening.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod calibration;
mod can;
mod cli;
mod corpus;
mod faults;
mod first_hour;
mod fmu;
mod foreign;
mod hardening;
mod monitor;
mod network;
mod optimize;
mod realtime;
mod remote;
mod report;
mod swap;
mod sweep;
mod trust;
mod two_hosts;
mod udds;
mod web;
mod xcp;
mod xcp_lock;
