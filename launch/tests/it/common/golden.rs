//! Golden traces: a digest of every channel of a record of the first 60 s of
//! UDDS at 1 ms, checked in under `tests/golden/` for both vehicles. A
//! change to the physics or a controller that stays inside every other
//! test's thresholds still changes a digest.
//!
//! A channel's line holds a hash of every one of its values (bit for bit),
//! its minimum, maximum and mean, and its value every 5 s, so the file's
//! diff shows which signals moved and by how much. After an intended
//! change: `UPDATE_GOLDEN=1 cargo test -p launch --test network golden`,
//! then review and commit the diff.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use record::mdf::MdfFile;

/// A sample of every channel this often, in rows.
const SAMPLE_EVERY: usize = 5000;

pub fn path(vehicle: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(format!("udds-60s-{vehicle}.txt"))
}

/// FNV-1a over the values' bit patterns.
pub fn fnv(values: impl Iterator<Item = f64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// The digest of a record: a header, then a line per channel.
pub fn digest(f: &MdfFile, vehicle: &str) -> String {
    let n = f.records();
    let mut out = format!(
        "# golden trace: udds from tick 0, every 1 ms tick, vehicle {vehicle}, {} channels x {n} rows\n\
         # rewrite: UPDATE_GOLDEN=1 cargo test -p launch --test network golden (then review this diff)\n\
         # channel [unit] fnv64-of-every-value min max mean | value at t = 0, 5, 10, ... s and at the last row\n",
        f.channels.len()
    );
    for c in &f.channels {
        let values: Vec<f64> = (0..n).map(|i| f.value(c, i)).collect();
        let (min, max) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
        let mean = values.iter().sum::<f64>() / n.max(1) as f64;
        write!(out, "{} [{}] {:016x} {min} {max} {mean} |", c.name, c.unit, fnv(values.iter().copied())).unwrap();
        for i in (0..n).step_by(SAMPLE_EVERY).chain(n.checked_sub(1)) {
            write!(out, " {}", values[i]).unwrap();
        }
        out.push('\n');
    }
    out
}

/// The lines of `got` that are not `want`'s, as a report.
pub fn differences(want: &str, got: &str) -> String {
    let mut s = String::new();
    let (w, g): (Vec<&str>, Vec<&str>) = (want.lines().collect(), got.lines().collect());
    if w.len() != g.len() {
        writeln!(s, "  {} lines in the golden file, {} now", w.len(), g.len()).unwrap();
    }
    for (a, b) in w.iter().zip(&g).filter(|(a, b)| a != b) {
        let name = a.split_whitespace().next().unwrap_or("");
        writeln!(s, "  {name}\n    golden: {a}\n    now:    {b}").unwrap();
    }
    s
}

/// Compares a record with the vehicle's golden trace (or, with
/// `UPDATE_GOLDEN=1`, rewrites the trace).
pub fn check(f: &MdfFile, vehicle: &str) {
    let got = digest(f, vehicle);
    let path = path(vehicle);
    if std::env::var("UPDATE_GOLDEN").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &got).unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; write it with UPDATE_GOLDEN=1", path.display()));
    assert!(
        want == got,
        "{vehicle}: the record differs from the golden trace {} in these channels:\n{}\
         if the change is intended, rewrite it (UPDATE_GOLDEN=1 cargo test -p launch --test network golden) and review the diff",
        path.display(),
        differences(&want, &got)
    );
}
