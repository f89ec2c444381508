//! The tick contract's decisions, one tick at a time, without a transport:
//! the frame checks, the roll call before tick 0, the real-time account of
//! misses, losses and rejoins, and who speaks for a unit.

#![allow(clippy::unwrap_used)]

use bus::lockstep::*;
use bus::{Announce, BusFrames, INTERFACE_HASH, PerUnit, UnitId};

const MG2: UnitId = UnitId::Mg2Ecu;

fn bus_frame(k: u64) -> BusFrames {
    let mut f = BusFrames::default();
    f.sensors.tick = k;
    let prev = k.saturating_sub(1);
    (f.driver.tick, f.hvc.tick, f.engine.tick, f.mg1.tick, f.mg2.tick) = (prev, prev, prev, prev, prev);
    f
}

#[test]
fn a_controller_takes_exactly_the_bus_frame_of_its_tick() {
    assert!(check_bus_frame(&bus_frame(7), 7, 1, false).is_ok());
    // lockstep: one frame, of this tick, with the others' of the tick before
    assert!(matches!(check_bus_frame(&bus_frame(8), 7, 1, false), Err(Breach::Protocol(_))));
    assert!(check_bus_frame(&bus_frame(7), 7, 2, false).is_err());
    let mut stale = bus_frame(7);
    stale.mg1.tick = 5;
    assert!(check_bus_frame(&stale, 7, 1, false).unwrap_err().to_string().contains("controller ticks"));
    // real time: the newest, of this tick or later
    assert!(check_bus_frame(&bus_frame(9), 7, 3, true).is_ok());
    assert!(check_bus_frame(&bus_frame(6), 7, 1, true).is_err());
}

#[test]
fn the_plant_takes_each_frame_of_the_tick_once() {
    assert_eq!(accept_frame("mg2", 5, 5, false, false), Ok(true));
    assert!(accept_frame("mg2", 5, 5, true, false).unwrap_err().to_string().contains("`mg2` frame of tick 5"));
    assert!(accept_frame("mg2", 4, 5, false, false).is_err());
    assert!(accept_frame("mg2", 6, 5, false, true).is_err());
    // real time: a frame that missed its deadline is dropped on arrival
    assert_eq!(accept_frame("mg2", 4, 5, false, true), Ok(false));
}

#[test]
fn a_tick_is_complete_with_every_frame_not_waived() {
    let none = &NONE_IN;
    assert!(complete(&ALL_IN, none, none, false));
    assert!(!complete(&MG2_OUT, none, none, false));
    let mg2_waived = &MG2_LOST;
    assert!(complete(&MG2_OUT, mg2_waived, none, false));
    // a lost unit that may rejoin is waited for until the deadline
    assert!(!complete(&MG2_OUT, mg2_waived, mg2_waived, false));
    assert!(complete(&MG2_OUT, mg2_waived, mg2_waived, true));
}

fn ready(unit: UnitId, pid: u32) -> Announce {
    let mut a = Announce::new(unit, pid, &format!("/bin/{}", unit.name()), "test 1");
    a.state = Announce::READY;
    a
}

#[test]
fn the_roll_call_waits_for_every_live_unit_ready_and_refuses_the_wrong_ones() {
    let mut roll = RollCall::new(ALL_LIVE);
    assert_eq!(roll.missing().len(), 5);
    for (i, u) in UnitId::CONTROLLERS.into_iter().enumerate() {
        roll.hear(&Announce::new(u, 100 + i as u32, "x", "x")).unwrap();
    }
    assert_eq!(roll.missing().len(), 5, "announced, not ready");
    for (i, u) in UnitId::CONTROLLERS.into_iter().enumerate().skip(1) {
        roll.hear(&ready(u, 100 + i as u32)).unwrap();
    }
    assert_eq!(roll.missing(), vec!["driver"]);
    roll.hear(&ready(UnitId::Driver, 100)).unwrap();
    assert!(roll.missing().is_empty());
    assert_eq!(roll.announcements().len(), 5);
    // another build, a second plant, a second process for a unit, a unit this run does not have live
    let mut other = ready(UnitId::Mg2Ecu, 104);
    other.interface_hash ^= 1;
    let why = roll.hear(&other).unwrap_err().to_string();
    assert!(why.contains(&format!("{INTERFACE_HASH:016x}")) && why.contains("mg2_ecu"), "{why}");
    assert!(roll.hear(&ready(UnitId::Plant, 9)).unwrap_err().to_string().contains("second plant"));
    assert!(roll.hear(&ready(UnitId::HvcEcu, 999)).unwrap_err().to_string().contains("two processes claim hvc_ecu"));
    let mut only_hvc = RollCall::new(PerUnit::new([false, true, false, false, false]));
    assert!(only_hvc.hear(&ready(UnitId::Mg1Ecu, 5)).unwrap_err().to_string().contains("expects only hvc_ecu"));
    assert_eq!(only_hvc.missing(), vec!["hvc_ecu"]);
}

