//! The frames. Field order is chosen so `#[repr(C)]` adds no padding (a test
//! checks it): `tick`, then the `f64` signals, then `u32` fields in pairs.

// iceoryx2's `ZeroCopySend` derive emits an `unsafe impl`: the frames are
// `#[repr(C)]` plain data, which is what the trait requires.
#![allow(unsafe_code)]

use crate::{FieldInfo, FieldKind, Frame};
use iceoryx2::prelude::ZeroCopySend;

macro_rules! frame {
    (
        $(#[$meta:meta])*
        $name:ident, $short:literal, $type_name:literal {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
        #[type_name($type_name)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl Frame for $name {
            const NAME: &'static str = $short;
            const TYPE_NAME: &'static str = $type_name;
            const FIELDS: &'static [FieldInfo] = &[
                $( FieldInfo {
                    name: stringify!($field),
                    ty: <$ty as FieldKind>::KIND,
                    offset: ::core::mem::offset_of!($name, $field),
                }, )*
            ];

            #[inline]
            fn tick(&self) -> u64 {
                self.tick
            }

            #[inline]
            fn write_values(&self, out: &mut [f64]) {
                let mut _i = 0usize;
                $(
                    out[_i] = self.$field as f64;
                    _i += 1;
                )*
            }

            fn value(&self, index: usize) -> f64 {
                let mut _i = 0usize;
                $(
                    if index == _i {
                        return self.$field as f64;
                    }
                    _i += 1;
                )*
                f64::NAN
            }

            #[inline]
            fn write_le_bytes(&self, out: &mut Vec<u8>) {
                $( FieldKind::put_le(self.$field, out); )*
            }

            fn read_le_bytes(bytes: &[u8]) -> Option<Self> {
                if bytes.len() < <Self as Frame>::SIZE {
                    return None;
                }
                Some($name {
                    $( $field: <$ty as FieldKind>::get_le(&bytes[::core::mem::offset_of!($name, $field)..]), )*
                })
            }
        }
    };
}

frame! {
    /// The plant's sensor frame: the plant state at `t = tick * 1 ms`.
    Sensors, "sensors", "bus::Sensors" {
        tick: u64,
        vehicle_speed_mps: f64,
        vehicle_accel_mps2: f64,
        distance_m: f64,
        wheel_speed_radps: f64,
        ring_speed_radps: f64,
        engine_speed_radps: f64,
        /// Brake torque at the crankshaft (negative when motoring).
        engine_torque_nm: f64,
        engine_fuel_rate_gps: f64,
        mg1_speed_radps: f64,
        /// Mean electromagnetic torque over the last tick.
        mg1_torque_nm: f64,
        mg1_phase_a_current_a: f64,
        mg1_phase_b_current_a: f64,
        mg1_phase_c_current_a: f64,
        /// Electrical rotor angle, wrapped to [0, 2π).
        mg1_rotor_angle_rad: f64,
        /// Current drawn by MG1's inverter from the DC bus (negative: generating).
        mg1_dc_current_a: f64,
        mg2_speed_radps: f64,
        mg2_torque_nm: f64,
        mg2_phase_a_current_a: f64,
        mg2_phase_b_current_a: f64,
        mg2_phase_c_current_a: f64,
        mg2_rotor_angle_rad: f64,
        mg2_dc_current_a: f64,
        battery_soc_frac: f64,
        battery_voltage_v: f64,
        /// Positive: discharging.
        battery_current_a: f64,
        battery_ocv_v: f64,
        /// What the battery may deliver now (BMS limit, from current and SOC limits).
        battery_discharge_limit_w: f64,
        /// What the battery may absorb now (positive number).
        battery_charge_limit_w: f64,
        battery_temperature_degc: f64,
        dc_bus_voltage_v: f64,
        /// Friction brake torque applied at the wheels (positive number).
        friction_brake_torque_nm: f64,
        clutch_engaged_flag: u32,
        /// See [`fault`].
        fault_bits: u32,
        /// Real time: bit i (frame order: driver, hvc_ecu, engine_ecu,
        /// mg1_ecu, mg2_ecu) when unit i's frame of the previous tick missed
        /// its deadline, so the plant held its last frame (or, lost, its
        /// safe state). Always 0 in lockstep.
        net_held_units_bits: u32,
        /// Real time: bit i when unit i is lost (the plant applied its safe
        /// state to the previous tick). Always 0 in lockstep.
        net_lost_units_bits: u32,
    }
}

