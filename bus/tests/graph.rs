//! The contract names no transport, in its dependency graph or in the
//! controllers' and the physics' sources: a controller or the plant's
//! physics is bound to the transport only by its unit's thin `main`.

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
    assert!(o.status.success(), "cargo tree: {}", String::from_utf8_lossy(&o.stderr));
    let mut names: Vec<String> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect();
    names.sort();
    names.dedup();
    names
}

#[test]
fn the_contract_depends_on_no_transport() {
    let names = tree("bus");
    // iceoryx2's marker-trait crate (no dependencies of its own) and nothing else
    assert_eq!(names, ["bus", "iceoryx2-bb-elementary-traits"], "bus depends on {names:?}");
    for forbidden in ["iceoryx2", "transport", "nix", "libc", "toml", "serde"] {
        assert!(!names.iter().any(|n| n == forbidden), "bus depends on {forbidden}");
    }
}

/// Every `.rs` file under `dir`, but a unit's binary (`main.rs`, `bin/`).
fn library_sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().filter_map(|e| e.ok()) {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if p.is_dir() && name != "bin" {
            library_sources(&p, out);
        } else if name.ends_with(".rs") && name != "main.rs" {
            out.push(p);
        }
    }
}

#[test]
fn controllers_and_physics_never_name_the_transport() {
    let mut files = Vec::new();
    for lib in ["driver", "hvc_ecu", "engine_ecu", "mg1_ecu", "mg2_ecu", "plant", "blocks", "vehicle", "bus"] {
        library_sources(&root().join(lib).join("src"), &mut files);
    }
    assert!(files.len() > 20, "{files:?}");
    let mut named = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if ["transport::", "iceoryx2::", "nix::", "libc::"].iter().any(|t| code.contains(t)) {
                named.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
            }
        }
    }
    assert!(named.is_empty(), "library code that names the transport:\n{}", named.join("\n"));
}
