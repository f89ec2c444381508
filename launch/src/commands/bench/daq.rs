//! `launch bench network --xcp`: the network with a DAQ of every tick, in
//! two ways. A whole run with the DAQ against plain runs around it; and a
//! run in which a master's sessions come and go, the plant's own clock
//! timing the spans of ticks with the DAQ and those without a master. The
//! second sees the machine alike on both sides: this VM's two CPUs move
//! between host cores every few seconds (a cross-core round trip of 0.13
//! or 0.35 us), which moves a whole run's wall time by 30 % or more.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use record::summary::XcpSpan;
use rig::Failure;
use rig::spec::{Output, RunSpec};

/// How long a session's DAQ runs, and how long the master then stays away.
const SESSION: (Duration, Duration) = (Duration::from_millis(100), Duration::from_millis(100));

/// A port of loopback free for UDP and TCP alike (now).
fn free_port() -> Result<u16, Failure> {
    let fail = |e: std::io::Error| Failure::runtime(format!("finding a free port: {e}"));
    for _ in 0..100 {
        let udp = std::net::UdpSocket::bind("127.0.0.1:0").map_err(fail)?;
        let port = udp.local_addr().map_err(fail)?.port();
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() {
            return Ok(port);
        }
    }
    Err(Failure::runtime("finding a free port: none free for UDP and TCP in 100 tries"))
}

/// `spec` with the plant serving XCP on TCP at a free port of loopback.
fn with_slave(spec: &RunSpec) -> Result<(RunSpec, String), Failure> {
    let port = free_port()?;
    let address = format!("127.0.0.1:{port}");
    let mut spec = spec.clone();
    spec.xcp = Some(transport::run::XcpConfig {
        address: address.clone(),
        wait_s: Some(30.0),
        id: "bench".into(),
        secret_file: None,
    });
    Ok((spec, address))
}

/// The network with a master on a thread of its own (at idle priority: it
/// reads in the gaps, as the slave's thread sends in them) running
/// `master` against the slave's address; the run's summary and what the
/// master returned.
fn with_master<T: Send + 'static>(
    spec: &RunSpec,
    out: &Output,
    stop: &Arc<AtomicBool>,
    master: impl FnOnce(&str) -> Result<T, xcp::master::MasterError> + Send + 'static,
) -> Result<(record::Summary, T), Failure> {
    let (spec, address) = with_slave(spec)?;
    let thread = std::thread::Builder::new()
        .name("xcp-master".into())
        .spawn(move || {
            transport::clock::set_idle_priority();
            master(&address)
        })
        .map_err(|e| Failure::runtime(format!("starting the XCP master: {e}")))?;
    let summary = rig::supervise::run_network(&spec, out, stop)?;
    let got = thread.join().map_err(|_| Failure::runtime("the XCP master panicked"))?.map_err(Failure::runtime)?;
    Ok((summary, got))
}

/// The network as processes with a master sampling `n` signals every
/// tick; its wall time from tick 0, and how often and how long the plant
/// waited for the slave's queue. `Err` if a tick's sample is missing.
pub(super) fn network_with_daq(
    spec: &RunSpec,
    out: &Output,
    stop: &Arc<AtomicBool>,
    n: usize,
) -> Result<(f64, (u64, f64)), Failure> {
    let signals = xcp::master::signals(n);
    let (summary, samples) = with_master(spec, out, stop, move |address| {
        xcp::master::daq_count(address, &signals, Duration::from_secs(30))
    })?;
    if samples != spec.ticks {
        return Err(Failure::runtime(format!("the XCP master got {samples} samples of {} ticks", spec.ticks)));
    }
    let waits = summary.xcp.as_ref().map(|x| (x.waits_count, x.waited_s)).unwrap_or_default();
    Ok((summary.wall_time_s, waits))
}

/// What a run of sessions measured.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Sessions {
    pub count: usize,
    /// Each DAQ span's cost against the spans without a master next to it, %.
    pub costs_pct: Vec<f64>,
}

