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
//! p99.9, max and its sample count (bucketed within 0.4 %, the maximum exact).

pub mod baselines;
pub mod measure;
mod network;
pub mod realtime;

use std::time::Duration;

use transport::run::WaitStrategy;

use self::baselines::{atomics, iceoryx2, uds};
pub use self::measure::*;
pub use self::network::network;
use crate::failure::Failure;
use crate::hosts::LinkSecurity;
use crate::spec::RunSpec;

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
            for (host, endpoint, security) in remote_hosts(spec) {
                progress(&format!("zenoh ping-pong to host {host}, {tag}"));
                let cpus = match layout {
                    Layout::AsNetwork => spec.cpus.get(&bus::UnitId::Plant).cloned().unwrap_or_default(),
                    l => l.ends(&transport::clock::available_cpus()).map_err(Failure::input)?.0,
                };
                let v = zenoh_ping(&host, &endpoint, &security, wait, &cpus, o.samples, o.budget)?;
                ms.push(summarize(&bare_zenoh(&host), layout.name(), &wait.describe(), v));
            }
        }
        progress(&format!("atomics and socket ping-pongs, {}", layout.name()));
        let v = atomics(*layout, o.samples, o.budget).map_err(Failure::input)?;
        ms.push(summarize(ATOMICS, layout.name(), "busy-spin", v));
        let v = uds(*layout, o.samples, o.budget)?;
        ms.push(summarize(UDS, layout.name(), "block", v));
    }
    let _ = std::fs::remove_dir_all(&base);
    add_ratios(&mut ms);
    Ok(ms)
}

/// The hosts of the network's remote units: name, endpoint and the link's
/// security, once each.
fn remote_hosts(spec: &RunSpec) -> Vec<(String, String, LinkSecurity)> {
    let mut v: Vec<(String, String, LinkSecurity)> = Vec::new();
    for r in spec.units.values().filter_map(|u| u.remote.as_ref()) {
        if !v.iter().any(|(h, _, _)| *h == r.host) {
            v.push((r.host.clone(), r.endpoint.clone(), r.security.clone()));
        }
    }
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// The bare zenoh ping-pong to `host`, its ping end on `cpus` (the
/// plant's): the remote gateway's `remote_unit ping`, which prints the
/// round trips (ns) as a JSON array.
fn zenoh_ping(
    host: &str,
    ep: &str,
    security: &LinkSecurity,
    wait: &WaitStrategy,
    cpus: &[usize],
    samples: usize,
    budget: Duration,
) -> Result<Vec<u64>, Failure> {
    let bin = crate::builds::remote_unit_binary().map_err(|e| Failure::Input(format!("host `{host}`: {e}")))?;
    let cpus: Vec<String> = cpus.iter().map(|c| c.to_string()).collect();
    let mut cmd = std::process::Command::new(&bin);
    cmd.args(["ping", "--host", host, "--endpoint", ep, "--samples", &samples.to_string()])
        .args(security.args())
        .args(["--budget-s", &budget.as_secs_f64().to_string(), "--spin-us", &wait.spin_us.to_string()])
        .args(["--cpus", &cpus.join(",")]);
    if wait.busy_poll {
        cmd.arg("--busy-poll");
    }
    let o = cmd.output().map_err(|e| Failure::runtime(format!("running {}: {e}", bin.display())))?;
    if !o.status.success() {
        return Err(Failure::runtime(format!(
            "the zenoh ping-pong to host `{host}` failed ({}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        )));
    }
    serde_json::from_slice(&o.stdout).map_err(|e| Failure::runtime(format!("the zenoh ping-pong's output: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
