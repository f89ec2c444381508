//! `mode = "realtime"`: the same network paced at 1 kHz of wall clock, with
//! its deadline misses and tick lateness in the summary.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::common;
use common::{launch, network_file, scratch, summary, text};

const TAG: &str = "rt";

#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn a_realtime_run_is_paced_and_reports_misses_and_lateness() {
    let _g = common::alone();
    let d = scratch(TAG, "paced");
    // from the network file's `mode`
    let net = network_file(
        &d,
        "rt.toml",
        "cycle = \"udds\"\ninitial_soc_frac = 0.65\nmode = \"realtime\"\n[wait]\nspin_us = 20\n",
    );
    let out = d.join("o");
    let o = launch(&["run", net.to_str().unwrap(), "--duration", "3", "--out", out.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("real time    lateness p50"), "{}", text(&o));
    let s = summary(&out);
    assert_eq!((s.mode.as_str(), s.ticks), ("realtime", 3000));
    // 3000 ticks of 1 ms from tick 0's deadline cannot take less than 3 s
    assert!(s.wall_time_s >= 3.0, "{}", s.wall_time_s);
    let rt = s.realtime.unwrap();
    assert_eq!(rt.ticks, 3000);
    for u in ["driver", "hvc_ecu", "engine_ecu", "mg1_ecu", "mg2_ecu"] {
        let m = &rt.units[u];
        assert!(m.longest_miss_run_ticks <= m.miss_ticks && m.miss_ticks < 3000, "{u}: {m:?}");
    }
    let q = [rt.lateness_p50_us, rt.lateness_p99_us, rt.lateness_p999_us, rt.lateness_max_us];
    assert!(q.windows(2).all(|w| w[0] <= w[1]) && q[0] >= 0.0, "{q:?}");
    assert!((0.0..=1.0).contains(&rt.missed_tick_frac));

    // `--realtime` on the command line does the same; a lockstep run has no such section
    let lock = d.join("lock");
    let o = launch(&["run", "networks/udds.toml", "--duration", "1", "--out", lock.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(summary(&lock).mode, "lockstep");
    assert!(summary(&lock).realtime.is_none());
    let o = launch(&["run", "networks/udds.toml", "--realtime", "--in-process", "--duration", "1", "-q"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("run it as a network"), "{}", text(&o));
}

#[test]
fn a_bad_mode_is_refused_naming_the_choices() {
    let _g = common::shared();
    let d = scratch(TAG, "mode");
    let net = network_file(&d, "bad.toml", "cycle = \"udds\"\ninitial_soc_frac = 0.65\nmode = \"fast\"\n");
    let o = launch(&["run", net.to_str().unwrap(), "--duration", "1", "-q"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("bad.toml:4") && t.contains("lockstep") && t.contains("realtime"), "{t}");
}