frame! {
    /// The driver's pedals, and the reference it follows.
    DriverCmd, "driver", "bus::DriverCmd" {
        tick: u64,
        accel_pedal_frac: f64,
        brake_pedal_frac: f64,
        ref_speed_mps: f64,
        ref_accel_mps2: f64,
        speed_error_mps: f64,
    }
}

frame! {
    /// The hybrid vehicle controller's decisions and set-points.
    HvcCmd, "hvc", "bus::HvcCmd" {
        tick: u64,
        /// Driver's wheel torque request (negative: braking).
        wheel_torque_req_nm: f64,
        engine_power_req_w: f64,
        engine_torque_req_nm: f64,
        engine_speed_target_radps: f64,
        mg1_torque_req_nm: f64,
        mg2_torque_req_nm: f64,
        /// Friction brake torque at the wheels (positive number).
        friction_brake_torque_req_nm: f64,
        /// Regenerative share of the braking request at the wheels (positive number).
        regen_wheel_torque_nm: f64,
        /// How long the driver has been braking.
        braking_time_s: f64,
        /// [`VehicleMode`].
        vehicle_mode_enum: u32,
        /// [`EngineMode`].
        engine_mode_enum: u32,
        clutch_engage_flag: u32,
        /// 1: MG1 holds the engine speed target (speed control); 0: torque control.
        mg1_speed_mode_flag: u32,
        /// [`HvcState`].
        hvc_state_enum: u32,
        /// Engine start reason of the last start, see [`start_reason`].
        start_reason_enum: u32,
    }
}

frame! {
    /// The engine ECU's actuator commands.
    EngineCmd, "engine", "bus::EngineCmd" {
        tick: u64,
        /// 0: closed-throttle torque, 1: full-load torque at the current speed.
        throttle_frac: f64,
        /// The brake torque the ECU aims for.
        torque_target_nm: f64,
        fuel_enable_flag: u32,
        /// [`EngineState`].
        engine_state_enum: u32,
    }
}

frame! {
    /// The MG1 controller's current references to the inverter.
    Mg1Cmd, "mg1", "bus::Mg1Cmd" {
        tick: u64,
        d_current_ref_a: f64,
        q_current_ref_a: f64,
        torque_cmd_nm: f64,
        /// d/q currents from the sampled phase currents (Eq. 26).
        d_current_meas_a: f64,
        q_current_meas_a: f64,
        /// Torque estimated from the measured currents (Eq. 25).
        torque_est_nm: f64,
        speed_target_radps: f64,
        /// The torque limit in force (speed, power and current limits, derating).
        torque_limit_nm: f64,
        /// [`MgControlMode`].
        control_mode_enum: u32,
        derate_flag: u32,
    }
}

#[cfg(not(feature = "alt-interface"))]
frame! {
    /// The MG2 controller's current references to the inverter.
    Mg2Cmd, "mg2", "bus::Mg2Cmd" {
        tick: u64,
        d_current_ref_a: f64,
        q_current_ref_a: f64,
        torque_cmd_nm: f64,
        d_current_meas_a: f64,
        q_current_meas_a: f64,
        torque_est_nm: f64,
        speed_target_radps: f64,
        torque_limit_nm: f64,
        control_mode_enum: u32,
        derate_flag: u32,
    }
}

// the same frame with two more fields: another interface (tests only)
#[cfg(feature = "alt-interface")]
frame! {
    /// The MG2 controller's current references to the inverter.
    Mg2Cmd, "mg2", "bus::Mg2Cmd" {
        tick: u64,
        d_current_ref_a: f64,
        q_current_ref_a: f64,
        torque_cmd_nm: f64,
        d_current_meas_a: f64,
        q_current_meas_a: f64,
        torque_est_nm: f64,
        speed_target_radps: f64,
        torque_limit_nm: f64,
        control_mode_enum: u32,
        derate_flag: u32,
        /// Only in the `alt-interface` test build.
        alt_test_flag: u32,
        alt_reserved_flag: u32,
    }
}

/// One frame of each kind. As a record row: every frame of tick `k`. As
/// the plant's per-tick sample on the `bus` service: `Sensors(k)` and the
/// controllers' frames of `k - 1`, exactly a controller's [`Inputs`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("bus::BusFrames")]
pub struct BusFrames {
    pub sensors: Sensors,
    pub driver: DriverCmd,
    pub hvc: HvcCmd,
    pub engine: EngineCmd,
    pub mg1: Mg1Cmd,
    pub mg2: Mg2Cmd,
}

