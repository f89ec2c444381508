//! `launch bench latency`: what a frame costs from one process to another,
//! on the network's own frames and services, beside the baselines that bound
//! it, measured in one invocation.
//!
//! - The network: the real units, with the latency probe on (each process
//!   takes CLOCK_MONOTONIC timestamps of its own sends and receipts; the
//!   clock is the same in every process) and no recording. From them:
//!   plant -> ECU (bus frame sent to received), ECU -> plant (frame sent to
//!   received), the round trip plant -> ECU -> plant, and the full tick (bus
//!   frame out to the last ECU frame of that tick in).
//! - Baselines: a ping-pong on two atomics with busy-spin between two threads
//!   (the floor: a cache-line round trip; a process boundary adds nothing to
//!   it), a bare iceoryx2 ping-pong between two processes with the same wait
//!   strategy, and a Unix datagram socket ping-pong between two processes.
//!
//! Ping-pongs report the round trip. Every measurement gives p50, p90, p99,
//! p99.9, max and its sample count, from an HDR histogram.

pub mod baselines;
mod network;
pub mod realtime;

use std::time::Duration;

use record::quantiles::Quantiles;
use serde::{Deserialize, Serialize};
use transport::run::WaitStrategy;

use self::baselines::{atomics, iceoryx2, uds};
pub use self::network::network;
use crate::Failure;
use crate::spec::RunSpec;

/// One measurement: the JSON schema of `--out`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    pub what: String,
    pub layout: String,
    pub wait: String,
    pub samples: u64,
    pub p50_ns: u64,
    pub p90_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    /// For the network's round trip: its p50 and p99 over the bare iceoryx2
    /// ping-pong's of the same layout and wait.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ratio_p50_to_bare_iceoryx2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ratio_p99_to_bare_iceoryx2: Option<f64>,
    /// For a remote unit's round trip: its p50 and p99 over the bare zenoh
    /// ping-pong's to the same host, with the same wait.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ratio_p50_to_bare_zenoh: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ratio_p99_to_bare_zenoh: Option<f64>,
}

/// Percentiles of a set of nanosecond durations.
pub fn summarize(what: &str, layout: &str, wait: &str, values: impl IntoIterator<Item = u64>) -> Measurement {
    let q = Quantiles::of(values);
    Measurement {
        what: what.to_string(),
        layout: layout.to_string(),
        wait: wait.to_string(),
        samples: q.len(),
        p50_ns: q.at(0.50),
        p90_ns: q.at(0.90),
        p99_ns: q.at(0.99),
        p999_ns: q.at(0.999),
        // exact, not the histogram's bucket
        max_ns: q.max(),
        ratio_p50_to_bare_iceoryx2: None,
        ratio_p99_to_bare_iceoryx2: None,
        ratio_p50_to_bare_zenoh: None,
        ratio_p99_to_bare_zenoh: None,
    }
}

/// Where the processes of a measurement run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Every process on the first CPU.
    OneCore,
    /// The two ends (the plant and the ECUs) on different CPUs.
    TwoCores,
    /// No pinning.
    Unpinned,
    /// Every process restricted to the first two CPUs.
    Restricted,
    /// The network's processes as its file pins them (`[units.X] cpus`),
    /// the default for a network that pins any; the baselines unpinned but
    /// the zenoh ping, which runs on the plant's CPUs (its host's).
    AsNetwork,
}

impl Layout {
    pub const ALL: [Layout; 4] = [Layout::OneCore, Layout::TwoCores, Layout::Unpinned, Layout::Restricted];

    pub fn name(self) -> &'static str {
        match self {
            Layout::OneCore => "one core",
            Layout::TwoCores => "two cores",
            Layout::Unpinned => "unpinned",
            Layout::Restricted => "restricted to 2 cores",
            Layout::AsNetwork => "as the network pins",
        }
    }

    /// CPUs of the two ends (ping and pong, or plant and ECUs).
    pub(crate) fn ends(self, cpus: &[usize]) -> Result<(Vec<usize>, Vec<usize>), String> {
        let need = |n: usize| {
            if cpus.len() < n {
                Err(format!("layout `{}` needs {n} CPUs, this process may use {:?}", self.name(), cpus))
            } else {
                Ok(())
            }
        };
        Ok(match self {
            Layout::OneCore => {
                need(1)?;
                (vec![cpus[0]], vec![cpus[0]])
            }
            Layout::TwoCores => {
                need(2)?;
                (vec![cpus[0]], vec![cpus[1]])
            }
            Layout::Unpinned | Layout::AsNetwork => (Vec::new(), Vec::new()),
            Layout::Restricted => {
                need(2)?;
                (cpus[..2].to_vec(), cpus[..2].to_vec())
            }
        })
    }
}

pub(crate) fn wait_name(w: &WaitStrategy) -> String {
    w.describe()
}

