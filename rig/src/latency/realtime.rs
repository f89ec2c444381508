//! `launch bench realtime`: the network's real-time lateness against what
//! the machine itself gives, in one invocation.
//!
//! A VM's scheduler, its neighbours and its timer decide how late any
//! thread wakes at a 1 ms deadline; a network can only be judged against
//! that. So rounds alternate: first the bare deadline loop (a thread that
//! sleeps to each 1 ms deadline exactly as the plant does,
//! `transport::wait::sleep_until`, at the plant's SCHED_FIFO priority and
//! pinned to the plant's CPUs, doing nothing else), then the network in
//! real time for as long. Each gives the lateness of every deadline
//! (wake-up minus deadline), pooled over the rounds; the network also its
//! units' misses. The ratio network / bare says what the network adds.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::Spread;
use serde::Serialize;

use crate::failure::Failure;
use crate::spec::{Output, RunSpec};

/// A late wake-up: past the next deadline, the tick is missed outright.
const LATE_NS: u64 = 1_000_000;

/// One segment's (or the pooled) lateness.
#[derive(Debug, Clone, Serialize)]
pub struct Lateness {
    pub what: String,
    pub ticks: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// Deadlines woken more than 1 ms late, over all.
    pub late_frac: f64,
    /// The network: ticks on which a unit missed its deadline, over all.
    pub unit_miss_frac: Option<f64>,
}

impl Lateness {
    fn of(what: String, s: &Spread, unit_miss_frac: Option<f64>) -> Lateness {
        let us = |ns: u64| ns as f64 / 1e3;
        Lateness {
            what,
            ticks: s.len(),
            p50_us: us(s.quantile(0.5)),
            p99_us: us(s.quantile(0.99)),
            p999_us: us(s.quantile(0.999)),
            max_us: us(s.max()),
            late_frac: s.share_above(LATE_NS),
            unit_miss_frac,
        }
    }

    fn row(&self) -> String {
        let misses = self.unit_miss_frac.map(|f| format!("{:>10.3}", 100.0 * f)).unwrap_or_else(|| "         -".into());
        format!(
            "  {:<22} {:>8} {:>8.1} {:>8.0} {:>9.0} {:>8.0} {:>10.3} {misses}",
            self.what,
            self.ticks,
            self.p50_us,
            self.p99_us,
            self.p999_us,
            self.max_us,
            100.0 * self.late_frac
        )
    }
}

/// What `launch bench realtime` measured.
#[derive(Debug, Clone, Serialize)]
pub struct RealtimeBench {
    pub network: String,
    pub rounds: u32,
    pub seconds_per_segment: f64,
    pub plant_cpus: Vec<usize>,
    pub priority: Option<u8>,
    pub segments: Vec<Lateness>,
    pub bare: Lateness,
    pub net: Lateness,
    /// The network with a view's page open (the browser desk), when asked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub net_watched: Option<Lateness>,
    /// network / bare, of p50, p99, p99.9 and max.
    pub ratio_p50: f64,
    pub ratio_p99: f64,
    pub ratio_p999: f64,
    pub ratio_max: f64,
}

/// The bare deadline loop for `ticks` ms, on a thread placed as the plant
/// is: its CPUs, its SCHED_FIFO priority (one above the controllers').
fn bare_loop(ticks: u64, cpus: &[usize], priority: Option<u8>) -> Result<Spread, Failure> {
    let cpus = cpus.to_vec();
    let t = std::thread::Builder::new().name("bare-deadlines".into()).spawn(move || -> Result<Spread, String> {
        transport::clock::pin(&cpus).map_err(|e| e.to_string())?;
        if let Some(p) = priority {
            let p = transport::clock::priority_of(bus::UnitId::Plant, p);
            transport::clock::set_fifo_priority(p).map_err(|e| e.to_string())?;
        }
        let mut s = Spread::default();
        let t0 = Instant::now() + Duration::from_millis(1);
        for k in 0..ticks {
            let deadline = t0 + Duration::from_millis(k);
            transport::wait::sleep_until(deadline);
            s.record(Instant::now().saturating_duration_since(deadline).as_nanos() as u64);
        }
        Ok(s)
    });
    let t = t.map_err(|e| Failure::runtime(format!("starting the bare deadline loop: {e}")))?;
    match t.join() {
        Ok(r) => r.map_err(|e| Failure::runtime(format!("the bare deadline loop: {e}"))),
        Err(_) => Err(Failure::runtime("the bare deadline loop panicked")),
    }
}

/// The network in real time for the spec's ticks: its lateness (from its
/// summary's buckets) and its units' miss share.
fn network_segment(
    spec: &RunSpec,
    out: &Output,
    stop: &Arc<AtomicBool>,
    runner: Runner<'_>,
) -> Result<(Spread, f64), Failure> {
    let summary = runner(spec, out, stop)?;
    let rt = summary.realtime.ok_or_else(|| Failure::runtime("the real-time run has no real-time summary"))?;
    let mut s = Spread::default();
    for [v, n] in &rt.lateness_buckets_ns {
        s.record_n(*v, *n);
    }
    Ok((s, rt.missed_tick_frac))
}

/// How a segment runs the network (as `supervise::run_network` does, or with a view watching it).
pub type Runner<'a> = &'a dyn Fn(&RunSpec, &Output, &Arc<AtomicBool>) -> Result<record::Summary, Failure>;

