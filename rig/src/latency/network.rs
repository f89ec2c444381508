//! The network's own latencies, from the probes its runners take: one way
//! each direction, the round trip, the first answer, the full tick.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context;
use bus::UnitId;
use transport::run::WaitStrategy;
use transport::{ControllerProbe, PlantProbe};

use super::measure::{
    FIRST_ANSWER, Layout, Measurement, ROUND_TRIP, WARMUP, remote_round_trip, summarize, wait_name, warmup,
};
use crate::failure::Failure;
use crate::spec::{Output, RunSpec};

/// The network's one-way, round-trip and full-tick latencies, from its own
/// probes. Returns the measurements (the pooled round trip of the units on
/// this host first; a remote unit's round trip from the plant's probe).
pub fn network(
    spec: &RunSpec,
    layout: Layout,
    wait: WaitStrategy,
    samples: usize,
    budget: Duration,
    dir: &Path,
) -> Result<Vec<Measurement>, Failure> {
    let (plant_cpus, ecu_cpus) = layout.ends(&transport::clock::available_cpus()).map_err(Failure::input)?;
    let mut s = spec.clone();
    s.wait = wait;
    s.record = false;
    s.record_csv = false;
    s.ticks = (samples + WARMUP) as u64;
    s.latency_probe_ticks = s.ticks;
    s.max_wall_s = Some(budget.as_secs_f64());
    if layout != Layout::AsNetwork {
        s.cpus = BTreeMap::new();
        s.cpus.insert(UnitId::Plant, plant_cpus);
        for u in UnitId::CONTROLLERS {
            s.cpus.insert(u, ecu_cpus.clone());
        }
    }
    let out = Output { dir: dir.to_path_buf(), progress: false };
    std::fs::create_dir_all(dir).context("creating the measurement directory")?;
    let stop = Arc::new(AtomicBool::new(false));
    crate::supervise::run_network(&s, &out, &stop)?;
    let read = |u: UnitId| -> Result<String, Failure> {
        let p = dir.join("latency").join(format!("{}.json", u.name()));
        Ok(std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?)
    };
    let plant: PlantProbe = serde_json::from_str(&read(UnitId::Plant)?).context("parsing the plant's probe")?;
    let (l, w) = (layout.name(), wait_name(&wait));
    let n = plant.all_in_ns.len().min(plant.bus_out_ns.len());
    let range = warmup(n, samples)..n;
    let mut out = Vec::new();
    let mut pooled = Vec::new();
    let mut first = vec![u64::MAX; n];
    let mut one_way = Vec::new();
    let mut remote = Vec::new();
    for (i, u) in UnitId::CONTROLLERS.iter().enumerate() {
        if let Some(r) = &spec.units[u].remote {
            // its probe is on its host; the round trip is the plant's alone
            let m = range.end.min(plant.in_ns[i].len());
            let rt = (range.start.min(m)..m).map(|k| plant.in_ns[i][k].saturating_sub(plant.bus_out_ns[k]));
            remote.push(summarize(&remote_round_trip(u.name(), &r.host), l, &w, rt));
            continue;
        }
        let e: ControllerProbe =
            serde_json::from_str(&read(*u)?).with_context(|| format!("parsing {}'s probe", u.name()))?;
        let m = range.end.min(e.bus_in_ns.len()).min(e.out_ns.len()).min(plant.in_ns[i].len());
        let r = range.start.min(m)..m;
        let down: Vec<u64> = r.clone().map(|k| e.bus_in_ns[k].saturating_sub(plant.bus_out_ns[k])).collect();
        let up: Vec<u64> = r.clone().map(|k| plant.in_ns[i][k].saturating_sub(e.out_ns[k])).collect();
        let rt: Vec<u64> = r.clone().map(|k| plant.in_ns[i][k].saturating_sub(plant.bus_out_ns[k])).collect();
        for (k, v) in r.zip(&rt) {
            first[k] = first[k].min(*v);
        }
        one_way.push(summarize(&format!("network plant -> {}", u.name()), l, &w, down));
        one_way.push(summarize(&format!("network {} -> plant", u.name()), l, &w, up));
        pooled.extend(rt);
    }
    out.push(summarize(ROUND_TRIP, l, &w, pooled));
    out.push(summarize(FIRST_ANSWER, l, &w, first[range.clone()].iter().copied().filter(|v| *v != u64::MAX)));
    let full: Vec<u64> = range.map(|k| plant.all_in_ns[k].saturating_sub(plant.bus_out_ns[k])).collect();
    out.push(summarize("network full tick", l, &w, full));
    out.extend(remote);
    out.extend(one_way);
    Ok(out)
}