/// Samples taken and dropped at the start (caches, connections, page
/// faults) before the `samples` that count.
pub const WARMUP: usize = 500;

/// How many of `n` samples to drop: the warm-up of a complete measurement
/// (leaving exactly `samples`), or a fifth of one the time bound cut short.
pub fn warmup(n: usize, samples: usize) -> usize {
    if n >= samples + WARMUP { n - samples } else { n / 5 }
}

/// The ratios of the network's round trip to the bare ping-pong's.
pub fn add_ratios(ms: &mut [Measurement]) {
    let bare: Vec<Measurement> = ms.iter().filter(|m| m.what == BARE_IOX).cloned().collect();
    for m in ms.iter_mut().filter(|m| m.what == ROUND_TRIP || m.what == FIRST_ANSWER) {
        if let Some(b) = bare.iter().find(|b| b.layout == m.layout && b.wait == m.wait && b.samples > 0) {
            m.ratio_p50_to_bare_iceoryx2 = Some(m.p50_ns as f64 / b.p50_ns.max(1) as f64);
            m.ratio_p99_to_bare_iceoryx2 = Some(m.p99_ns as f64 / b.p99_ns.max(1) as f64);
        }
    }
    let zenoh: Vec<Measurement> =
        ms.iter().filter(|m| m.what.starts_with("bare zenoh ping-pong to ")).cloned().collect();
    for m in ms.iter_mut().filter(|m| m.what.starts_with("remote round trip")) {
        let host = m.what.rsplit_once('@').and_then(|(_, h)| h.split_whitespace().next()).unwrap_or_default();
        if let Some(b) = zenoh
            .iter()
            .find(|b| b.what == bare_zenoh(host) && b.layout == m.layout && b.wait == m.wait && b.samples > 0)
        {
            m.ratio_p50_to_bare_zenoh = Some(m.p50_ns as f64 / b.p50_ns.max(1) as f64);
            m.ratio_p99_to_bare_zenoh = Some(m.p99_ns as f64 / b.p99_ns.max(1) as f64);
        }
    }
}

/// A remote unit's round trip, plant -> unit on `host` -> plant.
pub fn remote_round_trip(unit: &str, host: &str) -> String {
    format!("remote round trip plant -> {unit}@{host} -> plant")
}

/// The bare zenoh ping-pong to `host`'s agent.
pub fn bare_zenoh(host: &str) -> String {
    format!("bare zenoh ping-pong to {host} (round trip)")
}

pub const ROUND_TRIP: &str = "network round trip plant -> ECU -> plant";
pub const FIRST_ANSWER: &str = "network round trip, first ECU to answer";
pub const BARE_IOX: &str = "bare iceoryx2 ping-pong (round trip)";
pub const ATOMICS: &str = "atomics busy-spin ping-pong (round trip)";
pub const UDS: &str = "unix socket ping-pong (round trip)";

/// The table of a set of measurements.
pub fn table(ms: &[Measurement]) -> String {
    let us = |ns: u64| format!("{:.1}", ns as f64 / 1000.0);
    let mut s = format!(
        "{:<44} {:<22} {:<22} {:>8} {:>9} {:>9} {:>9} {:>9} {:>10}  {}\n",
        "what", "layout", "wait", "samples", "p50 us", "p90 us", "p99 us", "p99.9 us", "max us", "x bare"
    );
    for m in ms {
        if m.samples == 0 {
            s.push_str(&format!(
                "{:<44} {:<22} {:<22} {:>8}   none within the time bound: pathological here\n",
                m.what, m.layout, m.wait, 0
            ));
            continue;
        }
        let ratio = match (m.ratio_p50_to_bare_iceoryx2, m.ratio_p99_to_bare_iceoryx2) {
            (Some(a), Some(b)) => format!("p50 {a:.2}, p99 {b:.2}"),
            _ => match (m.ratio_p50_to_bare_zenoh, m.ratio_p99_to_bare_zenoh) {
                (Some(a), Some(b)) => format!("p50 {a:.2}, p99 {b:.2} (zenoh)"),
                _ => String::new(),
            },
        };
        s.push_str(&format!(
            "{:<44} {:<22} {:<22} {:>8} {:>9} {:>9} {:>9} {:>9} {:>10}  {}\n",
            m.what,
            m.layout,
            m.wait,
            m.samples,
            us(m.p50_ns),
            us(m.p90_ns),
            us(m.p99_ns),
            us(m.p999_ns),
            us(m.max_ns),
            ratio
        ));
    }
    s
}

