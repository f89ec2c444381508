//! What a latency measurement is: its percentiles (from the one quantile
//! implementation, [`bus::Spread`]), where its processes run ([`Layout`]),
//! its warm-up, and the names of what is measured.

use bus::Spread;
use serde::{Deserialize, Serialize};
use transport::run::WaitStrategy;

/// A layout that this machine's CPUs cannot give.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("layout `{layout}` needs {need} CPUs, this process may use {have:?}")]
pub struct LayoutError {
    pub layout: &'static str,
    pub need: usize,
    pub have: Vec<usize>,
}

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
    let q = Spread::of(values);
    Measurement {
        what: what.to_string(),
        layout: layout.to_string(),
        wait: wait.to_string(),
        samples: q.len(),
        p50_ns: q.quantile(0.50),
        p90_ns: q.quantile(0.90),
        p99_ns: q.quantile(0.99),
        p999_ns: q.quantile(0.999),
        // exact, not the bucket's edge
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
    pub fn ends(self, cpus: &[usize]) -> Result<(Vec<usize>, Vec<usize>), LayoutError> {
        let need = |n: usize| {
            if cpus.len() < n { Err(LayoutError { layout: self.name(), need: n, have: cpus.to_vec() }) } else { Ok(()) }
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

pub fn wait_name(w: &WaitStrategy) -> String {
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
        // within 0.4 % at large values too
        let m = summarize("x", "l", "w", [1_000_000u64, 2_000_000, 30_000_000]);
        assert_eq!(m.samples, 3);
        assert_eq!(m.max_ns, 30_000_000);
        assert!(m.p999_ns <= m.max_ns && m.p99_ns <= m.max_ns);
        assert!((m.p50_ns as f64 - 2_000_000.0).abs() / 2_000_000.0 < 0.004, "{}", m.p50_ns);
        // one value: every percentile is it
        let one = summarize("x", "l", "w", [10_460_059u64]);
        assert_eq!((one.p50_ns, one.p999_ns, one.max_ns), (10_460_059, 10_460_059, 10_460_059));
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
    fn layouts_need_cpus() {
        assert!(Layout::TwoCores.ends(&[0]).is_err());
        assert_eq!(Layout::TwoCores.ends(&[2, 3]).unwrap(), (vec![2], vec![3]));
        assert_eq!(Layout::OneCore.ends(&[4, 5]).unwrap(), (vec![4], vec![4]));
        assert_eq!(Layout::Unpinned.ends(&[]).unwrap(), (vec![], vec![]));
        assert_eq!(Layout::Restricted.ends(&[0, 1, 2]).unwrap(), (vec![0, 1], vec![0, 1]));
    }
}
