//! The frames. Field order is chosen so `#[repr(C)]` adds no padding (a test checks it): `tick`, then the `f64`
//! signals, then `u32` fields in pairs.

// `ZeroCopySend` is an `unsafe` trait: the frames are `#[repr(C)]` plain
// data with no pointers, which is what it requires.
#![allow(unsafe_code)]

use crate::{FieldInfo, FieldKind, Frame};

/// Marks a `#[repr(C)]` plain-data type as sendable through shared memory under `$type_name` (what iceoryx2's derive
/// does, without its macro crate).
macro_rules! zero_copy {
    ($name:ident, $type_name:literal) => {
        // SAFETY: `$name` is `#[repr(C)]`, `Copy`, and holds only numbers and
        // arrays of numbers: no pointers, handles or references.
        unsafe impl iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend for $name {
            unsafe fn type_name() -> &'static str {
                $type_name
            }
        }
    };
}
pub(crate) use zero_copy;

macro_rules! frame {
    (
        $(#[$meta:meta])*
        $name:ident, $short:literal, $type_name:literal {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }
        zero_copy!($name, $type_name);
        const _: () = assert!(<$name as Frame>::FIELDS.len() <= crate::MAX_FIELDS);

        impl Frame for $name {
            const NAME: &'static str = $short;
            const TYPE_NAME: &'static str = $type_name;
            const FIELDS: &'static [FieldInfo] = &[$(FieldInfo {
                name: stringify!($field), ty: <$ty as FieldKind>::KIND, offset: ::core::mem::offset_of!($name, $field),
            },)*];
            #[inline]
            fn tick(&self) -> u64 { self.tick }
            #[inline]
            fn write_values(&self, out: &mut [f64]) {
                out[..Self::FIELDS.len()].copy_from_slice(&[$(self.$field as f64),*]);
            }
            #[inline]
            fn write_le(&self, out: &mut [u8]) {
                let out = &mut out[..<Self as Frame>::SIZE];
                $({
                    const AT: usize = ::core::mem::offset_of!($name, $field);
                    let b = self.$field.to_le_bytes();
                    out[AT..AT + b.len()].copy_from_slice(&b);
                })*
            }
            fn from_values(values: &[f64]) -> Option<Self> {
                let mut v = values.iter();
                Some($name { $( $field: *v.next()? as $ty, )* })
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
        /// The engine's block, oil and coolant temperature (warm without a thermal model).
        engine_coolant_temperature_degc: f64,
        dc_bus_voltage_v: f64,
        /// Friction brake torque applied at the wheels (positive number).
        friction_brake_torque_nm: f64,
        /// The carrier-1 clutch's torque (positive against the engine's forward turning).
        clutch_torque_nm: f64,
        /// The clutch holds carrier 1 (a friction clutch: locked, at full pressure).
        clutch_engaged_flag: u32,
        /// See [`fault`].
        fault_bits: u32,
        /// Real time: bit i (frame order) when unit i's frame of the previous tick missed its deadline and was held (or
        /// its safe state applied).
        net_held_units_bits: u32,
        /// Real time: bit i when unit i is lost (its safe state applied to the previous tick).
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

/// An MG controller's frame: its current references to the inverter; the same fields for MG1 and MG2 (`$extra`: fields
/// of a test build only).
macro_rules! mg_frame {
    ($(#[$meta:meta])* $name:ident, $short:literal, $type_name:literal $(, $extra:ident)*) => {
        frame! {
            $(#[$meta])*
            $name, $short, $type_name {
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
                $($extra: u32,)*
            }
        }
    };
}

mg_frame!(
    /// The MG1 controller's current references to the inverter.
    Mg1Cmd, "mg1", "bus::Mg1Cmd"
);
#[cfg(not(feature = "alt-interface"))]
mg_frame!(
    /// The MG2 controller's current references to the inverter.
    Mg2Cmd, "mg2", "bus::Mg2Cmd"
);
// two more fields: another interface (the `alt-interface` test build only)
#[cfg(feature = "alt-interface")]
mg_frame!(
    /// The MG2 controller's current references to the inverter.
    Mg2Cmd, "mg2", "bus::Mg2Cmd", alt_test_flag, alt_reserved_flag
);

/// One frame of each kind. As a record row: every frame of tick `k`. As the plant's per-tick sample on the `bus`
/// service: `Sensors(k)` and the controllers' frames of `k - 1`, exactly a controller's [`Inputs`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BusFrames {
    pub sensors: Sensors,
    pub driver: DriverCmd,
    pub hvc: HvcCmd,
    pub engine: EngineCmd,
    pub mg1: Mg1Cmd,
    pub mg2: Mg2Cmd,
}
zero_copy!(BusFrames, "bus::BusFrames");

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

/// Why the HVC started the engine.
pub mod start_reason {
    pub const NONE: u32 = 0;
    /// Torque request > 0 and SOC below the low limit (Fig. 4.2).
    pub const SOC_LOW: u32 = 1;
    /// SOC below the emergency limit.
    pub const SOC_EMERGENCY: u32 = 2;
    /// Power demand beyond what EV mode may deliver (only where the vehicle file enables it).
    pub const POWER_DEMAND: u32 = 3;
    /// An energy management strategy (ECMS) found running the engine cheaper.
    pub const ECMS: u32 = 4;
    /// Too fast for EV: MG1, turning with the ring, would pass its speed limit.
    pub const EV_SPEED: u32 = 5;
    /// The engine is cold: it runs until warm (where the vehicle file asks for it).
    pub const WARM_UP: u32 = 6;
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

/// The frames, in [`BusFrames`] order: each one's record prefix and fields. A controller's own frame is at its
/// [`crate::UnitId::index`].
pub const FRAMES: [(&str, &[FieldInfo]); 6] = [
    (Sensors::NAME, Sensors::FIELDS),
    (DriverCmd::NAME, DriverCmd::FIELDS),
    (HvcCmd::NAME, HvcCmd::FIELDS),
    (EngineCmd::NAME, EngineCmd::FIELDS),
    (Mg1Cmd::NAME, Mg1Cmd::FIELDS),
    (Mg2Cmd::NAME, Mg2Cmd::FIELDS),
];

/// A field of one of [`FRAMES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldRef {
    pub frame: usize,
    pub field: usize,
}

impl FieldRef {
    pub fn info(&self) -> &'static FieldInfo {
        &FRAMES[self.frame].1[self.field]
    }

    /// `frame.field`, the record's channel name.
    pub fn name(&self) -> String {
        format!("{}.{}", FRAMES[self.frame].0, self.info().name)
    }
}

/// `frame.field` → the field, if there is one.
pub fn field_by_name(s: &str) -> Option<FieldRef> {
    let (frame, field) = s.split_once('.')?;
    let f = FRAMES.iter().position(|(n, _)| *n == frame)?;
    let i = FRAMES[f].1.iter().position(|x| x.name == field)?;
    Some(FieldRef { frame: f, field: i })
}

impl crate::Inputs<'_> {
    /// Writes frame `frame`'s values (of [`FRAMES`] order) as [`Frame::write_values`] does.
    #[inline]
    pub fn write_frame_values(&self, frame: usize, out: &mut [f64]) {
        match frame {
            0 => self.sensors.write_values(out),
            1 => self.driver.write_values(out),
            2 => self.hvc.write_values(out),
            3 => self.engine.write_values(out),
            4 => self.mg1.write_values(out),
            _ => self.mg2.write_values(out),
        }
    }
}

/// The named values of an `_enum` field (by its field name), for the tools that show them (the DBC's value tables);
/// `None` for a field without.
pub fn value_table(field: &str) -> Option<&'static [(u32, &'static str)]> {
    Some(match field {
        "vehicle_mode_enum" => &[(VehicleMode::Ev as u32, "ev"), (VehicleMode::Hybrid as u32, "hybrid")],
        "engine_mode_enum" => {
            &[(EngineMode::Off as u32, "off"), (EngineMode::Idle as u32, "idle"), (EngineMode::Power as u32, "power")]
        }
        "engine_state_enum" => &[
            (EngineState::Stopped as u32, "stopped"),
            (EngineState::Cranking as u32, "cranking"),
            (EngineState::Running as u32, "running"),
            (EngineState::FuelCut as u32, "fuel_cut"),
        ],
        "control_mode_enum" => &[(MgControlMode::Torque as u32, "torque"), (MgControlMode::Speed as u32, "speed")],
        "hvc_state_enum" => &[
            (HvcState::EvEngineOff as u32, "ev_engine_off"),
            (HvcState::EngineStarting as u32, "engine_starting"),
            (HvcState::EngineIdle as u32, "engine_idle"),
            (HvcState::Hybrid as u32, "hybrid"),
            (HvcState::EngineStopping as u32, "engine_stopping"),
        ],
        "start_reason_enum" => &[
            (start_reason::NONE, "none"),
            (start_reason::SOC_LOW, "soc_low"),
            (start_reason::SOC_EMERGENCY, "soc_emergency"),
            (start_reason::POWER_DEMAND, "power_demand"),
            (start_reason::ECMS, "ecms"),
            (start_reason::EV_SPEED, "ev_speed"),
            (start_reason::WARM_UP, "warm_up"),
        ],
        _ => return None,
    })
}

