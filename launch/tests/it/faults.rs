//! A real-time network that loses an ECU and carries on: real processes,
//! faults injected by the units themselves (`[units.UNIT] fault`), the
//! plant's safe state in the record, restarts, and what each fault does.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use record::mdf::{MdfFile, MdfReader};
use transport::run::FaultSpec;

use crate::common;
use common::{json, launch, network_file, root, scratch, summary, text};

const TAG: &str = "faults";

/// A drive that moves from the first second: 0 to 20 mph in 3 s, then 20 mph.
fn network(dir: &Path, extra: &str) -> PathBuf {
    let cycle = dir.join("drive.csv");
    std::fs::write(&cycle, "time_s,speed_mph\n0,0\n0.5,0\n3.5,20\n30,20\n").unwrap();
    let body =
        "cycle = \"drive.csv\"\ninitial_soc_frac = 0.65\nmode = \"realtime\"\nraster_ms = 1\n[wait]\nspin_us = 100\n";
    network_file(dir, "net.toml", &format!("{body}{extra}"))
}

fn events(s: &record::Summary, unit: &str, event: &str) -> Vec<u64> {
    s.realtime.as_ref().unwrap().events.iter().filter(|e| e.unit == unit && e.event == event).map(|e| e.tick).collect()
}

fn signal(m: &MdfFile, name: &str) -> Vec<f64> {
    let c = m.channel(name).unwrap_or_else(|| panic!("no channel {name}")).clone();
    (0..m.records()).map(|i| m.value(&c, i)).collect()
}

#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn a_killed_mg2_ecu_is_lost_safe_restarted_and_the_trace_followed_again() {
    let _g = common::alone();
    let d = scratch(TAG, "kill");
    let net = network(&d, "[units.mg2_ecu]\nrestart = \"on-failure\"\nfault = { kill_at_tick = 3000 }\n");
    let out = d.join("o");
    let o = launch(&["run", net.to_str().unwrap(), "--duration", "7", "--out", out.to_str().unwrap(), "-q"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("mg2_ecu (pid") && t.contains("was killed by signal 9 (SIGKILL)"), "{t}");
    assert!(t.contains("restarted mg2_ecu as pid"), "{t}");
    let s = summary(&out);
    let lost = events(&s, "mg2_ecu", "lost");
    assert_eq!(lost.len(), 1, "{:?}", s.realtime);
    // within 20 ticks of the kill
    assert!((3000..=3020).contains(&lost[0]), "lost at {}", lost[0]);
    assert_eq!(events(&s, "mg2_ecu", "announced").len(), 1, "{:?}", s.realtime);
    let back = events(&s, "mg2_ecu", "rejoined");
    assert_eq!(back.len(), 1, "{:?}", s.realtime);
    assert!(back[0] > lost[0] && back[0] < 5000, "rejoined at {}", back[0]);
    // the restarted process is one of the run's processes
    let pids: Vec<_> = s.processes.iter().filter(|p| p.unit == "mg2_ecu").collect();
    assert_eq!(pids.len(), 2, "{:?}", s.processes);

    // the record: every tick, MG2 safe (zero) from the loss until the rejoin, flagged
    let m = MdfReader::read(&out.join("record.mf4")).unwrap();
    let tick = signal(&m, "sensors.tick");
    assert_eq!(tick.len(), 7000);
    assert!(tick.iter().enumerate().all(|(i, t)| *t == i as f64));
    let (cmd, iq, torque) =
        (signal(&m, "mg2.torque_cmd_nm"), signal(&m, "mg2.q_current_ref_a"), signal(&m, "sensors.mg2_torque_nm"));
    let lost_bits = signal(&m, "sensors.net_lost_units_bits");
    let (l, b) = (lost[0] as usize, back[0] as usize);
    assert!(cmd[l - 1] != 0.0, "MG2 was driving before the kill");
    for k in l..b {
        assert_eq!((cmd[k], iq[k]), (0.0, 0.0), "tick {k}");
        // Sensors(k + 1) says unit 4 (mg2_ecu) was lost on tick k
        assert_eq!(lost_bits[k + 1] as u32 & 16, 16, "tick {k}");
    }
    // the motor's torque follows its zero current within a few ticks
    assert!(torque[l + 5..b].iter().all(|t| t.abs() < 1.0), "{:?}", &torque[l..b]);
    assert!(lost_bits[b + 1] == 0.0 && cmd[b + 5] != 0.0);
    // followed again within 2 s of the loss: inside the EPA band (2 mph) to the end
    let err = signal(&m, "driver.speed_error_mps");
    let worst = err[l + 2000..].iter().fold(0.0f64, |a, e| a.max(e.abs()));
    assert!(worst < 2.0 * 0.44704, "speed error up to {worst} m/s after the restart");
    assert!(common::leftovers(&prefix_of(&out)).is_empty());
}

