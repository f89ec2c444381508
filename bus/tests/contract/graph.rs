//! Cargo enforces the contract's invariants: the contract, the controllers,
//! the physics and the in-process engine depend on no transport (no
//! iceoryx2 beyond its marker-trait crate, no nix, no libc) and on none of
//! the heavy crates of the tools around them (zenoh, a2lfile, ratatui,
//! tungstenite, parquet, plotters). A controller or the plant is bound to the transport
//! only by its unit binary, in `units`, where the transport is a dependency.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The crates `cargo tree` shows for a package's normal and build dependencies.
fn tree(package: &str) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .current_dir(root())
        .args(["tree", "-p", package, "-e", "normal,build", "--prefix", "none", "--locked", "--offline"])
        .output()
        .unwrap();
    assert!(o.status.success(), "cargo tree -p {package}: {}", String::from_utf8_lossy(&o.stderr));
    let mut names: Vec<String> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect();
    names.sort();
    names.dedup();
    names
}

/// The libraries a controller or the physics may use, and those built of them.
const PURE: [&str; 13] = [
    "bus",
    "input",
    "blocks",
    "vehicle",
    "plant",
    "driver",
    "hvc_ecu",
    "engine_ecu",
    "mg1_ecu",
    "mg2_ecu",
    "record",
    "inprocess",
    "optimum",
];

/// What none of them may depend on.
const FORBIDDEN: [&str; 14] = [
    "transport",
    "iceoryx2",
    "nix",
    "libc",
    "zenoh",
    "a2lfile",
    "ratatui",
    "parquet",
    "plotters",
    "tungstenite",
    "desk",
    "tokio",
    "units",
    "unit_main",
];

#[test]
fn no_controller_or_physics_library_depends_on_a_transport_or_a_tools_crate() {
    let mut wrong = Vec::new();
    for p in PURE {
        let names = tree(p);
        assert!(names.iter().any(|n| n == p), "cargo tree -p {p} lists {names:?}");
        for f in FORBIDDEN.iter().filter(|f| names.iter().any(|n| n == *f)) {
            wrong.push(format!("{p} depends on {f}"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_contract_depends_on_iceoryx2s_marker_trait_crate_alone_of_the_transport() {
    let names = tree("bus");
    assert!(names.iter().any(|n| n == "iceoryx2-bb-elementary-traits"), "{names:?}");
    let iox: Vec<&String> = names.iter().filter(|n| n.starts_with("iceoryx2")).collect();
    assert_eq!(iox, ["iceoryx2-bb-elementary-traits"], "bus depends on {names:?}");
}

#[test]
fn the_check_sees_a_transport_where_there_is_one() {
    // the test is only as good as the tree it reads: the unit binaries do depend on the transport
    let names = tree("units");
    for want in ["transport", "iceoryx2", "nix", "libc"] {
        assert!(names.iter().any(|n| n == want), "units should depend on {want}: {names:?}");
    }
}
