//! Benchmark: the whole network in one process over the whole UDDS
//! (1,369,000 ticks), in release. Not a test: it measures and prints.
//!
//! ```text
//! cargo bench -p rig --bench in_process [-- RUNS]
//! ```
//!
//! Two figures per vehicle: the bare loop (plant and five controllers, the
//! summary observed every tick, nothing recorded), and `launch run
//! --in-process`'s path with the default 10 ms MDF record written by its
//! thread. Timings on a
//! shared machine are noisy: the minimum over runs is the figure to quote,
//! the spread says how noisy the machine was.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::time::Instant;

use inprocess::InProcessNetwork;
use record::SummaryBuilder;
use rig::in_process::run_in_process;
use rig::spec::{Output, Overrides, RunSpec};

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    (v[0], v[v.len() / 2], v[v.len() - 1])
}

fn main() {
    let runs: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(5);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let network = root.join("networks/udds.toml");
    println!("in-process UDDS, {runs} runs each (min / median / max wall time)");
    for vehicle in ["seed-2013", "prius-2010"] {
        let o = Overrides { vehicle: Some(root.join(format!("vehicles/{vehicle}.toml"))), ..Overrides::default() };
        let spec = RunSpec::resolve(&network, &o).unwrap();
        let mut bare = Vec::new();
        for _ in 0..runs {
            let mut net = InProcessNetwork::new(&spec.vehicle, spec.cycle.clone(), spec.initial_soc_frac);
            let mut sb = SummaryBuilder::new(spec.cycle.clone(), net.plant.sensors());
            let t0 = Instant::now();
            for _ in 0..spec.ticks {
                let row = net.tick();
                sb.observe(row);
            }
            bare.push(t0.elapsed().as_secs_f64());
            std::hint::black_box(sb);
        }
        let dir = std::env::temp_dir().join(format!("bench-in-process-{}", std::process::id()));
        let out = Output { dir: dir.clone(), progress: false };
        let mut full = Vec::new();
        for _ in 0..runs {
            let t0 = Instant::now();
            run_in_process(&spec, &out).unwrap();
            full.push(t0.elapsed().as_secs_f64());
        }
        let _ = std::fs::remove_dir_all(&dir);
        let ticks = spec.ticks as f64;
        for (what, v) in [("loop only", bare), ("with 10 ms MDF record", full)] {
            let (min, med, max) = stats(v);
            println!(
                "  {vehicle:<11} {what:<22} {min:6.3} / {med:6.3} / {max:6.3} s   {:>9.0} ticks/s   {:>5.0}x real time",
                ticks / min,
                ticks / 1000.0 / min
            );
        }
    }
}
