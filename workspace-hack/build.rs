//! Empty: Cargo resolves a package's build dependencies only when it has a
//! build script, and this crate's build dependencies pin the features of
//! the crates built for the host (see Cargo.toml).

fn main() {}