/// The network with a master whose sessions of a DAQ of `n` signals come
/// and go (each checked: every tick of it sampled once, in order), and the
/// DAQ's cost from the plant's spans. `Err` if a session sampled a tick
/// the plant did not hand over.
pub(super) fn network_with_sessions(
    spec: &RunSpec,
    out: &Output,
    stop: &Arc<AtomicBool>,
    n: usize,
) -> Result<Sessions, Failure> {
    let signals = xcp::master::signals(n);
    let (summary, sessions) = with_master(spec, out, stop, move |address| {
        xcp::master::daq_sessions(address, &signals, SESSION, Duration::from_secs(30))
    })?;
    let spans = summary.xcp.map(|x| x.spans).unwrap_or_default();
    for s in &sessions {
        let (first, last) = (s.first_tick, s.last_tick);
        if let Some(p) = spans.iter().find(|p| !p.handed && p.from_tick <= last && first < p.to_tick) {
            return Err(Failure::runtime(format!(
                "a DAQ session sampled ticks {first}..={last}, but the plant did not hand ticks {}..{} to the slave",
                p.from_tick, p.to_tick
            )));
        }
    }
    Ok(Sessions { count: sessions.len(), costs_pct: span_costs_pct(&spans) })
}

/// Each span with a DAQ against the spans without a master either side of
/// it (the nearest before and after, their ticks over their time): its
/// cost of their rate, %. The machine's own slowdowns, a few hundred ms
/// each here, fall on both sides of a comparison this close, or on one
/// comparison only. Left out: the first span (the run's start: its first
/// ticks map memory and fill caches, whatever runs), the last (which the
/// run's end cuts short) and the sessions' set-ups and ends (a master, no
/// DAQ).
pub(super) fn span_costs_pct(spans: &[XcpSpan]) -> Vec<f64> {
    let body = spans.get(1..spans.len().saturating_sub(1)).unwrap_or_default();
    let ticks = |p: &XcpSpan| p.to_tick.saturating_sub(p.from_tick) as f64;
    let rate = |ps: &[&XcpSpan]| {
        let s: f64 = ps.iter().map(|p| p.to_s - p.from_s).sum();
        (s > 0.0).then(|| ps.iter().map(|p| ticks(p)).sum::<f64>() / s)
    };
    let mut costs = Vec::new();
    for (i, d) in body.iter().enumerate().filter(|(_, p)| p.daq) {
        let before = body[..i].iter().rev().find(|p| !p.handed);
        let after = body[i + 1..].iter().find(|p| !p.handed);
        let around: Vec<&XcpSpan> = before.into_iter().chain(after).collect();
        if let (Some(r_daq), Some(r_around)) = (rate(&[d]), rate(&around))
            && ticks(d) > 0.0
        {
            costs.push(100.0 * (1.0 - r_daq / r_around));
        }
    }
    costs
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A span of `kind`: 'd' a DAQ, 'h' a master without one, 'n' no master.
    fn span(from_tick: u64, to_tick: u64, from_s: f64, to_s: f64, kind: char) -> XcpSpan {
        XcpSpan { from_tick, to_tick, from_s, to_s, handed: kind != 'n', daq: kind == 'd' }
    }

    #[test]
    fn each_daq_span_is_against_the_spans_without_a_master_either_side_of_it() {
        let spans = [
            // the run's start: left out
            span(0, 100, 0.0, 5.0, 'd'),
            span(100, 200, 5.0, 6.0, 'n'),
            span(200, 210, 6.0, 7.0, 'h'),
            // 100 ticks/s against (100 + 100) / (1 + 1.5) = 80/s: -25 %
            span(210, 310, 7.0, 8.0, 'd'),
            span(310, 320, 8.0, 9.0, 'h'),
            span(320, 420, 9.0, 10.5, 'n'),
            // 80/s against the one before: 100 / 1.5 = 66.7/s; the last (cut short) left out
            span(420, 520, 10.5, 11.75, 'd'),
            span(520, 530, 11.75, 14.0, 'n'),
        ];
        let c = span_costs_pct(&spans);
        assert_eq!(c.len(), 2, "{c:?}");
        assert!((c[0] + 25.0).abs() < 1e-9, "{c:?}");
        assert!((c[1] + 20.0).abs() < 1e-9, "{c:?}");
    }

    #[test]
    fn without_spans_of_both_kinds_there_is_no_cost() {
        assert!(span_costs_pct(&[]).is_empty());
        let start = span(0, 1, 0.0, 0.1, 'd');
        assert!(span_costs_pct(&[start, span(1, 100, 0.1, 1.0, 'd'), span(100, 200, 1.0, 2.0, 'n')]).is_empty());
        let h = span(100, 200, 1.0, 2.0, 'h');
        assert!(span_costs_pct(&[start, span(1, 100, 0.1, 1.0, 'd'), h, span(200, 201, 2.0, 2.1, 'n')]).is_empty());
    }
}
