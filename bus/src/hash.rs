//! The interface hash: a 64-bit FNV-1a over every frame's name, type name,
//! size, alignment and, for each field, its name, type and offset. Two builds
//! whose frames differ in any of these never agree on it. Computed at compile
//! time.

use crate::{DriverCmd, EngineCmd, FieldInfo, Frame, HvcCmd, Mg1Cmd, Mg2Cmd, Sensors};

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

const fn mix_bytes(mut h: u64, bytes: &[u8]) -> u64 {
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u64;
        h = h.wrapping_mul(FNV_PRIME);
        i += 1;
    }
    // a separator, so ("ab", "c") and ("a", "bc") differ
    h ^= 0xff;
    h.wrapping_mul(FNV_PRIME)
}

const fn mix_u64(h: u64, v: u64) -> u64 {
    mix_bytes(h, &v.to_le_bytes())
}

const fn mix_frame(mut h: u64, name: &str, type_name: &str, size: usize, align: usize, fields: &[FieldInfo]) -> u64 {
    h = mix_bytes(h, name.as_bytes());
    h = mix_bytes(h, type_name.as_bytes());
    h = mix_u64(h, size as u64);
    h = mix_u64(h, align as u64);
    h = mix_u64(h, fields.len() as u64);
    let mut i = 0;
    while i < fields.len() {
        h = mix_bytes(h, fields[i].name.as_bytes());
        h = mix_bytes(h, fields[i].ty.name().as_bytes());
        h = mix_u64(h, fields[i].offset as u64);
        i += 1;
    }
    h
}

/// The hash of one frame's layout: its name, type name, size, alignment
/// and fields.
pub const fn layout_hash(name: &str, type_name: &str, size: usize, align: usize, fields: &[FieldInfo]) -> u64 {
    mix_frame(FNV_OFFSET, name, type_name, size, align, fields)
}

macro_rules! mix {
    ($h:expr, $t:ty) => {
        mix_frame(
            $h,
            <$t as Frame>::NAME,
            <$t as Frame>::TYPE_NAME,
            ::core::mem::size_of::<$t>(),
            ::core::mem::align_of::<$t>(),
            <$t as Frame>::FIELDS,
        )
    };
}

const fn compute() -> u64 {
    let mut h = FNV_OFFSET;
    h = mix!(h, Sensors);
    h = mix!(h, DriverCmd);
    h = mix!(h, HvcCmd);
    h = mix!(h, EngineCmd);
    h = mix!(h, Mg1Cmd);
    h = mix!(h, Mg2Cmd);
    h
}

/// The interface hash of this build's frames.
pub const INTERFACE_HASH: u64 = compute();

/// The hash of one frame's layout alone.
pub const fn frame_hash<F: Frame>() -> u64 {
    mix!(FNV_OFFSET, F)
}

/// Per-frame hashes, in the order sensors, driver, hvc, engine, mg1, mg2.
pub const FRAME_HASHES: [u64; 6] = [
    frame_hash::<Sensors>(),
    frame_hash::<DriverCmd>(),
    frame_hash::<HvcCmd>(),
    frame_hash::<EngineCmd>(),
    frame_hash::<Mg1Cmd>(),
    frame_hash::<Mg2Cmd>(),
];

/// The frame names in [`FRAME_HASHES`] order.
pub const FRAME_NAMES: [&str; 6] = ["sensors", "driver", "hvc", "engine", "mg1", "mg2"];
