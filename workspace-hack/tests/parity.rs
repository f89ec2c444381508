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
        .args(["tree", "-f", "{p} |{f}|", "--no-dedupe", "--locked", "--offline", "--charset", "ascii"])
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "cargo tree {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    parse(&String::from_utf8_lossy(&o.stdout))
}

/// `cargo tree`'s indented output (4 characters a level; a
/// `[build-dependencies]` line before the build dependencies of the node
/// above it) -> the features of each crate, built for the host (a build
/// dependency or a proc-macro, and all under them) or for the target apart:
/// cargo compiles the two apart.
fn parse(text: &str) -> Features {
    let mut out = Features::new();
    // host[d]: the node at depth d is built for the host
    let mut host: Vec<bool> = Vec::new();
    // build[d]: the nodes now listed at depth d are build dependencies
    let mut build: Vec<bool> = Vec::new();
    for line in text.lines() {
        let body = line.trim_start_matches(|c| "|`- ".contains(c));
        let depth = (line.len() - body.len()) / 4;
        if body.starts_with('[') {
            // a section of the dependencies of the node at `depth`, listed at depth + 1
            build.resize(depth + 2, false);
            build[depth + 1] = body.starts_with("[build-dependencies]");
            continue;
        }
        let (Some(open), Some(close)) = (body.find('|'), body.rfind('|')) else { continue };
        host.truncate(depth);
        build.resize(depth + 1, false);
        build.truncate(depth + 1);
        let parent_host = depth > 0 && host.get(depth - 1).copied().unwrap_or(false);
        let is_host = parent_host || build[depth] || body[..open].contains("(proc-macro)");
        host.push(is_host);
        let mut words = body[..open].split_whitespace();
        let (Some(name), Some(version)) = (words.next(), words.next()) else { continue };
        // a path dependency (`name v0.1.0 (/path/to/it)`) is the workspace's own
        if body[..open].contains("(/") {
            continue;
        }
        let feats = body[open + 1..close].split(',').filter(|f| !f.is_empty()).map(String::from);
        out.entry((name.to_string(), version.to_string(), is_host)).or_default().extend(feats);
    }
    out
}

#[test]
fn a_build_dependency_is_told_from_a_normal_one() {
    let text = "\
a v0.1.0 (/w/a) ||
|-- libc v0.2.1 |std|
`-- b v1.0.0 |x|
    [build-dependencies]
    `-- libc v0.2.1 |default|
[build-dependencies]
`-- cc v1.0.0 ||
    `-- libc v0.2.1 |y|
";
    let f = parse(text);
    let key = |n: &str, host| (n.to_string(), "v0.2.1".to_string(), host);
    assert_eq!(f[&key("libc", false)], BTreeSet::from(["std".to_string()]));
    assert_eq!(f[&key("libc", true)], BTreeSet::from(["default".to_string(), "y".to_string()]));
    assert!(f.contains_key(&("b".to_string(), "v1.0.0".to_string(), false)));
    assert!(f.contains_key(&("cc".to_string(), "v1.0.0".to_string(), true)));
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