fn prefix_of(out: &Path) -> String {
    let run = transport::run::RunFile::load(&out.join("run.toml")).unwrap();
    run.iceoryx_prefix
}

#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn freeze_drop_and_delay_each_do_what_they_say() {
    let _g = common::alone();
    let d = scratch(TAG, "ffd");
    let net = network(
        &d,
        "[units.hvc_ecu]\nfault = { freeze_at_tick = 2000, freeze_ms = 50 }\n\
         [units.mg1_ecu]\nfault = { drop_frac = 0.01, seed = 11 }\n\
         [units.engine_ecu]\nfault = { delay_us = 300 }\n",
    );
    // Real time on a shared machine: a stall of the machine itself (20 ms
    // with every unit late) can lose a unit no fault touched, or move the
    // frozen HVC's loss by a few ticks. The checks that hang on the
    // machine's timing are made first; a run that fails them is run again,
    // up to three times. A fault that does the wrong thing does it every time.
    let mut attempt = 0;
    let (out, s, lost, back) = loop {
        attempt += 1;
        let out = d.join(format!("o{attempt}"));
        let o = launch(&["run", net.to_str().unwrap(), "--duration", "5", "--out", out.to_str().unwrap(), "-q"]);
        let t = text(&o);
        assert!(o.status.success(), "{t}");
        let s = summary(&out);
        match timing_checks(&s) {
            Ok((lost, back)) => break (out, s, lost, back),
            Err(e) if attempt < 3 => eprintln!("attempt {attempt}: {e}; running again"),
            Err(e) => panic!("three runs, and the last: {e}"),
        }
    };
    let rt = s.realtime.as_ref().unwrap();
    // the record: while the HVC is lost the friction brakes follow the driver's pedal, the MGs are safe
    let m = MdfReader::read(&out.join("record.mf4")).unwrap();
    let (l, b) = (lost as usize, back as usize);
    let (mg1, mg2) = (signal(&m, "mg1.q_current_ref_a"), signal(&m, "mg2.q_current_ref_a"));
    let fuel = signal(&m, "engine.fuel_enable_flag");
    assert!(mg2[l - 1] != 0.0);
    assert!((l..b).all(|k| mg1[k] == 0.0 && mg2[k] == 0.0 && fuel[k] == 0.0));
    // every dropped MG1 frame (the seed fixes which) was held, and no other loss
    let f = FaultSpec { drop_frac: 0.01, seed: 11, ..FaultSpec::default() };
    let held = signal(&m, "sensors.net_held_units_bits");
    let dropped: Vec<usize> = (0..4999).filter(|k| f.drops(*k as u64)).collect();
    assert!((25..80).contains(&dropped.len()), "{}", dropped.len());
    for k in &dropped {
        assert_eq!(held[k + 1] as u32 & 8, 8, "mg1_ecu's frame of tick {k} was dropped");
    }
    let mg1_misses = rt.units["mg1_ecu"].miss_ticks;
    assert!(mg1_misses >= dropped.len() as u64, "{rt:?}");
    // a replay of MG1 from this record: the dropped ticks are not compared (the record holds
    // its previous frame there), every other is its own, bit for bit, unless a miss of its
    // own (late, so it skipped to the newest bus frame) came first
    let rp = d.join("replay");
    let o = launch(&[
        "replay",
        out.join("record.mf4").to_str().unwrap(),
        "--unit",
        "mg1_ecu",
        "--out",
        rp.to_str().unwrap(),
    ]);
    let r = json(&rp.join("replay.json"));
    assert!(r["held_ticks"].as_u64().unwrap() >= dropped.len() as u64, "{r}");
    if !o.status.success() {
        let first = r["first_divergent_tick"].as_u64().unwrap() as usize;
        let late = (0..first).any(|k| held[k + 1] as u32 & 8 != 0 && !f.drops(k as u64));
        assert!(late, "diverged at {first} with no miss of mg1_ecu's own before it: {}", text(&o));
    }
}

