//! The runner and the barrier on threads over `local::Service`: the same
//! network stepped sequentially and over the bus gives the same frames.

#![allow(clippy::unwrap_used)]

use std::time::Duration;

use bus::{
    Announce, BusFrames, Controller, DriverCmd, EngineCmd, HvcCmd, INTERFACE_HASH, Inputs, Mg1Cmd, Mg2Cmd, PlantSide,
    Sensors, TICK_S, UnitId, differing_frames,
};
use iceoryx2::prelude::local;

use crate::port::Outbox;
use crate::run::WaitStrategy;
use crate::service::{ANNOUNCE, config, node};
use crate::{ControllerEnd, NetError, NetSettings, Observer, PlantRun, Tick, run_controller, run_plant};

/// A controller whose output mixes `Sensors(k)` with the other frames of
/// `k - 1`, so any break of the tick contract changes the numbers.
macro_rules! probe {
    ($name:ident, $out:ident, $unit:expr, $salt:expr) => {
        #[derive(Debug, Default)]
        struct $name;
        impl Controller for $name {
            type Output = $out;
            const UNIT: UnitId = $unit;
            fn step(&mut self, i: &Inputs<'_>) -> $out {
                let mut o = $out { tick: i.sensors.tick, ..Default::default() };
                let mix = i.sensors.vehicle_speed_mps * $salt
                    + i.driver.accel_pedal_frac
                    + 0.5 * i.hvc.engine_power_req_w
                    + 0.25 * i.engine.throttle_frac
                    + 0.125 * i.mg1.q_current_ref_a
                    - 0.0625 * i.mg2.q_current_ref_a
                    + i.sensors.tick as f64 * TICK_S;
                set(&mut o, mix);
                o
            }
        }
    };
}

trait Probe {
    fn put(&mut self, v: f64);
}
impl Probe for DriverCmd {
    fn put(&mut self, v: f64) {
        self.accel_pedal_frac = (v * 0.001).sin();
    }
}
impl Probe for HvcCmd {
    fn put(&mut self, v: f64) {
        self.engine_power_req_w = (v * 0.002).cos();
    }
}
impl Probe for EngineCmd {
    fn put(&mut self, v: f64) {
        self.throttle_frac = (v * 0.003).sin();
    }
}
impl Probe for Mg1Cmd {
    fn put(&mut self, v: f64) {
        self.q_current_ref_a = (v * 0.004).cos();
    }
}
impl Probe for Mg2Cmd {
    fn put(&mut self, v: f64) {
        self.q_current_ref_a = (v * 0.005).sin();
    }
}
fn set<T: Probe>(o: &mut T, v: f64) {
    o.put(v)
}

probe!(PDriver, DriverCmd, UnitId::Driver, 1.0);
probe!(PHvc, HvcCmd, UnitId::HvcEcu, 2.0);
probe!(PEngine, EngineCmd, UnitId::EngineEcu, 3.0);
probe!(PMg1, Mg1Cmd, UnitId::Mg1Ecu, 4.0);
probe!(PMg2, Mg2Cmd, UnitId::Mg2Ecu, 5.0);

#[derive(Debug, Default)]
struct PPlant {
    s: Sensors,
}

impl PlantSide for PPlant {
    fn sensors(&self) -> Sensors {
        self.s
    }
    fn step(&mut self, f: &BusFrames) {
        self.s.tick += 1;
        self.s.vehicle_speed_mps += f.driver.accel_pedal_frac - 0.3 * f.hvc.engine_power_req_w
            + f.engine.throttle_frac
            + f.mg1.q_current_ref_a * f.mg2.q_current_ref_a;
    }
}

const TICKS: u64 = 3000;

fn sequential() -> Vec<BusFrames> {
    let mut p = PPlant::default();
    let (mut d, mut h, mut e, mut m1, mut m2) = (PDriver, PHvc, PEngine, PMg1, PMg2);
    let mut prev = BusFrames::default();
    let mut rows = Vec::new();
    for _ in 0..TICKS {
        let s = p.sensors();
        let i = prev.inputs(&s);
        let row = BusFrames {
            sensors: s,
            driver: d.step(&i),
            hvc: h.step(&i),
            engine: e.step(&i),
            mg1: m1.step(&i),
            mg2: m2.step(&i),
        };
        p.step(&row);
        rows.push(row);
        prev = row;
    }
    rows
}

fn settings(tag: &str, spin_us: u32) -> NetSettings {
    NetSettings {
        prefix: format!("hevtest_{}_{tag}_", std::process::id()),
        root: std::env::temp_dir().join("hev-bus-tests"),
        wait: WaitStrategy { spin_us, busy_poll: false },
        probe_ticks: 0,
        max_wall: None,
        realtime: false,
        lost_after_misses: 20,
        fault: Default::default(),
        wait_to_be_named: false,
        start_hold: Duration::ZERO,
        rows_hold: Duration::ZERO,
        stall_timeout: Duration::from_secs(10),
        announce_timeout: Duration::from_secs(10),
    }
}