/// Runs `rounds` of (bare loop, network), `seconds` each; with `watched`,
/// each round also runs the network that way (a view watching it).
pub fn run(
    network: &std::path::Path,
    spec: &RunSpec,
    (rounds, seconds): (u32, f64),
    stop: &Arc<AtomicBool>,
    watched: Option<Runner<'_>>,
) -> Result<RealtimeBench, Failure> {
    let plant_cpus = spec.cpus.get(&bus::UnitId::Plant).cloned().unwrap_or_default();
    let base = std::env::temp_dir().join(format!("launch-bench-rt-{}", std::process::id()));
    let (mut bare_all, mut net_all, mut watched_all) = (Spread::default(), Spread::default(), Spread::default());
    let (mut missed_ticks, mut net_ticks) = (0.0, 0u64);
    let (mut watched_missed, mut watched_ticks) = (0.0, 0u64);
    let plain: Runner<'_> = &|spec, out, stop| crate::supervise::run_network(spec, out, stop);
    let mut segments = Vec::new();
    let result = (|| -> Result<(), Failure> {
        for r in 1..=rounds {
            eprintln!("  round {r}/{rounds}: the bare deadline loop, {seconds} s");
            let b = bare_loop(spec.ticks, &plant_cpus, spec.rt_priority)?;
            if stop.load(Ordering::Relaxed) {
                return Err(Failure::Interrupted);
            }
            eprintln!("  round {r}/{rounds}: the network, {seconds} s");
            let out = Output { dir: base.join(format!("round-{r}")), progress: false };
            std::fs::create_dir_all(&out.dir).map_err(|e| Failure::runtime(format!("{}: {e}", out.dir.display())))?;
            let (n, miss) = network_segment(spec, &out, stop, plain)?;
            bare_all.merge(&b);
            net_all.merge(&n);
            missed_ticks += miss * n.len() as f64;
            net_ticks += n.len();
            segments.push(Lateness::of(format!("round {r}: bare loop"), &b, None));
            segments.push(Lateness::of(format!("round {r}: network"), &n, Some(miss)));
            if let Some(w) = watched {
                eprintln!("  round {r}/{rounds}: the network with a page open, {seconds} s");
                let out = Output { dir: base.join(format!("round-{r}-watched")), progress: false };
                std::fs::create_dir_all(&out.dir)
                    .map_err(|e| Failure::runtime(format!("{}: {e}", out.dir.display())))?;
                let (nw, mw) = network_segment(spec, &out, stop, w)?;
                watched_all.merge(&nw);
                watched_missed += mw * nw.len() as f64;
                watched_ticks += nw.len();
                segments.push(Lateness::of(format!("round {r}: watched"), &nw, Some(mw)));
            }
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&base);
    result?;
    let bare = Lateness::of("all rounds: bare loop".into(), &bare_all, None);
    let net = Lateness::of("all rounds: network".into(), &net_all, Some(missed_ticks / net_ticks.max(1) as f64));
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
    let net_watched = watched.map(|_| {
        let miss = watched_missed / watched_ticks.max(1) as f64;
        Lateness::of("all rounds: watched".into(), &watched_all, Some(miss))
    });
    Ok(RealtimeBench {
        net_watched,
        network: network.display().to_string(),
        rounds,
        seconds_per_segment: seconds,
        plant_cpus,
        priority: spec.rt_priority,
        ratio_p50: ratio(net.p50_us, bare.p50_us),
        ratio_p99: ratio(net.p99_us, bare.p99_us),
        ratio_p999: ratio(net.p999_us, bare.p999_us),
        ratio_max: ratio(net.max_us, bare.max_us),
        segments,
        bare,
        net,
    })
}

/// The table `launch bench realtime` prints.
pub fn print(b: &RealtimeBench) {
    let prio = b
        .priority
        .map(|p| {
            let plant = transport::clock::priority_of(bus::UnitId::Plant, p);
            format!("SCHED_FIFO {plant} (the controllers {p})")
        })
        .unwrap_or_else(|| "normal priority".into());
    let cpus = if b.plant_cpus.is_empty() { "unpinned".to_string() } else { format!("CPUs {:?}", b.plant_cpus) };
    println!(
        "real-time lateness at the 1 ms deadline: {}, {} rounds of {} s (bare loop, then network); plant's {cpus}, {prio}",
        b.network, b.rounds, b.seconds_per_segment
    );
    println!(
        "  {:<22} {:>8} {:>8} {:>8} {:>9} {:>8} {:>10} {:>10}",
        "", "ticks", "p50 us", "p99 us", "p99.9 us", "max us", "late>1ms %", "misses %"
    );
    for s in b.segments.iter().chain([&b.bare, &b.net]).chain(b.net_watched.as_ref()) {
        println!("{}", s.row());
    }
    println!(
        "  network / bare loop    p50 {:.2}x, p99 {:.2}x, p99.9 {:.2}x, max {:.2}x",
        b.ratio_p50, b.ratio_p99, b.ratio_p999, b.ratio_max
    );
    if let Some(w) = &b.net_watched {
        println!(
            "  watched / network      p50 {:.2}x, p99 {:.2}x, p99.9 {:.2}x, max {:.2}x; misses {:.4} % against {:.4} %",
            w.p50_us / b.net.p50_us,
            w.p99_us / b.net.p99_us,
            w.p999_us / b.net.p999_us,
            w.max_us / b.net.max_us,
            100.0 * w.unit_miss_frac.unwrap_or(0.0),
            100.0 * b.net.unit_miss_frac.unwrap_or(0.0)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bare_loop_wakes_at_each_deadline_and_counts_every_one() {
        let s = bare_loop(50, &[], None).unwrap();
        assert_eq!(s.len(), 50);
        assert!(s.max() >= s.quantile(0.5));
    }
}
