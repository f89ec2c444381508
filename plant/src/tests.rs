//! Plant invariants under scripted actuator commands.

use super::*;
use bus::{EngineCmd, HvcCmd, Mg1Cmd, Mg2Cmd};
use std::path::Path;

fn vehicle(name: &str) -> Vehicle {
    Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../vehicles/{name}.toml"))).unwrap()
}

#[derive(Default, Clone, Copy)]
struct Cmds {
    hvc: HvcCmd,
    engine: EngineCmd,
    mg1: Mg1Cmd,
    mg2: Mg2Cmd,
}

impl Cmds {
    fn step(&self, plant: &mut Plant) -> Sensors {
        *plant.step(&PlantInputs { hvc: &self.hvc, engine: &self.engine, mg1: &self.mg1, mg2: &self.mg2 })
    }
}

/// A crude open-loop manoeuvre exercising every mode: EV drive with both
/// motors, release, crank and fire the engine, hybrid with MG1 generating,
/// fuel cut, clutch engage at speed, regen, friction brakes to standstill.
fn manoeuvre(plant: &mut Plant, mut check: impl FnMut(u64, &Cmds, &Sensors)) {
    // gentle enough for the smaller (Prius) battery
    let i = 60.0;
    let mut c = Cmds::default();
    for k in 0..40_000u64 {
        let s = *plant.sensors();
        let t = k as f64 * 1e-3;
        c.hvc.clutch_engage_flag = 1;
        c.hvc.friction_brake_torque_req_nm = 0.0;
        c.engine.fuel_enable_flag = 0;
        c.engine.throttle_frac = 0.0;
        c.mg1.q_current_ref_a = 0.0;
        c.mg2.q_current_ref_a = 0.0;
        c.mg1.d_current_ref_a = 0.0;
        c.mg2.d_current_ref_a = 0.0;
        if t < 8.0 {
            // EV: both motors drive (negative torque drives forward)
            c.mg1.q_current_ref_a = -i;
            c.mg2.q_current_ref_a = -i;
        } else if t < 20.0 {
            // clutch released; MG1 spins the engine up with a crude speed loop, then it fires
            c.hvc.clutch_engage_flag = 0;
            c.mg2.q_current_ref_a = -0.8 * i;
            let target = 2000.0 * vehicle::RPM_TO_RADPS;
            let err = target - s.engine_speed_radps;
            c.mg1.q_current_ref_a = (err * 2.0).clamp(-200.0, 200.0);
            if s.engine_speed_radps > 600.0 * vehicle::RPM_TO_RADPS {
                c.engine.fuel_enable_flag = 1;
                c.engine.throttle_frac = 0.4;
            }
            c.mg2.d_current_ref_a = -20.0;
        } else if t < 26.0 {
            // fuel cut, clutch engages with the engine still turning
            c.hvc.clutch_engage_flag = if t > 21.0 { 1 } else { 0 };
            c.mg1.q_current_ref_a = 0.4 * i;
            c.mg2.q_current_ref_a = 0.7 * i; // regen
        } else {
            c.hvc.friction_brake_torque_req_nm = 2500.0;
        }
        let s1 = c.step(plant);
        check(k, &c, &s1);
    }
}

#[test]
fn eq15_holds_every_tick_with_the_clutch_released() {
    for name in ["seed-2013", "prius-2010"] {
        let v = vehicle(name);
        let r = v.ratios;
        let mut plant = Plant::new(&v, 0.6);
        let mut released_ticks = 0;
        manoeuvre(&mut plant, |_, c, s| {
            // Eq. 15 holds in every mode; with the clutch released it is the only constraint
            let eq15 = r.mg1_speed_radps(s.engine_speed_radps, s.mg2_speed_radps);
            assert!((s.mg1_speed_radps - eq15).abs() <= 1e-9 * (1.0 + eq15.abs()), "{name} tick {}", s.tick);
            if c.hvc.clutch_engage_flag == 0 {
                released_ticks += 1;
            }
        });
        assert!(released_ticks > 10_000);
    }
}

