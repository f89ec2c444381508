//! The features every shared crate is built with are the same in the core
//! build (`cargo build --release`: the default members, no dev-dependencies),
//! in the whole workspace with the tests (`cargo test --release --workspace`:
//! the remote gateway's zenoh and the dev-dependencies too) and in the
//! test-only builds (`cargo build -p test_builds --features ...`): so each
//! builds on the others' artifacts instead of compiling the crates again. A
//! dependency that turns on another feature shows here: add it to this
//! crate's Cargo.toml.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// (name, version, built for the host) -> features, from `cargo tree`: the
/// third-party crates (the workspace's own are cheap to build again, and a
/// test-only build changes some of them on purpose).
type Features = BTreeMap<(String, String, bool), BTreeSet<String>>;

fn tree(args: &[&str]) -> Features {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .args(["tree", "-f", "{p} |{f}|", "--prefix", "depth", "--no-dedupe", "--locked", "--offline"])
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "cargo tree {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    let mut out = Features::new();
    // (depth, host) of the ancestors: under a proc-macro everything is built for the host
    let mut stack: Vec<(usize, bool)> = Vec::new();
    for line in String::from_utf8_lossy(&o.stdout).lines() {
        let digits = line.chars().take_while(char::is_ascii_digit).count();
        let Ok(depth) = line[..digits].parse::<usize>() else { continue };
        let rest = &line[digits..];
        while stack.last().is_some_and(|(d, _)| *d >= depth) {
            stack.pop();
        }
        let (Some(open), Some(close)) = (rest.find('|'), rest.rfind('|')) else { continue };
        let mut words = rest[..open].split_whitespace();
        let (Some(name), Some(version)) = (words.next(), words.next()) else { continue };
        let host = stack.last().is_some_and(|(_, h)| *h) || rest[..open].contains("(proc-macro)");
        stack.push((depth, host));
        // a path dependency (`name v0.1.0 (/path/to/it)`) is the workspace's own
        if rest[..open].contains("(/") {
            continue;
        }
        let feats = rest[open + 1..close].split(',').filter(|f| !f.is_empty()).map(String::from);
        out.entry((name.to_string(), version.to_string(), host)).or_default().extend(feats);
    }
    out
}

/// Where `part` builds a crate `whole` builds too, with other features:
/// the crates it would compile again.
fn differences(part: &Features, whole: &Features) -> Vec<String> {
    part.iter()
        .filter_map(|(k, f)| {
            let w = whole.get(k)?;
            (w != f).then(|| {
                let (name, version, host) = k;
                let (more, fewer): (Vec<_>, Vec<_>) = (w.difference(f).collect(), f.difference(w).collect());
                format!(
                    "{name} {version}{}: the whole adds {more:?}, lacks {fewer:?}",
                    if *host { " (host)" } else { "" }
                )
            })
        })
        .collect()
}

#[test]
fn the_core_the_whole_workspace_and_the_test_builds_share_every_crates_features() {
    let whole = tree(&["--workspace", "-e", "normal,build,dev"]);
    assert!(whole.keys().any(|(n, ..)| n == "zenoh"), "the whole workspace includes the remote gateway");
    let core = tree(&["-e", "no-dev"]);
    assert!(!core.keys().any(|(n, ..)| n == "zenoh"), "the core build compiles no zenoh");
    let mut wrong = differences(&core, &whole);
    for feature in ["other-interface", "other-gain"] {
        let alt = tree(&["-p", "test_builds", "--features", feature, "-e", "no-dev"]);
        wrong.extend(differences(&alt, &whole).into_iter().map(|d| format!("test_builds/{feature}: {d}")));
    }
    assert!(wrong.is_empty(), "crates built with other features (pin them in workspace-hack):\n{}", wrong.join("\n"));
}