/// A unit's announcement before tick 0: who it is, which build, and the
/// layout of the frames it was built with. Not a per-tick frame and not part
/// of the interface hash, so that a unit of another build can still say so;
/// its own layout is versioned in its type name.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("bus::Announce.v2")]
pub struct Announce {
    /// The unit's [`crate::INTERFACE_HASH`].
    pub interface_hash: u64,
    /// [`crate::FRAME_HASHES`]: one per frame, to tell which one differs.
    pub frame_hashes: [u64; 6],
    pub pid: u32,
    /// [`crate::UnitId`] as its index in [`crate::UnitId::ALL`].
    pub unit: u32,
    pub binary_len: u32,
    pub build_len: u32,
    /// [`Announce::HELLO`] on start; [`Announce::READY`] once every port of
    /// the unit exists (the plant starts tick 0 only when all are ready).
    pub state: u32,
    pub reserved: u32,
    /// The executable's path, UTF-8, truncated to 256 bytes.
    pub binary: [u8; 256],
    /// A free-form build label (crate name and version).
    pub build: [u8; 64],
}

impl Announce {
    pub const HELLO: u32 = 0;
    pub const READY: u32 = 1;

    pub fn new(unit: crate::UnitId, pid: u32, binary: &str, build: &str) -> Announce {
        let mut a = Announce {
            interface_hash: crate::INTERFACE_HASH,
            frame_hashes: crate::FRAME_HASHES,
            pid,
            unit: unit.index() as u32,
            binary_len: 0,
            build_len: 0,
            state: Announce::HELLO,
            reserved: 0,
            binary: [0; 256],
            build: [0; 64],
        };
        let b = truncate_utf8(binary, 256);
        a.binary[..b.len()].copy_from_slice(b.as_bytes());
        a.binary_len = b.len() as u32;
        let b = truncate_utf8(build, 64);
        a.build[..b.len()].copy_from_slice(b.as_bytes());
        a.build_len = b.len() as u32;
        a
    }

    pub fn binary(&self) -> String {
        String::from_utf8_lossy(&self.binary[..(self.binary_len as usize).min(256)]).into_owned()
    }

    pub fn build(&self) -> String {
        String::from_utf8_lossy(&self.build[..(self.build_len as usize).min(64)]).into_owned()
    }

    pub fn unit_id(&self) -> Option<crate::UnitId> {
        crate::UnitId::ALL.get(self.unit as usize).copied()
    }
}