#[test]
fn clutch_engaged_engine_at_rest_and_ratios_hold() {
    let v = vehicle("seed-2013");
    let r = v.ratios;
    let mut plant = Plant::new(&v, 0.6);
    let mut engaged = 0;
    manoeuvre(&mut plant, |_, c, s| {
        if c.hvc.clutch_engage_flag == 1 {
            engaged += 1;
            assert_eq!(s.engine_speed_radps, 0.0, "tick {}", s.tick);
            assert_eq!(s.clutch_engaged_flag, 1);
            // ring = -rho1 * mg1 = -rho2 * mg2, wheel = ring / G_d
            assert!((s.ring_speed_radps + r.rho1 * s.mg1_speed_radps).abs() < 1e-9 * (1.0 + s.ring_speed_radps.abs()));
            assert!((s.ring_speed_radps + r.rho2 * s.mg2_speed_radps).abs() < 1e-9 * (1.0 + s.ring_speed_radps.abs()));
            assert!(
                (s.wheel_speed_radps - s.ring_speed_radps / r.final_drive).abs()
                    < 1e-9 * (1.0 + s.wheel_speed_radps.abs())
            );
        }
    });
    assert!(engaged > 20_000);
}

#[test]
fn battery_current_is_the_sum_of_the_inverter_currents_eq22() {
    let v = vehicle("seed-2013"); // no boost converter, no accessory load
    let mut plant = Plant::new(&v, 0.6);
    manoeuvre(&mut plant, |_, _, s| {
        let sum = s.mg1_dc_current_a + s.mg2_dc_current_a;
        assert!(
            (s.battery_current_a - sum).abs() < 1e-9 * (1.0 + sum.abs()),
            "tick {}: {} vs {}",
            s.tick,
            s.battery_current_a,
            sum
        );
    });
}

#[test]
fn energy_audit_closes_over_a_manoeuvre() {
    for name in ["seed-2013", "prius-2010"] {
        let v = vehicle(name);
        let mut plant = Plant::new(&v, 0.6);
        let mut fuel = 0.0;
        manoeuvre(&mut plant, |_, _, s| {
            fuel += s.engine_fuel_rate_gps;
            assert_eq!(
                s.fault_bits & bus::fault::BATTERY_POWER,
                0,
                "{name}: tick {} asks more than the battery can give",
                s.tick
            );
        });
        let a = plant.audit();
        assert!(fuel > 0.0 && a.fuel_chemical_j > 0.0, "{name}: the engine ran");
        assert!(a.clutch_loss_j > 0.0, "{name}: engaging at speed costs energy");
        assert!(a.friction_brake_j > 0.0);
        assert!(a.engine_loss_j() > 0.0 && a.mg1_loss_j() > 0.0 && a.mg2_loss_j() > 0.0 && a.battery_loss_j > 0.0);
        let scale = a.fuel_chemical_j + a.mg1_dc_energy_j.abs() + a.mg2_dc_energy_j.abs();
        assert!(
            a.closure_error_j().abs() < 2e-3 * scale,
            "{name}: closure {} J of {scale} J: {a:#?}",
            a.closure_error_j()
        );
        // the vehicle ends at rest
        assert_eq!(plant.sensors().vehicle_speed_mps, 0.0);
    }
}

#[test]
fn sensors_of_tick_0_show_the_accessories_drawing() {
    let v = vehicle("prius-2010");
    let plant = Plant::new(&v, 0.6);
    let s = plant.sensors();
    let aux = v.spec.electrical.aux_load_w;
    assert!(aux > 0.0);
    // the battery carries the accessories from the start (it read 0 A: 205 W missing)
    assert!((s.battery_current_a * s.battery_voltage_v - aux).abs() < 1e-6, "{} A", s.battery_current_a);
    assert!(s.battery_voltage_v < s.battery_ocv_v);
    // and the first tick at rest agrees with it
    let mut p = plant.clone();
    let s1 = Cmds::default().step(&mut p);
    assert!((s1.battery_current_a - s.battery_current_a).abs() < 1e-3);
}