fn spawn<C: Controller + Send + 'static>(
    mut c: C,
    net: NetSettings,
) -> std::thread::JoinHandle<Result<ControllerEnd, NetError>> {
    std::thread::spawn(move || {
        let a = Announce::new(C::UNIT, std::process::id(), "test", "test");
        run_controller::<local::Service, C>(&mut c, &net, &a)
    })
}

/// An observer that keeps every tick's frames and asks for every 7th tick's timing.
#[derive(Debug, Default)]
struct Rows {
    rows: Vec<BusFrames>,
    timed: u64,
}

impl Observer for Rows {
    fn wants_timing(&self, k: u64) -> bool {
        k.is_multiple_of(7)
    }

    fn tick(&mut self, t: &Tick<'_>) -> Result<(), NetError> {
        // (the monitor's snapshots ask for some ticks' timing too)
        assert!(t.timing.is_some() || !t.k.is_multiple_of(7), "tick {}: no timing though asked", t.k);
        if let Some(timing) = t.timing.filter(|_| t.k.is_multiple_of(7)) {
            // every frame came after the bus frame went out, the last when all were in
            let ins: Vec<u64> = timing.in_ns.values().copied().collect();
            assert!(ins.iter().all(|&at| at >= timing.bus_out_ns && at <= timing.all_in_ns), "tick {}", t.k);
            self.timed += 1;
        }
        self.rows.push(*t.row);
        Ok(())
    }
}

fn networked(net: &NetSettings) -> Vec<BusFrames> {
    let handles = vec![
        spawn(PDriver, net.clone()),
        spawn(PHvc, net.clone()),
        spawn(PEngine, net.clone()),
        spawn(PMg1, net.clone()),
        spawn(PMg2, net.clone()),
    ];
    let mut p = PPlant::default();
    let mut rows = Rows::default();
    let mut run = PlantRun::new(TICKS);
    run.observers.push(&mut rows);
    let result = run_plant::<local::Service, _>(&mut p, net, run, || {});
    let Rows { rows, timed } = rows;
    // the observer saw every tick, in order, and the timing of every tick it asked for
    assert!(rows.iter().enumerate().all(|(k, r)| r.sensors.tick == k as u64));
    assert_eq!(timed, TICKS.div_ceil(7));
    let heard = match result {
        Ok(h) => h.announcements,
        Err(e) => {
            let units: Vec<String> = handles.into_iter().map(|h| format!("{:?}", h.join())).collect();
            panic!("plant: {e}; controllers: {units:#?}");
        }
    };
    assert_eq!(heard.len(), 5);
    for h in handles {
        assert_eq!(h.join().unwrap().unwrap(), ControllerEnd { ticks: TICKS, probe: None });
    }
    rows
}

#[test]
fn lockstep_over_the_bus_equals_the_sequential_loop() {
    let want = sequential();
    for (tag, spin) in [("block", 0), ("spin", 50)] {
        let got = networked(&settings(tag, spin));
        assert_eq!(got.len(), want.len());
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g, w, "{tag}: tick {k} differs");
        }
    }
}

#[test]
fn a_unit_of_another_build_is_refused_before_tick_0() {
    let net = settings("refuse", 0);
    let mut bad = Announce::new(UnitId::Mg2Ecu, 4242, "/opt/other/mg2_ecu", "mg2_ecu 9.9");
    bad.interface_hash ^= 1;
    bad.frame_hashes[5] ^= 1;
    let n2 = net.clone();
    let liars = std::thread::spawn(move || {
        // announce by hand, as another build would, and keep at it
        let cfg = config(&n2.prefix, &n2.root).unwrap();
        let node = node::<local::Service>(&cfg, "liar").unwrap();
        let p = Outbox::create(&node, &ANNOUNCE).unwrap();
        for _ in 0..100 {
            let _ = p.send(bad);
            std::thread::sleep(Duration::from_millis(10));
        }
    });
    let mut p = PPlant::default();
    let err = run_plant::<local::Service, _>(&mut p, &net, PlantRun::new(10), || {}).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, NetError::Refused(_)), "{msg}");
    for want in [
        "mg2_ecu",
        "/opt/other/mg2_ecu",
        "4242",
        "mg2",
        &format!("{:016x}", INTERFACE_HASH),
        &format!("{:016x}", bad.interface_hash),
    ] {
        assert!(msg.contains(want), "{want:?} not in: {msg}");
    }
    assert_eq!(differing_frames(&bad), vec!["mg2"]);
    liars.join().unwrap();
}

#[test]
fn a_silent_unit_is_named_when_the_plant_gives_up() {
    let mut net = settings("silent", 0);
    net.announce_timeout = Duration::from_millis(300);
    let handles = vec![
        spawn(PDriver, net.clone()),
        spawn(PHvc, net.clone()),
        spawn(PEngine, net.clone()),
        spawn(PMg1, net.clone()),
    ];
    let mut p = PPlant::default();
    let err = run_plant::<local::Service, _>(&mut p, &net, PlantRun::new(10), || {}).unwrap_err();
    assert!(err.to_string().contains("mg2_ecu did not announce itself ready"), "{err}");
    drop(handles); // they give up on their own stall timeout; not waited for
}