/// What the freeze, drop and delay run shows that hangs on the machine's
/// timing too: the frozen HVC lost once (20 misses of its own) and back by
/// itself, no other unit lost, the delayed engine ECU answering 300 us later
/// than it would (its frames still in time). The HVC's loss and rejoin
/// ticks, or what failed.
fn timing_checks(s: &record::Summary) -> Result<(u64, u64), String> {
    let rt = s.realtime.as_ref().ok_or("no real-time summary")?;
    let fail = |what: &str| Err(format!("{what}: {rt:?}"));
    let (lost, back) = (events(s, "hvc_ecu", "lost"), events(s, "hvc_ecu", "rejoined"));
    if lost.len() != 1 || !(2019..2030).contains(&lost[0]) {
        return fail(&format!("hvc_ecu lost at {lost:?}, not once in 2019..2030"));
    }
    if back.len() != 1 || !(2045..2120).contains(&back[0]) {
        return fail(&format!("hvc_ecu rejoined at {back:?}, not once in 2045..2120"));
    }
    if rt.units["hvc_ecu"].lost_ticks < 25 {
        return fail("hvc_ecu lost for under 25 ticks");
    }
    for unit in ["mg1_ecu", "engine_ecu"] {
        if !events(s, unit, "lost").is_empty() {
            return fail(&format!("{unit}, with no loss fault, was lost"));
        }
    }
    let p50 = |u: &str| rt.units[u].response_p50_us;
    if p50("engine_ecu") < 300.0 || p50("engine_ecu") <= p50("mg2_ecu") + 150.0 {
        return fail("the delayed engine_ecu's median response is not 300 us and 150 us above mg2_ecu's");
    }
    Ok((lost[0], back[0]))
}

#[test]
fn bad_faults_and_policies_are_refused_naming_what_is_wrong() {
    let _g = common::shared();
    let d = scratch(TAG, "bad");
    let net = network(&d, "");
    let n = net.to_str().unwrap();
    let refused = |args: &[&str], want: &str| {
        let o = launch(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(want), "{args:?}: {}", text(&o));
        assert!(!text(&o).contains("panicked"));
    };
    refused(&["run", n, "--fault", "mg2_ecu.kill_at_tick"], "expected UNIT.KEY=VALUE");
    refused(&["run", n, "--fault", "nobody.delay_us=3"], "`nobody` is not a unit");
    refused(&["run", n, "--fault", "plant.delay_us=3"], "the plant holds the run's clock");
    refused(&["run", n, "--fault", "mg2_ecu.delay_us=fast"], "is not a number");
    refused(&["run", n, "--fault", "mg2_ecu.no_such=1"], "no_such");
    refused(&["run", n, "--fault", "mg2_ecu.drop_frac=2"], "drop_frac = 2: a probability");
    refused(&["run", n, "--fault", "mg2_ecu.freeze_ms=50"], "needs freeze_at_tick");
    refused(&["run", n, "--lost-after", "0"], "--lost-after 0");
    // dropping frames and restarting need real time
    refused(&["run", "networks/udds.toml", "--fault", "mg1_ecu.drop_frac=0.1"], "needs a real-time run");
    let lock = network_file(
        &d,
        "lock.toml",
        "cycle = \"udds\"\ninitial_soc_frac = 0.65\n[units.mg2_ecu]\nrestart = \"on-failure\"\n",
    );
    refused(&["run", lock.to_str().unwrap()], "restart = \"on-failure\" needs a real-time run");
    let bad = network(&d, "[units.mg2_ecu]\nrestart = \"sometimes\"\n");
    refused(&["run", bad.to_str().unwrap()], "on-failure");
    let bad = network(&d, "[units.mg2_ecu]\nfault = { drop_frac = -1 }\n");
    refused(&["run", bad.to_str().unwrap()], "drop_frac = -1");
    let bad = network(&d, "[realtime]\npriority = 120\n");
    refused(&["run", bad.to_str().unwrap()], "realtime.priority");
    let bad = network(&d, "[units.plant]\ncpus = [999]\n");
    refused(&["run", bad.to_str().unwrap()], "CPU 999 is not one this process may run on");
}

