//! The network's contract: the frames that cross process boundaries (the
//! "DBC" of this network), the unit of every signal, the interface hash, and
//! the tick contract.
//!
//! Only this crate defines what crosses a process boundary. Every frame is
//! `#[repr(C)]`, fixed-size, `Copy`, carries the `tick` it belongs to as its
//! first field, and has a unit in every field name (see [`unit_of`]).
//!
//! # The tick contract (lockstep)
//!
//! - The plant publishes [`Sensors`]`(k)`: the plant state at `t = k * TICK_S`.
//! - Every controller, for tick `k`, reads `Sensors(k)` and the frames the
//!   other controllers published for tick `k - 1` (one tick of network delay),
//!   computes, and publishes its own frame tagged `k`. That view is [`Inputs`].
//! - The plant waits for every controller's frame of tick `k`, applies the
//!   actuator commands over `[k, k+1)` and publishes `Sensors(k + 1)`.
//!
//! Before tick 0 the "previous" frames are the all-zero defaults (tick 0,
//! every command zero).

mod announce;
mod audit;
mod frames;
mod hash;
pub mod lockstep;
mod units;

pub use announce::{Announce, Roster, check_announcement, differing_frames, frames_that_differ, truncate_utf8};
pub use audit::EnergyAudit;
pub use frames::*;
pub use hash::{FRAME_HASHES, FRAME_NAMES, INTERFACE_HASH, frame_hash, interface_description};
pub use lockstep::ALL_LIVE;
pub use units::unit_of;

/// The fixed step of the network: 1 ms.
pub const TICK_S: f64 = 0.001;
/// Ticks per second.
pub const TICKS_PER_S: u64 = 1000;

/// Storage types a frame field can have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    F64,
    U64,
    U32,
}

/// Little-endian encoding of a field's value, for records.
pub trait FieldKind: Copy {
    const KIND: FieldType;
    fn put_le(self, out: &mut Vec<u8>);
    fn get_le(bytes: &[u8]) -> Self;
}

macro_rules! field_kind {
    ($t:ty, $kind:expr, $n:literal) => {
        impl FieldKind for $t {
            const KIND: FieldType = $kind;
            #[inline]
            fn put_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            #[inline]
            fn get_le(b: &[u8]) -> Self {
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                <$t>::from_le_bytes(a)
            }
        }
    };
}

field_kind!(f64, FieldType::F64, 8);
field_kind!(u64, FieldType::U64, 8);
field_kind!(u32, FieldType::U32, 4);

impl FieldType {
    pub const fn name(self) -> &'static str {
        match self {
            FieldType::F64 => "f64",
            FieldType::U64 => "u64",
            FieldType::U32 => "u32",
        }
    }

    pub const fn size(self) -> usize {
        match self {
            FieldType::F64 | FieldType::U64 => 8,
            FieldType::U32 => 4,
        }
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
    /// The unit, from the field name's suffix. Every field has one (a test
    /// of this crate checks it).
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
    /// Writes every field as `f64`, in [`Frame::FIELDS`] order, to
    /// `out[..FIELDS.len()]`.
    fn write_values(&self, out: &mut [f64]);
    /// The value of field `index` as `f64`.
    fn value(&self, index: usize) -> f64;
    /// Appends every field, little-endian, in declaration order (the frame's
    /// bytes in a record: `#[repr(C)]` without padding, so offsets match).
    fn write_le_bytes(&self, out: &mut Vec<u8>);
    /// Reads a frame back from [`Frame::write_le_bytes`]'s bytes; `None` if
    /// there are too few.
    fn read_le_bytes(bytes: &[u8]) -> Option<Self>;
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
        match self {
            UnitId::Plant => "plant",
            UnitId::Driver => "driver",
            UnitId::HvcEcu => "hvc_ecu",
            UnitId::EngineEcu => "engine_ecu",
            UnitId::Mg1Ecu => "mg1_ecu",
            UnitId::Mg2Ecu => "mg2_ecu",
        }
    }

    pub fn from_name(name: &str) -> Option<UnitId> {
        UnitId::ALL.into_iter().find(|u| u.name() == name)
    }

    /// Position in [`UnitId::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// What a controller sees for tick `k`: `Sensors(k)` and every controller
/// frame of tick `k - 1`.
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
    /// The inputs of tick `k` when `self` holds the controller frames of
    /// tick `k - 1` and `sensors` is `Sensors(k)`.
    pub fn inputs<'a>(&'a self, sensors: &'a Sensors) -> Inputs<'a> {
        Inputs { sensors, driver: &self.driver, hvc: &self.hvc, engine: &self.engine, mg1: &self.mg1, mg2: &self.mg2 }
    }
}

/// A controller of the network: a plain struct stepped once per tick. It never
/// names the transport; the transport's runner (or an in-process loop, or a
/// replay) feeds it.
pub trait Controller {
    type Output: Frame;
    const UNIT: UnitId;
    /// Computes this unit's frame for tick `inputs.sensors.tick`.
    fn step(&mut self, inputs: &Inputs<'_>) -> Self::Output;
}

/// The plant's side of a run, as the transport's barrier steps it.
pub trait PlantSide {
    /// `Sensors(k)` for the current tick.
    fn sensors(&self) -> Sensors;
    /// Applies the controllers' frames of tick `k` and advances to `k + 1`.
    fn step(&mut self, frames: &BusFrames);
    /// Makes the bus frame of the current tick `k` in `row`, which holds the
    /// controller frames of `k - 1`: by default it sets `Sensors(k)`. A
    /// replay puts the recorded frames there instead.
    fn bus_frame(&mut self, row: &mut BusFrames) {
        row.sensors = self.sensors();
    }
    /// Real time: puts the frames of the lost units (frame order) in their
    /// safe state, in place, before they are recorded and applied. By
    /// default nothing changes (their last frames are held).
    fn safe_state(&self, _row: &mut BusFrames, _lost: [bool; 5]) {}
}