/// Two lines: which layout and wait gave the lowest full tick here, and why.
pub fn explain(ms: &[Measurement]) -> String {
    let best = ms.iter().filter(|m| m.what == "network full tick" && m.samples > 0).min_by_key(|m| m.p50_ns);
    let find = |what: &str, layout: Layout, busy: bool, block: bool| {
        ms.iter().find(|m| {
            m.what == what
                && m.layout == layout.name()
                && (!busy || m.wait == "busy-poll")
                && (!block || m.wait == "block")
        })
    };
    let mut s = String::new();
    if let Some(b) = best {
        s.push_str(&format!(
            "Lowest tick time here: {}, {} (full tick p50 {:.1} us, p99 {:.1} us).\n",
            b.layout,
            b.wait,
            b.p50_ns as f64 / 1e3,
            b.p99_ns as f64 / 1e3
        ));
    }
    match (find(BARE_IOX, Layout::TwoCores, false, true), find(BARE_IOX, Layout::OneCore, false, true)) {
        (Some(x), Some(o)) => s.push_str(&format!(
            "Why: a blocking wake-up across the two vCPUs costs {:.0} us round trip here against {:.0} us on one core (the VM halts idle vCPUs); \
             a short yielding spin catches the frame before blocking, while busy-polling six processes on two cores starves the one that must run.\n",
            x.p50_ns as f64 / 1e3,
            o.p50_ns as f64 / 1e3
        )),
        _ => s.push_str(
            "Why: run with --matrix to compare layouts; a cross-core wake-up in a VM costs tens of microseconds, a same-core hand-off a few.\n",
        ),
    }
    s
}

/// Options of a latency run.
#[derive(Debug, Clone)]
pub struct LatencyOptions {
    pub samples: usize,
    pub matrix: bool,
    /// Time bound of each measurement.
    pub budget: Duration,
}

/// Every measurement of a run: the default (unpinned, the network's wait)
/// or the matrix of layouts and waits.
pub fn measure(
    spec: &RunSpec,
    o: &LatencyOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Measurement>, Failure> {
    let base = std::env::temp_dir().join(format!("launch-latency-{}", std::process::id()));
    let spin = if spec.wait.spin_us > 0 { spec.wait.spin_us } else { 100 };
    let (layouts, waits): (Vec<Layout>, Vec<WaitStrategy>) = if o.matrix {
        (Layout::ALL.to_vec(), vec![WaitStrategy::BLOCK, WaitStrategy::spin_then_block(spin), WaitStrategy::BUSY_POLL])
    } else {
        (vec![if spec.cpus.is_empty() { Layout::Unpinned } else { Layout::AsNetwork }], vec![spec.wait])
    };
    let mut ms = Vec::new();
    for (li, layout) in layouts.iter().enumerate() {
        for (wi, wait) in waits.iter().enumerate() {
            let tag = format!("{} / {}", layout.name(), wait.describe());
            progress(&format!("network, {tag}"));
            let dir = base.join(format!("net-{li}-{wi}"));
            ms.extend(network(spec, *layout, *wait, o.samples, o.budget, &dir)?);
            progress(&format!("iceoryx2 ping-pong, {tag}"));
            let v = iceoryx2(*layout, *wait, o.samples, o.budget)?;
            ms.push(summarize(BARE_IOX, layout.name(), &wait.describe(), v));
            for (host, endpoint) in remote_hosts(spec) {
                progress(&format!("zenoh ping-pong to host {host}, {tag}"));
                let cpus = match layout {
                    Layout::AsNetwork => spec.cpus.get(&bus::UnitId::Plant).cloned().unwrap_or_default(),
                    l => l.ends(&transport::clock::available_cpus()).map_err(Failure::Input)?.0,
                };
                let v = zenoh_ping(&host, &endpoint, wait, &cpus, o.samples, o.budget)?;
                ms.push(summarize(&bare_zenoh(&host), layout.name(), &wait.describe(), v));
            }
        }
        progress(&format!("atomics and socket ping-pongs, {}", layout.name()));
        let v = atomics(*layout, o.samples, o.budget).map_err(Failure::Input)?;
        ms.push(summarize(ATOMICS, layout.name(), "busy-spin", v));
        let v = uds(*layout, o.samples, o.budget)?;
        ms.push(summarize(UDS, layout.name(), "block", v));
    }
    let _ = std::fs::remove_dir_all(&base);
    add_ratios(&mut ms);
    Ok(ms)
}

/// The hosts of the network's remote units: name and endpoint, once each.
fn remote_hosts(spec: &RunSpec) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> =
        spec.units.values().filter_map(|u| u.remote.as_ref()).map(|r| (r.host.clone(), r.endpoint.clone())).collect();
    v.sort();
    v.dedup();
    v
}