#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn hvc_ecu_is_hot_swapped_during_a_real_time_run_with_no_tick_lost() {
    let _g = common::alone();
    let alt = common::alt_build("mg2_ecu_other_interface");
    let ecms = common::unit_binary("hvc_ecu_ecms");
    let d = scratch(TAG, "hot");
    let net = network(&d, "");
    let out = d.join("o");
    let run = common::launch_cmd()
        .current_dir(root())
        .args(["run", net.to_str().unwrap(), "--duration", "8", "--out", out.to_str().unwrap(), "-q"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let swap = |what: &str| launch(&["swap", out.to_str().unwrap(), what]);
    // until the run ticks (before tick 0 a swap is refused, saying so)
    let t0 = std::time::Instant::now();
    let refused = loop {
        std::thread::sleep(std::time::Duration::from_millis(200));
        if !out.join("run.toml").exists() {
            continue;
        }
        let o = swap(&format!("mg2_ecu={}", alt.display()));
        if !text(&o).contains("not reached tick 0") || t0.elapsed().as_secs() > 5 {
            break o;
        }
    };
    // another interface: refused, and mg2_ecu goes on as it was
    assert_eq!(refused.status.code(), Some(1), "{}", text(&refused));
    assert!(
        text(&refused).contains("interface hash") && text(&refused).contains("stays as it was"),
        "{}",
        text(&refused)
    );
    let o = swap(&format!("hvc_ecu={}", ecms.display()));
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("announced itself as hvc_ecu with this network's interface"), "{t}");
    let from: u64 = t.split("from tick ").nth(1).unwrap().split(';').next().unwrap().trim().parse().unwrap();
    let end = run.wait_with_output().unwrap();
    assert!(end.status.success(), "{}", text(&end));
    let s = summary(&out);
    let rt = s.realtime.as_ref().unwrap();
    assert_eq!(events(&s, "hvc_ecu", "handover"), vec![from], "{rt:?}");
    for u in ["driver", "hvc_ecu", "engine_ecu", "mg1_ecu", "mg2_ecu"] {
        assert!(events(&s, u, "lost").is_empty(), "{u}: {rt:?}");
    }
    let binaries: Vec<&str> = s.processes.iter().filter(|p| p.unit == "hvc_ecu").map(|p| p.binary.as_str()).collect();
    assert_eq!(binaries.len(), 2, "{binaries:?}");
    assert!(binaries[1].ends_with("hvc_ecu_ecms"), "{binaries:?}");
    // every tick recorded, and the HVC's frames on time across the hand-over
    let m = MdfReader::read(&out.join("record.mf4")).unwrap();
    let tick = signal(&m, "sensors.tick");
    assert_eq!(tick.len(), 8000);
    assert!(tick.iter().enumerate().all(|(i, t)| *t == i as f64));
    let held = signal(&m, "sensors.net_held_units_bits");
    let f = from as usize;
    // the old process's last frame and the new one's first
    for k in [f - 1, f] {
        assert_eq!(held[k + 1] as u32 & 2, 0, "hvc_ecu's frame of tick {k} was held");
    }
    // the old process left by itself, the new one ended with the run
    assert!(text(&end).contains("pid") && !text(&end).contains("killed"), "{}", text(&end));

    // a run that is over, and one in lockstep, take no swap
    let o = swap(&format!("hvc_ecu={}", ecms.display()));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("is not running"), "{}", text(&o));
    let lock = d.join("lock");
    let o = launch(&["run", "networks/udds.toml", "--duration", "0.2", "--out", lock.to_str().unwrap(), "-q"]);
    assert!(o.status.success());
    let o = launch(&["swap", lock.to_str().unwrap(), &format!("hvc_ecu={}", ecms.display())]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("in lockstep"), "{}", text(&o));
    assert!(common::leftovers(&prefix_of(&out)).is_empty());
}

#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn a_lost_driver_that_is_not_restarted_means_a_controlled_stop() {
    let _g = common::alone();
    let d = scratch(TAG, "stop");
    let net = network(&d, "[units.driver]\nfault = { kill_at_tick = 4000 }\n");
    let out = d.join("o");
    let o = launch(&["run", net.to_str().unwrap(), "--duration", "9", "--out", out.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&out);
    let lost = events(&s, "driver", "lost");
    assert_eq!(lost.len(), 1, "{:?}", s.realtime);
    assert!(events(&s, "driver", "rejoined").is_empty());
    let l = lost[0] as usize;
    assert!((4000..=4020).contains(&l), "{l}");
    assert_eq!(s.realtime.as_ref().unwrap().units["driver"].lost_ticks, 9000 - lost[0]);
    let m = MdfReader::read(&out.join("record.mf4")).unwrap();
    let (accel, brake) = (signal(&m, "driver.accel_pedal_frac"), signal(&m, "driver.brake_pedal_frac"));
    assert!(accel[l - 1] > 0.0, "the driver was holding 20 mph");
    assert!((l..9000).all(|k| accel[k] == 0.0 && brake[k] == 0.3));
    // the HVC brakes as for a driver: the car slows down steadily and comes to rest
    let v = signal(&m, "sensors.vehicle_speed_mps");
    assert!(v[l] > 8.0, "{}", v[l]);
    assert!(v[l + 1000] < v[l] - 2.0 && v[8999] < 0.1, "{} {} {}", v[l], v[l + 1000], v[8999]);
}