fn truncate_utf8(s: &str, max: usize) -> &str {
    let mut end = s.len().min(max);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// The plant's progress, published now and then for whoever watches (the
/// launcher's progress bar). Not part of the lockstep.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("bus::Progress.v1")]
pub struct Progress {
    /// Ticks simulated so far.
    pub tick: u64,
    pub ticks_total: u64,
}

/// The launcher tells a real-time plant that a unit's process has ended
/// (liveness from outside: the plant declares it lost at once, without
/// waiting for its misses). Not part of the lockstep.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("bus::UnitDown.v1")]
pub struct UnitDown {
    /// The unit's number ([`crate::UnitId::index`]).
    pub unit: u32,
    pub pid: u32,
    /// Its exit status, or -1 when a signal ended it.
    pub exit_code: i32,
    /// The signal that ended it, or 0.
    pub signal: i32,
}

/// Which process speaks for each unit, published by the launcher (history
/// 1, so a process that starts late reads the latest). Per unit
/// ([`crate::UnitId::index`]): `pid` from tick `since_tick` on, `prev_pid`
/// before it; a pid of 0 names nobody (whoever runs as the unit speaks). A
/// real-time controller publishes its frame of tick k only when the roster
/// names it for k; one named before and no longer has been replaced and
/// leaves. So a unit changes hands at a tick boundary both sides agree on.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("bus::Roster.v1")]
pub struct Roster {
    pub since_tick: [u64; 6],
    pub pid: [u32; 6],
    pub prev_pid: [u32; 6],
}

impl Roster {
    /// Who speaks for unit `i` on tick `k` (0: nobody named).
    pub fn named(&self, i: usize, k: u64) -> u32 {
        match (self.since_tick.get(i), self.pid.get(i), self.prev_pid.get(i)) {
            (Some(&since), Some(&pid), Some(&prev)) => {
                if k >= since {
                    pid
                } else {
                    prev
                }
            }
            _ => 0,
        }
    }
}

/// `launch swap`'s request to the launcher of a running real-time session:
/// run `binary` as `unit` instead.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("bus::SwapRequest.v1")]
pub struct SwapRequest {
    pub request_id: u64,
    pub unit: u32,
    pub binary_len: u32,
    /// The binary's absolute path, UTF-8.
    pub binary: [u8; 1024],
}

impl SwapRequest {
    /// `None` when the path does not fit.
    pub fn new(request_id: u64, unit: crate::UnitId, binary: &str) -> Option<SwapRequest> {
        if binary.len() > 1024 {
            return None;
        }
        let mut r =
            SwapRequest { request_id, unit: unit.index() as u32, binary_len: binary.len() as u32, binary: [0; 1024] };
        r.binary[..binary.len()].copy_from_slice(binary.as_bytes());
        Some(r)
    }

    pub fn binary(&self) -> String {
        String::from_utf8_lossy(&self.binary[..(self.binary_len as usize).min(1024)]).into_owned()
    }

    pub fn unit_id(&self) -> Option<crate::UnitId> {
        crate::UnitId::ALL.get(self.unit as usize).copied()
    }
}

/// The launcher's answers to a [`SwapRequest`]: progress lines, then one
/// that is final.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("bus::SwapReply.v1")]
pub struct SwapReply {
    pub request_id: u64,
    /// [`SwapReply::PROGRESS`], [`SwapReply::DONE`] or [`SwapReply::FAILED`].
    pub status: u32,
    pub message_len: u32,
    pub message: [u8; 512],
}

impl SwapReply {
    pub const PROGRESS: u32 = 0;
    pub const DONE: u32 = 1;
    pub const FAILED: u32 = 2;

    pub fn new(request_id: u64, status: u32, message: &str) -> SwapReply {
        let m = truncate_utf8(message, 512);
        let mut r = SwapReply { request_id, status, message_len: m.len() as u32, message: [0; 512] };
        r.message[..m.len()].copy_from_slice(m.as_bytes());
        r
    }

    pub fn message(&self) -> String {
        String::from_utf8_lossy(&self.message[..(self.message_len as usize).min(512)]).into_owned()
    }
}

/// Vehicle mode, as in the report (Fig. 5.9): EV = 0, hybrid = 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u32)]
pub enum VehicleMode {
    #[default]
    Ev = 0,
    Hybrid = 1,
}

/// Engine (ICE) mode, as in the report (Fig. 5.7): off = 0, idle = 1, power = 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u32)]
pub enum EngineMode {
    #[default]
    Off = 0,
    Idle = 1,
    Power = 2,
}

/// The engine ECU's own view of the engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u32)]
pub enum EngineState {
    #[default]
    Stopped = 0,
    /// Being spun up by MG1, not yet fuelled.
    Cranking = 1,
    /// Fuelled and firing.
    Running = 2,
    /// Fuel cut while still turning.
    FuelCut = 3,
}

/// How an MG controller closes its loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u32)]
pub enum MgControlMode {
    #[default]
    Torque = 0,
    Speed = 1,
}

/// The leaf states of the HVC statechart (Fig. 4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u32)]
pub enum HvcState {
    /// EV, engine off, clutch engaged: MG1 and MG2 drive 1:1.
    #[default]
    EvEngineOff = 0,
    /// EV, clutch released, MG1 cranks the engine; MG2 drives.
    EngineStarting = 1,
    /// EV, engine idling (ICE mode 1); MG2 drives or regenerates alone.
    EngineIdle = 2,
    /// Hybrid, engine in power mode (ICE mode 2).
    Hybrid = 3,
    /// EV, fuel cut, MG1 pulls the engine to rest before the clutch engages.
    EngineStopping = 4,
}

impl HvcState {
    pub fn from_u32(v: u32) -> Option<HvcState> {
        [
            HvcState::EvEngineOff,
            HvcState::EngineStarting,
            HvcState::EngineIdle,
            HvcState::Hybrid,
            HvcState::EngineStopping,
        ]
        .into_iter()
        .find(|s| *s as u32 == v)
    }

    pub const fn name(self) -> &'static str {
        match self {
            HvcState::EvEngineOff => "ev_engine_off",
            HvcState::EngineStarting => "engine_starting",
            HvcState::EngineIdle => "engine_idle",
            HvcState::Hybrid => "hybrid",
            HvcState::EngineStopping => "engine_stopping",
        }
    }
}

/// Why the HVC started the engine.
pub mod start_reason {
    pub const NONE: u32 = 0;
    /// Torque request > 0 and SOC below the low limit (Fig. 4.2).
    pub const SOC_LOW: u32 = 1;
    /// SOC below the emergency limit.
    pub const SOC_EMERGENCY: u32 = 2;
    /// Power demand beyond what EV mode may deliver (only where the vehicle
    /// file enables it).
    pub const POWER_DEMAND: u32 = 3;
    /// An energy management strategy (ECMS) found running the engine cheaper.
    pub const ECMS: u32 = 4;
}