#[test]
fn at_rest_without_commands_nothing_moves() {
    let v = vehicle("prius-2010");
    let mut plant = Plant::new(&v, 0.6);
    let c = Cmds::default();
    let mut s = *plant.sensors();
    for _ in 0..1000 {
        s = c.step(&mut plant);
    }
    assert_eq!(s.vehicle_speed_mps, 0.0);
    assert_eq!(s.engine_speed_radps, 0.0);
    assert_eq!(s.tick, 1000);
    // only the accessory load (and the boost converter) drew energy
    let a = plant.audit();
    assert!((a.aux_j - v.spec.electrical.aux_load_w).abs() < 1e-6);
    assert!(s.battery_soc_frac < 0.6);
}

#[test]
fn a_non_finite_command_is_flagged_and_ignored() {
    let v = vehicle("seed-2013");
    let mut plant = Plant::new(&v, 0.6);
    let mut c = Cmds::default();
    c.hvc.clutch_engage_flag = 1;
    c.mg2.q_current_ref_a = f64::NAN;
    let s = c.step(&mut plant);
    assert_ne!(s.fault_bits & bus::fault::BAD_COMMAND, 0);
    assert!(s.mg2_torque_nm.is_finite() && s.vehicle_speed_mps.is_finite());
}

#[test]
fn the_safe_state_zeroes_what_a_lost_unit_commands_and_brakes_from_the_pedal() {
    let v = vehicle("seed-2013");
    let plant = Plant::new(&v, 0.65);
    let mut live = bus::BusFrames::default();
    live.driver.accel_pedal_frac = 0.4;
    live.driver.brake_pedal_frac = 0.5;
    live.hvc.mg2_torque_req_nm = 80.0;
    live.hvc.friction_brake_torque_req_nm = 10.0;
    live.hvc.clutch_engage_flag = 0;
    live.engine.throttle_frac = 0.3;
    live.engine.fuel_enable_flag = 1;
    live.mg1.q_current_ref_a = 20.0;
    live.mg2.q_current_ref_a = 50.0;
    live.mg2.torque_cmd_nm = 80.0;
    let safe = |lost: [bool; 5]| {
        let mut r = live;
        plant.apply_safe_state(&mut r, &bus::PerUnit::new(lost));
        r
    };
    assert_eq!(safe([false; 5]), live);
    // a lost MG2 ECU: only its own frame
    let r = safe([false, false, false, false, true]);
    assert_eq!((r.mg2.q_current_ref_a, r.mg2.d_current_ref_a, r.mg2.torque_cmd_nm), (0.0, 0.0, 0.0));
    assert_eq!((r.mg1, r.engine, r.hvc, r.driver), (live.mg1, live.engine, live.hvc, live.driver));
    // a lost engine ECU: fuel cut, throttle closed
    let r = safe([false, false, true, false, false]);
    assert_eq!((r.engine.fuel_enable_flag, r.engine.throttle_frac), (0, 0.0));
    assert_eq!(r.mg2, live.mg2);
    // a lost HVC: every actuator safe, friction brakes from the pedal, the clutch as it is
    let r = safe([false, true, false, false, false]);
    assert_eq!((r.mg1.q_current_ref_a, r.mg2.q_current_ref_a, r.engine.fuel_enable_flag), (0.0, 0.0, 0));
    assert_eq!(r.hvc.friction_brake_torque_req_nm, 0.5 * v.spec.brakes.max_wheel_torque_nm);
    assert_eq!(r.hvc.clutch_engage_flag, 1, "a plant at rest has its clutch engaged");
    assert_eq!(r.driver, live.driver);
    // a lost driver: a controlled stop
    let r = safe([true, false, false, false, false]);
    assert_eq!((r.driver.accel_pedal_frac, r.driver.brake_pedal_frac), (0.0, CONTROLLED_STOP_BRAKE_FRAC));
    assert_eq!(r.hvc, live.hvc);
}

