//! Fuzzing every parser on stable Rust, as a test of its own (no libtest
//! harness, so that its counts show in `cargo test`'s output): each target
//! gets `HEV_FUZZ_CASES` inputs (default 100,000 times `HEV_TEST_SCALE`,
//! itself 0.1 by default: 10,000; `.ci/run` sets the scale to 1; in the
//! quick tier, a plain `cargo test` without `--include-ignored`, at most
//! 1,000), each a seed of the
//! target (a real file) put through 1 to 4 mutations drawn by proptest,
//! byte-level (bit flips, bytes set, ranges cut, bytes inserted, a
//! truncation) and structured (a number replaced by an extreme one, a
//! value by one of another type, a line dropped, doubled or moved).
//!
//! A panic fails the run and proptest shrinks it to a smallest input; so
//! does a refusal without a message naming the file. An input that takes
//! longer than `HANG_S` is a hang: the watchdog prints it, writes it to
//! `target/fuzz-hangs/` and aborts. With `HEV_FUZZ_KEEP=1` the inputs
//! refused for a reason not seen before (the message without its numbers)
//! are written to `tests/fuzz/corpus/<target>/` (a few accepted ones too),
//! named by their verdict: the corpus `tests/corpus.rs` replays.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod targets;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestError, TestRunner};

use targets::{TARGETS, Target, Verdict};

const DEFAULT_CASES: u32 = 100_000;
/// Inputs a target in the quick tier (a plain `cargo test`).
const QUICK_CASES: u32 = 1_000;
/// One input taking this long is a hang (the slowest parse is a few ms).
const HANG_S: u64 = 10;

/// Numbers and values a careless or hostile file holds.
const EXTREMES: [&str; 22] = [
    "0",
    "-0",
    "-1",
    "1e30",
    "-1e30",
    "1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "0.0000001",
    "65535",
    "\"text\"",
    "[]",
    "[1, 2]",
    "{}",
    "true",
    "\"\"",
];

#[derive(Debug, Clone)]
enum Mutation {
    Flip(usize, u8),
    Set(usize, u8),
    Cut(usize, usize),
    Insert(usize, Vec<u8>),
    Truncate(usize),
    Number(usize, usize),
    DropLine(usize),
    DoubleLine(usize),
    MoveLine(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0..8u8).prop_map(|(at, bit)| Mutation::Flip(at, bit)),
        (any::<usize>(), any::<u8>()).prop_map(|(at, b)| Mutation::Set(at, b)),
        (any::<usize>(), 1..64usize).prop_map(|(at, n)| Mutation::Cut(at, n)),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16)).prop_map(|(at, b)| Mutation::Insert(at, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 0..EXTREMES.len()).prop_map(|(k, e)| Mutation::Number(k, e)),
        any::<usize>().prop_map(Mutation::DropLine),
        any::<usize>().prop_map(Mutation::DoubleLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::MoveLine(a, b)),
    ]
}

/// Byte ranges of the numbers in `b` (digits with their sign, point and exponent).
fn numbers(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let mut s = i;
            if s > 0 && b[s - 1] == b'-' {
                s -= 1;
            }
            let mut e = i;
            while e < b.len() && (b[e].is_ascii_digit() || matches!(b[e], b'.' | b'e' | b'E' | b'_' | b'+' | b'-')) {
                e += 1;
            }
            out.push((s, e));
            i = e;
        } else {
            i += 1;
        }
    }
    out
}

fn line_starts(b: &[u8]) -> Vec<usize> {
    std::iter::once(0).chain(b.iter().enumerate().filter(|(_, c)| **c == b'\n').map(|(i, _)| i + 1)).collect()
}

fn line(b: &[u8], k: usize) -> (usize, usize) {
    let starts = line_starts(b);
    let s = starts[k % starts.len()];
    let e = b[s..].iter().position(|c| *c == b'\n').map(|p| s + p + 1).unwrap_or(b.len());
    (s, e)
}

fn apply(mut b: Vec<u8>, m: &Mutation) -> Vec<u8> {
    let at = |x: usize, len: usize| if len == 0 { 0 } else { x % len };
    match m {
        Mutation::Flip(x, bit) if !b.is_empty() => {
            let i = at(*x, b.len());
            b[i] ^= 1 << bit;
        }
        Mutation::Set(x, v) if !b.is_empty() => {
            let i = at(*x, b.len());
            b[i] = *v;
        }
        Mutation::Cut(x, n) if !b.is_empty() => {
            let i = at(*x, b.len());
            b.drain(i..(i + n).min(b.len()));
        }
        Mutation::Insert(x, v) => {
            let i = at(*x, b.len() + 1);
            b.splice(i..i, v.iter().copied());
        }
        Mutation::Truncate(x) => b.truncate(at(*x, b.len() + 1)),
        Mutation::Number(k, e) => {
            let nums = numbers(&b);
            if !nums.is_empty() {
                let (s, end) = nums[k % nums.len()];
                b.splice(s..end, EXTREMES[*e].bytes());
            }
        }
        Mutation::DropLine(k) => {
            let (s, e) = line(&b, *k);
            b.drain(s..e);
        }
        Mutation::DoubleLine(k) => {
            let (s, e) = line(&b, *k);
            let l = b[s..e].to_vec();
            b.splice(e..e, l);
        }
        Mutation::MoveLine(k, to) => {
            let (s, e) = line(&b, *k);
            let l: Vec<u8> = b.drain(s..e).collect();
            let starts = line_starts(&b);
            let i = starts[to % starts.len()];
            b.splice(i..i, l);
        }
        _ => {}
    }
    b
}

