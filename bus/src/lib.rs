//! The network's contract, with no transport: the frames that cross process boundaries (the network's "DBC":
//! `#[repr(C)]`, `Copy`, the `tick` first, a unit in every field name, see [`unit_of`]), the interface hash, the units'
//! announcement, the [`Controller`] and [`PlantSide`] traits, and the tick contract's decisions ([`lockstep`]).
//!
//! The tick contract: the plant publishes [`Sensors`]`(k)`, the plant state at `t = k * TICK_S`; every controller, for
//! tick `k`, reads `Sensors(k)` and the others' frames of `k - 1` (its [`Inputs`]; before tick 0 the all-zero defaults)
//! and publishes its frame of `k`; the plant applies the frames of `k` over `[k, k+1)` and publishes `Sensors(k + 1)`.

mod announce;
pub mod calibration;
mod frames;
mod hash;
pub mod lockstep;
mod params;
mod per_unit;
mod spread;
mod units;

pub use announce::{Announce, check_announcement, differing_frames, frames_that_differ, put_str};
pub use calibration::{CalEvent, CalibrationError, check_calibration};
pub use frames::*;
pub use hash::{FRAME_HASHES, FRAME_NAMES, INTERFACE_HASH, frame_hash, layout_hash};
pub use lockstep::ALL_LIVE;
pub use params::{ParamSpec, in_range, name_hash, param_index, range_text};
pub use per_unit::PerUnit;
pub use spread::Spread;
pub use units::unit_of;

/// The fixed step of the network: 1 ms.
pub const TICK_S: f64 = 0.001;
/// Ticks per second.
pub const TICKS_PER_S: u64 = 1000;

/// The most fields a frame has (a buffer of this many values holds any frame).
pub const MAX_FIELDS: usize = 64;

/// Storage types a frame field can have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    F64,
    U64,
    U32,
}

/// The storage type of a field's Rust type.
pub trait FieldKind: Copy {
    const KIND: FieldType;
}

macro_rules! field_kind {
    ($($t:ty => $k:ident),*) => { $(impl FieldKind for $t { const KIND: FieldType = FieldType::$k; })* };
}
field_kind!(f64 => F64, u64 => U64, u32 => U32);

impl FieldType {
    pub const fn name(self) -> &'static str {
        ["f64", "u64", "u32"][self as usize]
    }

    /// Bytes.
    pub const fn size(self) -> usize {
        [8, 8, 4][self as usize]
    }
}

/// Layout of one field of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldInfo {
    pub name: &'static str,
    pub ty: FieldType,
    pub offset: usize,
}

impl FieldInfo {
    /// The unit, from the field name's suffix (every field has one: a test checks).
    pub fn unit(&self) -> &'static str {
        unit_of(self.name).unwrap_or("?")
    }
}

/// A frame: a fixed-layout record that crosses a process boundary.
pub trait Frame:
    Copy + Default + std::fmt::Debug + iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend + 'static
{
    /// Short name, used as the signal prefix in records (`sensors`, `hvc`, ...).
    const NAME: &'static str;
    /// The type name shared memory services see (`bus::Sensors`).
    const TYPE_NAME: &'static str;
    /// Every field, in declaration order.
    const FIELDS: &'static [FieldInfo];
    /// The tick this frame belongs to.
    fn tick(&self) -> u64;
    /// Writes every field as `f64`, in [`Frame::FIELDS`] order, to `out[..FIELDS.len()]`.
    fn write_values(&self, out: &mut [f64]);
    /// Writes every field little-endian at its offset in `out[..SIZE]` (the
    /// `#[repr(C)]` layout; padding is left as it is).
    fn write_le(&self, out: &mut [u8]);
    /// A frame from its values as [`Frame::write_values`] gives them (integers are exact in `f64`); `None` if there are
    /// too few.
    fn from_values(values: &[f64]) -> Option<Self>;
    /// Size in bytes.
    const SIZE: usize = std::mem::size_of::<Self>();
}

/// The six units of the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum UnitId {
    Plant,
    Driver,
    HvcEcu,
    EngineEcu,
    Mg1Ecu,
    Mg2Ecu,
}

impl UnitId {
    pub const ALL: [UnitId; 6] =
        [UnitId::Plant, UnitId::Driver, UnitId::HvcEcu, UnitId::EngineEcu, UnitId::Mg1Ecu, UnitId::Mg2Ecu];
    /// The controllers, in frame order (the order of per-controller arrays and bits).
    pub const CONTROLLERS: [UnitId; 5] =
        [UnitId::Driver, UnitId::HvcEcu, UnitId::EngineEcu, UnitId::Mg1Ecu, UnitId::Mg2Ecu];

    /// The unit's name, as in network files and binary names.
    pub const fn name(self) -> &'static str {
        ["plant", "driver", "hvc_ecu", "engine_ecu", "mg1_ecu", "mg2_ecu"][self as usize]
    }

    pub fn from_name(name: &str) -> Option<UnitId> {
        UnitId::ALL.into_iter().find(|u| u.name() == name)
    }

    /// Position in [`UnitId::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// What a controller sees for tick `k`: `Sensors(k)` and every controller frame of tick `k - 1`.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    pub sensors: &'a Sensors,
    pub driver: &'a DriverCmd,
    pub hvc: &'a HvcCmd,
    pub engine: &'a EngineCmd,
    pub mg1: &'a Mg1Cmd,
    pub mg2: &'a Mg2Cmd,
}

impl BusFrames {
    /// The inputs of tick `k` when `self` holds the controller frames of tick `k - 1` and `sensors` is `Sensors(k)`.
    pub fn inputs<'a>(&'a self, sensors: &'a Sensors) -> Inputs<'a> {
        Inputs { sensors, driver: &self.driver, hvc: &self.hvc, engine: &self.engine, mg1: &self.mg1, mg2: &self.mg2 }
    }
}

/// A controller of the network: a plain struct stepped once per tick, fed by the transport's runner, an in-process loop
/// or a replay alike.
pub trait Controller {
    type Output: Frame;
    const UNIT: UnitId;
    /// Computes this unit's frame for tick `inputs.sensors.tick`.
    fn step(&mut self, inputs: &Inputs<'_>) -> Self::Output;
    /// The parameters that can be calibrated while a run goes, in a fixed
    /// order (a calibration event's index); none by default.
    fn params(&self) -> &'static [ParamSpec] {
        &[]
    }
    /// The value of `params()[index]` now.
    fn param(&self, _index: usize) -> Option<f64> {
        None
    }
    /// Sets `params()[index]` from the next step on (the caller has checked
    /// the range with [`check_calibration`]); an error if the unit cannot.
    fn calibrate(&mut self, index: usize, _value: f64) -> Result<(), CalibrationError> {
        Err(CalibrationError::NotSettable { unit: Self::UNIT.name(), index })
    }
}

/// The plant's side of a run, as the transport's barrier steps it.
pub trait PlantSide {
    /// `Sensors(k)` for the current tick.
    fn sensors(&self) -> Sensors;
    /// Applies the controllers' frames of tick `k` and advances to `k + 1`.
    fn step(&mut self, frames: &BusFrames);
    /// Makes the bus frame of tick `k` in `row` (which holds the controller frames of `k - 1`): `Sensors(k)`; a replay
    /// puts recorded frames there.
    fn bus_frame(&mut self, row: &mut BusFrames) {
        row.sensors = self.sensors();
    }
    /// Real time: puts the lost units' frames in their safe state before they are recorded and applied
    /// (default: held as they are).
    fn safe_state(&self, _row: &mut BusFrames, _lost: &PerUnit<bool>) {}
}