/// Where each frame starts in [`BusFrames::write_le`]'s bytes ([`FRAMES`] order).
pub const FRAME_LE_OFFSETS: [usize; 6] = {
    let sizes = [Sensors::SIZE, DriverCmd::SIZE, HvcCmd::SIZE, EngineCmd::SIZE, Mg1Cmd::SIZE, Mg2Cmd::SIZE];
    let mut at = [0; 6];
    let mut i = 1;
    while i < 6 {
        at[i] = at[i - 1] + sizes[i - 1];
        i += 1;
    }
    at
};

impl BusFrames {
    /// Bytes of [`BusFrames::write_le`].
    pub const LE_SIZE: usize = FRAME_LE_OFFSETS[5] + Mg2Cmd::SIZE;

    /// The six frames back to back in [`FRAMES`] order, each its
    /// `#[repr(C)]` layout little-endian ([`Frame::write_le`]), into
    /// `out[..LE_SIZE]`: a record row after its time, XCP's frame memory.
    pub fn write_le(&self, out: &mut [u8]) {
        let at = |f: usize, size: usize| FRAME_LE_OFFSETS[f]..FRAME_LE_OFFSETS[f] + size;
        self.sensors.write_le(&mut out[at(0, Sensors::SIZE)]);
        self.driver.write_le(&mut out[at(1, DriverCmd::SIZE)]);
        self.hvc.write_le(&mut out[at(2, HvcCmd::SIZE)]);
        self.engine.write_le(&mut out[at(3, EngineCmd::SIZE)]);
        self.mg1.write_le(&mut out[at(4, Mg1Cmd::SIZE)]);
        self.mg2.write_le(&mut out[at(5, Mg2Cmd::SIZE)]);
    }

    /// Sets the fields of controller frame `frame` ([`FRAMES`] order: 1 driver to 5 mg2) whose bit is set in
    /// `mask` (bit i: field i; never the tick, field 0) to `values[i]` (an integer field to the value cast, as
    /// [`Frame::from_values`] does). `false` for the sensors or no such frame: nothing set.
    pub fn set_fields(&mut self, frame: usize, mask: u64, values: &[f64]) -> bool {
        fn one<F: Frame>(f: &mut F, mask: u64, values: &[f64]) {
            let mut v = [0.0; crate::MAX_FIELDS];
            f.write_values(&mut v);
            for (i, x) in v.iter_mut().enumerate().take(F::FIELDS.len()).skip(1) {
                if mask >> i & 1 == 1
                    && let Some(new) = values.get(i)
                {
                    *x = *new;
                }
            }
            if let Some(n) = F::from_values(&v[..F::FIELDS.len()]) {
                *f = n;
            }
        }
        match frame {
            1 => one(&mut self.driver, mask, values),
            2 => one(&mut self.hvc, mask, values),
            3 => one(&mut self.engine, mask, values),
            4 => one(&mut self.mg1, mask, values),
            5 => one(&mut self.mg2, mask, values),
            _ => return false,
        }
        true
    }
}