#[derive(Debug, Default)]
struct Tally {
    cases: u64,
    accepted: u64,
    refused: u64,
    slowest: Duration,
    /// The refusals' shapes seen (with `HEV_FUZZ_KEEP`), how many kept.
    shapes: std::collections::BTreeSet<String>,
    kept: usize,
}

/// Most inputs a run adds to a target's corpus.
const KEEP_MAX: usize = 40;

/// A refusal's reason without its numbers and the scratch path: two inputs
/// refused for the same reason have the same shape.
fn shape(message: &str, dir: &Path) -> String {
    let m = message.replace(&dir.display().to_string(), "");
    let m: String = m.chars().filter(|c| !c.is_ascii_digit()).collect();
    m.chars().take(90).collect()
}

/// Keeps `input` in the target's corpus when it is a new kind of verdict.
fn keep(t: Target, tl: &mut Tally, input: &[u8], verdict: &Verdict, dir: &Path) {
    let (name, new) = match verdict {
        Verdict::Accepted => ("accepted", tl.accepted <= 3),
        Verdict::Refused(m) => ("refused", tl.shapes.insert(shape(m, dir))),
    };
    if new && tl.kept < KEEP_MAX {
        let d = targets::corpus_dir(t.name);
        let _ = std::fs::create_dir_all(&d);
        let _ = std::fs::write(d.join(format!("{name}-{:016x}.{}", fnv(input), t.ext)), input);
        tl.kept += 1;
    }
}

/// The input being tried, since when: the watchdog's view.
type Current = Arc<Mutex<Option<(Instant, Vec<u8>)>>>;

fn watchdog(t: Target, current: Current, done: Arc<std::sync::atomic::AtomicBool>) {
    std::thread::spawn(move || {
        while !done.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(200));
            let cur = current.lock().unwrap_or_else(|e| e.into_inner());
            if let Some((t0, input)) = cur.as_ref()
                && t0.elapsed() > Duration::from_secs(HANG_S)
            {
                let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fuzz-hangs");
                let _ = std::fs::create_dir_all(&dir);
                let file = dir.join(format!("{}-{}.{}", t.name, std::process::id(), t.ext));
                let _ = std::fs::write(&file, input);
                eprintln!(
                    "fuzz {}: HANG: an input took over {HANG_S} s (kept in {}): {:?}",
                    t.name,
                    file.display(),
                    String::from_utf8_lossy(&input[..input.len().min(400)])
                );
                std::process::abort();
            }
        }
    });
}

fn fuzz(t: Target, cases: u32, scratch: &Path) -> Result<Tally, String> {
    let dir = scratch.join(t.name);
    std::fs::create_dir_all(&dir).unwrap();
    let seeds = (t.seeds)(&dir);
    let tally = Arc::new(Mutex::new(Tally::default()));
    let current: Current = Arc::new(Mutex::new(None));
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    watchdog(t, current.clone(), done.clone());
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 2_000,
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        ..Config::default()
    };
    // one seed for the whole run: the same inputs every time, a failure reproducible
    let mut runner = TestRunner::new_with_rng(
        config,
        proptest::test_runner::TestRng::from_seed(proptest::test_runner::RngAlgorithm::ChaCha, &[7; 32]),
    );
    let strategy = (0..seeds.len(), prop::collection::vec(mutation(), 1..=4));
    let keeping = std::env::var_os("HEV_FUZZ_KEEP").is_some();
    let result = runner.run(&strategy, |(seed, muts)| {
        let input = muts.iter().fold(seeds[seed].clone(), apply);
        *current.lock().unwrap_or_else(|e| e.into_inner()) = Some((Instant::now(), input.clone()));
        let t0 = Instant::now();
        let verdict = (t.check)(&input, &dir);
        let took = t0.elapsed();
        *current.lock().unwrap_or_else(|e| e.into_inner()) = None;
        let mut tl = tally.lock().unwrap_or_else(|e| e.into_inner());
        tl.cases += 1;
        tl.slowest = tl.slowest.max(took);
        match &verdict {
            Ok(Verdict::Accepted) => tl.accepted += 1,
            Ok(Verdict::Refused(_)) => tl.refused += 1,
            Err(defect) => return Err(TestCaseError::fail(defect.clone())),
        }
        if keeping && let Ok(v) = &verdict {
            keep(t, &mut tl, &input, v, &dir);
        }
        Ok(())
    });
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let tally = std::mem::take(&mut *tally.lock().unwrap_or_else(|e| e.into_inner()));
    match result {
        Ok(()) => Ok(tally),
        Err(TestError::Fail(why, (seed, muts))) => {
            let input = muts.iter().fold(seeds[seed].clone(), apply);
            let keep = save_failure(t, &input);
            Err(format!(
                "fuzz {}: {why} (smallest input kept in {}): {:?}",
                t.name,
                keep.display(),
                String::from_utf8_lossy(&input[..input.len().min(600)])
            ))
        }
        Err(TestError::Abort(why)) => Err(format!("fuzz {}: aborted: {why}", t.name)),
    }
}