/// The bare zenoh ping-pong to `host`, its ping end on `cpus` (the plant's).
#[cfg(feature = "remote")]
fn zenoh_ping(
    host: &str,
    ep: &str,
    wait: &WaitStrategy,
    cpus: &[usize],
    samples: usize,
    budget: Duration,
) -> Result<Vec<u64>, Failure> {
    let (host, ep, wait, cpus) = (host.to_string(), ep.to_string(), *wait, cpus.to_vec());
    std::thread::spawn(move || {
        transport::clock::pin(&cpus)?;
        crate::remote::pingpong::ping(&host, &ep, &wait, samples, budget)
    })
    .join()
    .map_err(|_| Failure::runtime("the ping thread panicked"))?
    .map_err(Failure::runtime)
}

#[cfg(not(feature = "remote"))]
fn zenoh_ping(host: &str, _: &str, _: &WaitStrategy, _: &[usize], _: usize, _: Duration) -> Result<Vec<u64>, Failure> {
    Err(Failure::Input(format!("host `{host}`: {}", crate::NO_REMOTE)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_data() {
        let m = summarize("x", "l", "w", 1..=1000u64);
        assert_eq!(m.samples, 1000);
        assert!((499..=501).contains(&m.p50_ns), "{}", m.p50_ns);
        assert!((899..=901).contains(&m.p90_ns), "{}", m.p90_ns);
        assert!((989..=991).contains(&m.p99_ns), "{}", m.p99_ns);
        assert!((998..=1000).contains(&m.p999_ns), "{}", m.p999_ns);
        assert_eq!(m.max_ns, 1000);
        // 3 significant digits at large values too
        let m = summarize("x", "l", "w", [1_000_000u64, 2_000_000, 30_000_000]);
        assert_eq!(m.samples, 3);
        assert_eq!(m.max_ns, 30_000_000);
        assert!(m.p999_ns <= m.max_ns && m.p99_ns <= m.max_ns);
        // one value: every percentile is it
        let one = summarize("x", "l", "w", [10_460_059u64]);
        assert_eq!((one.p50_ns, one.p999_ns, one.max_ns), (10_460_059, 10_460_059, 10_460_059));
        assert!((m.p50_ns as f64 - 2_000_000.0).abs() / 2_000_000.0 < 0.001, "{}", m.p50_ns);
        let e = summarize("x", "l", "w", std::iter::empty());
        assert_eq!((e.samples, e.p50_ns, e.max_ns), (0, 0, 0));
        // zero durations count (as the smallest bucket)
        assert_eq!(summarize("x", "l", "w", [0u64, 0]).samples, 2);
    }

    #[test]
    fn warm_up_leaves_the_samples_asked_for() {
        assert_eq!(warmup(10_500, 10_000), 500);
        assert_eq!(warmup(800, 300), 500);
        // cut short by the time bound: a fifth goes
        assert_eq!(warmup(100, 10_000), 20);
        assert_eq!(warmup(0, 10), 0);
    }

    #[test]
    fn ratios_pair_the_same_layout_and_wait() {
        let mut ms = vec![
            Measurement {
                p50_ns: 2000,
                p99_ns: 9000,
                ..summarize("network round trip plant -> ECU -> plant", "one core", "block", [1u64])
            },
            Measurement { p50_ns: 1000, p99_ns: 3000, ..summarize(BARE_IOX, "one core", "block", [1u64]) },
            Measurement { p50_ns: 5, p99_ns: 5, ..summarize(BARE_IOX, "two cores", "block", [1u64]) },
        ];
        add_ratios(&mut ms);
        assert_eq!(ms[0].ratio_p50_to_bare_iceoryx2, Some(2.0));
        assert_eq!(ms[0].ratio_p99_to_bare_iceoryx2, Some(3.0));
        assert_eq!(ms[1].ratio_p50_to_bare_iceoryx2, None);
    }

    #[test]
    fn json_schema() {
        let ms = vec![summarize("a", "unpinned", "block", [5u64, 6, 7])];
        let v: serde_json::Value = serde_json::to_value(&ms).unwrap();
        let o = v.as_array().unwrap()[0].as_object().unwrap();
        for key in ["what", "layout", "wait", "samples", "p50_ns", "p90_ns", "p99_ns", "p999_ns", "max_ns"] {
            assert!(o.contains_key(key), "{key}");
        }
        assert!(!o.contains_key("ratio_p50_to_bare_iceoryx2"), "absent unless computed");
        let back: Vec<Measurement> = serde_json::from_value(v).unwrap();
        assert_eq!(back, ms);
    }

    #[test]
    fn layouts_need_cpus() {
        assert!(Layout::TwoCores.ends(&[0]).is_err());
        assert_eq!(Layout::TwoCores.ends(&[2, 3]).unwrap(), (vec![2], vec![3]));
        assert_eq!(Layout::OneCore.ends(&[4, 5]).unwrap(), (vec![4], vec![4]));
        assert_eq!(Layout::Unpinned.ends(&[]).unwrap(), (vec![], vec![]));
        assert_eq!(Layout::Restricted.ends(&[0, 1, 2]).unwrap(), (vec![0, 1], vec![0, 1]));
    }
}