fn liveness(lost_after: u64) -> Liveness {
    let heard: Vec<Announce> = UnitId::CONTROLLERS.iter().enumerate().map(|(i, u)| ready(*u, 10 + i as u32)).collect();
    Liveness::new(ALL_LIVE, lost_after, heard)
}

const ALL_IN: PerUnit<bool> = PerUnit::new([true; 5]);
const MG2_OUT: PerUnit<bool> = PerUnit::new([true, true, true, true, false]);
const NONE_IN: PerUnit<bool> = PerUnit::new([false; 5]);
const AT_7: PerUnit<u32> = PerUnit::new([7; 5]);
const AT_0: PerUnit<u32> = PerUnit::new([0; 5]);
const MG2_LOST: PerUnit<bool> = PerUnit::new([false, false, false, false, true]);

#[test]
fn a_unit_missing_its_own_deadlines_is_lost_and_rejoins_when_its_frames_are_back() {
    let mut l = liveness(3);
    let e = l.end_tick(0, &ALL_IN, &AT_7, true);
    assert_eq!((e.held_bits, e.lost), (0, NONE_IN));
    for k in 1..3 {
        let e = l.end_tick(k, &MG2_OUT, &AT_7, true);
        assert_eq!((e.held_bits, e.lost), (1 << 4, NONE_IN), "tick {k}");
    }
    let e = l.end_tick(3, &MG2_OUT, &AT_7, true);
    assert_eq!(e.lost, MG2_LOST);
    assert_eq!(l.waived(), MG2_LOST);
    assert_eq!(l.rejoinable(), MG2_LOST);
    l.end_tick(4, &MG2_OUT, &AT_7, true);
    let e = l.end_tick(5, &ALL_IN, &AT_7, true);
    assert_eq!((e.held_bits, e.lost), (0, NONE_IN));
    let s = &l.stats;
    assert_eq!(
        (s.misses[MG2], s.longest_miss_run[MG2], s.lost_ticks[MG2], s.ticks_with_a_miss, s.ticks),
        (3, 3, 2, 3, 6)
    );
    let kinds: Vec<(u64, NetEventKind)> = s.events.iter().map(|e| (e.tick, e.kind)).collect();
    assert_eq!(kinds, vec![(3, NetEventKind::Lost), (5, NetEventKind::Rejoined)]);
    assert!(s.events[0].to_string().starts_with("mg2_ecu lost at tick 3: 3 consecutive"), "{}", s.events[0]);
    assert_eq!(s.response_ns[MG2].len(), 2, "answered on ticks 0 and 5");
    assert_eq!((s.response_ns[MG2].max(), s.response_ns[MG2].quantile(0.5)), (7, 7));
}

#[test]
fn a_machine_stall_or_a_late_plant_is_nobodys_loss() {
    let mut l = liveness(2);
    for k in 0..10 {
        // most units miss together
        let e = l.end_tick(k, &PerUnit::new([true, false, false, true, false]), &AT_0, true);
        assert!(!e.lost.any(), "tick {k}");
    }
    for k in 10..20 {
        // only mg2 misses, but the plant itself was late
        assert!(!l.end_tick(k, &MG2_OUT, &AT_0, false).lost[MG2]);
    }
    assert_eq!(l.stats.misses[MG2], 20);
    assert!(l.stats.events.is_empty());
    // no unit answers at all: silent ticks, for the stall timeout
    assert_eq!(l.end_tick(20, &NONE_IN, &AT_0, true).silent_ticks, 1);
    assert_eq!(l.end_tick(21, &NONE_IN, &AT_0, true).silent_ticks, 2);
    assert_eq!(l.end_tick(22, &ALL_IN, &AT_0, true).silent_ticks, 0);
}