/// A failing input, where the corpus can take it once fixed.
fn save_failure(t: Target, input: &[u8]) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fuzz-failures");
    let _ = std::fs::create_dir_all(&dir);
    let p = dir.join(format!("{}-{:016x}.{}", t.name, fnv(input), t.ext));
    let _ = std::fs::write(&p, input);
    p
}

fn fnv(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf29ce484222325u64, |h, c| (h ^ *c as u64).wrapping_mul(0x100000001b3))
}

/// libtest's arguments as `cargo test` passes them: the filters (a target's
/// name picks targets) and the `--skip` patterns; every other flag, and
/// the values of those that take one, are not filters.
fn filters_and_skips() -> (Vec<String>, Vec<String>) {
    const WITH_VALUE: [&str; 6] = ["--test-threads", "--format", "--logfile", "--color", "-Z", "--shuffle-seed"];
    let (mut filters, mut skips) = (Vec::new(), Vec::new());
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--skip" {
            skips.extend(args.next());
        } else if WITH_VALUE.contains(&a.as_str()) {
            args.next();
        } else if !a.starts_with('-') {
            filters.push(a);
        }
    }
    (filters, skips)
}

fn main() {
    let (args, skips) = filters_and_skips();
    if std::env::args().any(|a| a == "--list") {
        for t in TARGETS {
            println!("fuzz_{}: test", t.name);
        }
        return;
    }
    // a panic is a finding, reported with its message once shrunk: not a backtrace per try
    std::panic::set_hook(Box::new(|_| {}));
    let scale = std::env::var("HEV_TEST_SCALE").ok().and_then(|s| s.parse::<f64>().ok()).filter(|s| *s > 0.0);
    let scaled = (DEFAULT_CASES as f64 * scale.unwrap_or(0.1)).round().clamp(100.0, u32::MAX as f64) as u32;
    // the long tier (scripts/test passes --include-ignored): the scaled count;
    // a plain `cargo test`, the quick tier: QUICK_CASES
    let long = std::env::args().any(|a| a == "--include-ignored" || a == "--ignored");
    let tiered = if long { scaled } else { scaled.min(QUICK_CASES) };
    let cases = std::env::var("HEV_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(tiered);
    if !long {
        println!(
            "fuzz: the quick tier, {cases} inputs a target (`-- --include-ignored`, as scripts/test passes, runs {scaled})"
        );
    }
    let scratch = std::env::temp_dir().join(format!("launch-fuzz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let chosen: Vec<Target> = TARGETS
        .into_iter()
        .filter(|t| args.iter().all(|a| t.name.contains(a.as_str())))
        .filter(|t| !skips.iter().any(|s| t.name.contains(s.as_str())))
        .collect();
    let t0 = Instant::now();
    // two at a time: this machine's cores
    let queue = Arc::new(Mutex::new(chosen.clone()));
    let failures = Arc::new(Mutex::new(Vec::new()));
    let workers: Vec<_> = (0..2)
        .map(|_| {
            let (queue, failures, scratch) = (queue.clone(), failures.clone(), scratch.clone());
            std::thread::spawn(move || {
                while let Some(t) = queue.lock().unwrap_or_else(|e| e.into_inner()).pop() {
                    let t1 = Instant::now();
                    match fuzz(t, cases, &scratch) {
                        Ok(tl) => println!(
                            "fuzz {:<13} {} inputs: {} accepted, {} refused with a message, 0 panics, 0 hangs; \
                             slowest {:.1} ms; {:.1} s",
                            t.name,
                            tl.cases,
                            tl.accepted,
                            tl.refused,
                            tl.slowest.as_secs_f64() * 1e3,
                            t1.elapsed().as_secs_f64()
                        ),
                        Err(e) => {
                            println!("{e}");
                            failures.lock().unwrap_or_else(|e| e.into_inner()).push(t.name);
                        }
                    }
                }
            })
        })
        .collect();
    for w in workers {
        if w.join().is_err() {
            failures.lock().unwrap_or_else(|e| e.into_inner()).push("a worker");
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let failures = failures.lock().unwrap_or_else(|e| e.into_inner()).clone();
    println!(
        "fuzz: {} targets x {cases} inputs in {:.1} s; {} failed{}",
        chosen.len(),
        t0.elapsed().as_secs_f64(),
        failures.len(),
        if failures.is_empty() { String::new() } else { format!(": {}", failures.join(", ")) }
    );
    if !failures.is_empty() {
        std::process::exit(1);
    }
}