/// Fault bits of [`Sensors::fault_bits`]. The plant flags, clamps and carries on.
pub mod fault {
    /// Battery current beyond its limit.
    pub const BATTERY_CURRENT: u32 = 1 << 0;
    /// SOC outside the battery's hard limits.
    pub const BATTERY_SOC: u32 = 1 << 1;
    /// The DC bus power asked for exceeds what the battery can deliver at all.
    pub const BATTERY_POWER: u32 = 1 << 2;
    /// An inverter hit its voltage limit (current not regulated).
    pub const MG1_VOLTAGE: u32 = 1 << 3;
    pub const MG2_VOLTAGE: u32 = 1 << 4;
    /// A motor above its maximum speed.
    pub const MG1_OVERSPEED: u32 = 1 << 5;
    pub const MG2_OVERSPEED: u32 = 1 << 6;
    /// Engine above its maximum speed.
    pub const ENGINE_OVERSPEED: u32 = 1 << 7;
    /// A command arrived that was not a finite number; it was replaced by 0.
    pub const BAD_COMMAND: u32 = 1 << 8;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_layout<F: Frame>() {
        let sum: usize = F::FIELDS.iter().map(|f| f.ty.size()).sum();
        assert_eq!(sum, std::mem::size_of::<F>(), "{} has padding", F::NAME);
        assert_eq!(F::FIELDS[0].name, "tick", "{} must start with its tick", F::NAME);
        for f in F::FIELDS {
            assert!(crate::unit_of(f.name).is_some(), "{}.{} has no unit suffix", F::NAME, f.name);
        }
        let mut v = vec![0.0; F::FIELDS.len()];
        F::default().write_values(&mut v);
        assert!(v.iter().all(|x| *x == 0.0));
    }

    #[test]
    fn frames_have_no_padding_a_tick_and_units() {
        check_layout::<Sensors>();
        check_layout::<DriverCmd>();
        check_layout::<HvcCmd>();
        check_layout::<EngineCmd>();
        check_layout::<Mg1Cmd>();
        check_layout::<Mg2Cmd>();
    }

    #[test]
    fn values_follow_field_order() {
        let f = EngineCmd {
            tick: 7,
            throttle_frac: 0.5,
            torque_target_nm: 12.0,
            fuel_enable_flag: 1,
            engine_state_enum: 2,
        };
        let mut v = vec![0.0; EngineCmd::FIELDS.len()];
        f.write_values(&mut v);
        assert_eq!(v, vec![7.0, 0.5, 12.0, 1.0, 2.0]);
        for (i, want) in v.iter().enumerate() {
            assert_eq!(f.value(i), *want);
        }
        assert!(f.value(99).is_nan());
    }

    #[test]
    fn frames_round_trip_through_their_bytes() {
        let mut s =
            Sensors { tick: 42, vehicle_speed_mps: 1.5, clutch_engaged_flag: 1, fault_bits: 7, ..Sensors::default() };
        s.mg2_torque_nm = -12.25;
        let mut b = Vec::new();
        s.write_le_bytes(&mut b);
        assert_eq!(b.len(), Sensors::SIZE);
        assert_eq!(Sensors::read_le_bytes(&b), Some(s));
        assert_eq!(Sensors::read_le_bytes(&b[1..]), None);
        // the byte offsets are the struct's
        let f = Sensors::FIELDS.iter().find(|f| f.name == "mg2_torque_nm").unwrap();
        assert_eq!(&b[f.offset..f.offset + 8], &(-12.25f64).to_le_bytes());
    }

    #[test]
    fn announce_carries_its_strings() {
        let a = Announce::new(crate::UnitId::Mg2Ecu, 77, "/x/mg2_ecu", "mg2_ecu 0.1.0");
        assert_eq!(a.binary(), "/x/mg2_ecu");
        assert_eq!(a.build(), "mg2_ecu 0.1.0");
        assert_eq!(a.unit_id(), Some(crate::UnitId::Mg2Ecu));
        let long = "é".repeat(200);
        assert!(Announce::new(crate::UnitId::Plant, 1, &long, "").binary().len() <= 256);
    }

    #[test]
    fn hvc_state_round_trips() {
        for s in [
            HvcState::EvEngineOff,
            HvcState::EngineStarting,
            HvcState::EngineIdle,
            HvcState::Hybrid,
            HvcState::EngineStopping,
        ] {
            assert_eq!(HvcState::from_u32(s as u32), Some(s));
        }
        assert_eq!(HvcState::from_u32(42), None);
    }
}