#[test]
fn the_launchers_notice_loses_a_unit_at_once_but_only_its_current_process() {
    let mut l = liveness(20);
    l.down(UnitId::Mg1Ecu.index() as u32, 999, "exited with status 1", 4);
    assert!(l.stats.events.is_empty(), "not mg1's process");
    l.down(UnitId::Mg1Ecu.index() as u32, 13, "was killed by signal 9", 4);
    assert!(l.waived()[UnitId::Mg1Ecu]);
    assert!(l.stats.events[0].to_string().contains("its process (pid 13) was killed by signal 9"));
    l.down(UnitId::Mg1Ecu.index() as u32, 13, "again", 5);
    l.down(UnitId::Plant.index() as u32, 1, "the plant is not a controller", 5);
    l.down(77, 1, "no such unit", 5);
    assert_eq!(l.stats.events.len(), 1);
    // a restarted process announces itself, then its notice counts
    l.announced(&ready(UnitId::Mg1Ecu, 20), 30);
    assert_eq!(l.stats.events[1].kind, NetEventKind::Announced);
    l.end_tick(31, &ALL_IN, &AT_0, true);
    l.down(UnitId::Mg1Ecu.index() as u32, 13, "the old one again", 40);
    l.down(UnitId::Mg1Ecu.index() as u32, 20, "exited with status 1", 40);
    let kinds: Vec<NetEventKind> = l.stats.events.iter().map(|e| e.kind).collect();
    assert_eq!(kinds, [NetEventKind::Lost, NetEventKind::Announced, NetEventKind::Rejoined, NetEventKind::Lost]);
}

#[test]
fn announcements_and_hand_overs_during_a_run_are_events_once() {
    let mut l = liveness(20);
    l.announced(&ready(UnitId::HvcEcu, 11), 5);
    assert!(l.stats.events.is_empty(), "the process of the roll call");
    let mut other = ready(UnitId::HvcEcu, 50);
    other.interface_hash ^= 1;
    l.announced(&other, 6);
    l.announced(&other, 7);
    assert_eq!(l.stats.events.len(), 1);
    assert_eq!(l.stats.events[0].kind, NetEventKind::Refused);
    let hvc = UnitId::HvcEcu;
    l.hand_over(hvc, 11, 51, 300, 299);
    assert_eq!(l.stats.events.len(), 1, "not before its tick");
    l.hand_over(hvc, 11, 51, 300, 300);
    l.hand_over(hvc, 11, 51, 300, 301);
    assert_eq!(l.stats.events.len(), 2);
    assert_eq!((l.stats.events[1].tick, l.stats.events[1].kind), (300, NetEventKind::HandedOver));
    let (_, later) = l.finish();
    assert_eq!(later.len(), 1);
}

/// The spread of a run's durations: quantiles within 0.4 % of the exact
/// ones, the maximum and the latest exact, the same memory for any length.
#[test]
fn a_spread_gives_quantiles_within_its_precision() {
    let mut s = bus::Spread::default();
    assert_eq!((s.quantile(0.5), s.max(), s.last()), (0, 0, None));
    for v in 1..=100_000u64 {
        s.record(v * 37);
    }
    for q in [0.5, 0.9, 0.99, 0.999] {
        let exact = (q * 100_000.0) as u64 * 37;
        let got = s.quantile(q);
        assert!(got >= exact && (got - exact) as f64 <= 0.004 * exact as f64, "q {q}: {got} vs {exact}");
    }
    assert_eq!((s.quantile(1.0), s.max(), s.last(), s.len()), (3_700_000, 3_700_000, Some(3_700_000), 100_000));
    s.record(0);
    s.record(u64::MAX);
    assert_eq!((s.max(), s.quantile(1.0)), (u64::MAX, u64::MAX));
}

/// Two spreads merged are the spread of all their values.
#[test]
fn merged_spreads_are_the_spread_of_both() {
    let (mut a, mut b, mut all) = (bus::Spread::default(), bus::Spread::default(), bus::Spread::default());
    for v in 0..5_000u64 {
        let x = v * v % 100_003;
        if v % 3 == 0 {
            a.record(x)
        } else {
            b.record(x)
        }
        all.record(x);
    }
    let mut m = bus::Spread::default();
    m.merge(&a);
    m.merge(&b);
    assert_eq!((m.len(), m.max()), (all.len(), all.max()));
    assert!(m.buckets().eq(all.buckets()));
}