/// Only [`COMMAND_INPUTS`] move the plant: over the manoeuvre, a second
/// plant whose command frames carry noise in every other field (and the
/// same listed fields) gives the same sensors, bit for bit.
#[test]
fn only_the_listed_command_fields_move_the_plant() {
    use bus::Frame;
    fn noisy<F: Frame>(f: &F, seed: &mut u64) -> F {
        let mut v = [0.0; bus::MAX_FIELDS];
        f.write_values(&mut v);
        for (i, field) in F::FIELDS.iter().enumerate() {
            if !COMMAND_INPUTS.contains(&format!("{}.{}", F::NAME, field.name).as_str()) {
                *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                v[i] = ((*seed >> 40) % 1000) as f64 - 300.0;
            }
        }
        F::from_values(&v[..F::FIELDS.len()]).unwrap()
    }
    for name in ["seed-2013", "prius-2010"] {
        let v = vehicle(name);
        let mut other = Plant::new(&v, 0.65);
        let mut seed = 7;
        let mut checked = 0;
        manoeuvre(&mut Plant::new(&v, 0.65), |k, c, s| {
            let n = Cmds {
                hvc: noisy(&c.hvc, &mut seed),
                engine: noisy(&c.engine, &mut seed),
                mg1: noisy(&c.mg1, &mut seed),
                mg2: noisy(&c.mg2, &mut seed),
            };
            assert_eq!(&n.step(&mut other), s, "{name}: tick {k}");
            checked += 1;
        });
        assert!(checked > 30_000, "{name}: {checked} ticks");
    }
}

/// The friction clutch, told to engage with the engine turning at 50 rad/s
/// and nothing driving it: it slips, its capacity rising, the loss booked,
/// until the engine is at rest; it counts as engaged only once its pressure
/// has built up (the vehicle file's engagement time), and releasing frees
/// it at once.
#[test]
fn the_friction_clutch_slips_locks_and_counts_as_engaged_after_its_engagement_time() {
    let v = vehicle("prius-2010");
    let c = v.spec.clutch.clone().expect("prius-2010 has a friction clutch");
    let mut plant = Plant::new(&v, 0.6);
    // release, spin the engine up with MG1 (speed mode) to about 50 rad/s
    let mut cmd = Cmds::default();
    cmd.hvc.clutch_engage_flag = 0;
    let mut k = 0u64;
    while plant.sensors().engine_speed_radps < 50.0 {
        cmd.mg1.q_current_ref_a = 40.0;
        cmd.step(&mut plant);
        k += 1;
        assert!(k < 5000, "the engine did not spin up: {:?}", plant.sensors());
    }
    assert_eq!(plant.sensors().clutch_engaged_flag, 0);
    let before = plant.audit().clutch_loss_j;
    cmd.mg1.q_current_ref_a = 0.0;
    cmd.hvc.clutch_engage_flag = 1;
    let (mut stopped_at, mut engaged_at) = (None, None);
    for k in 1..=1000u64 {
        let s = cmd.step(&mut plant);
        assert!(s.clutch_torque_nm <= c.capacity_nm + 1e-9);
        if stopped_at.is_none() && s.engine_speed_radps == 0.0 {
            stopped_at = Some(k);
        }
        if engaged_at.is_none() && s.clutch_engaged_flag == 1 {
            engaged_at = Some(k);
        }
    }
    let (stopped, engaged) = (stopped_at.unwrap(), engaged_at.unwrap());
    assert!(stopped > 3 && stopped < engaged, "at rest after {stopped} ticks, engaged after {engaged}");
    let want = (c.engagement_time_s * 1000.0) as u64;
    assert!(engaged.abs_diff(want) <= 2, "engaged after {engaged} ticks, the vehicle file says {want}");
    // the slip's loss: at least the engine's kinetic energy at 50 rad/s less what MG1's free spin took
    assert!(plant.audit().clutch_loss_j - before > 0.5 * 0.5 * v.spec.engine.inertia_kgm2 * 50.0 * 50.0);
    cmd.hvc.clutch_engage_flag = 0;
    assert_eq!(cmd.step(&mut plant).clutch_engaged_flag, 0, "released, it frees carrier 1 at once");
}
