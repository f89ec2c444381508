//! The interface hash: a 64-bit FNV-1a over every frame's name, type name, size, alignment and, for each field, its
//! name, type and offset. Two builds whose frames differ in any of these never agree on it. Computed at compile time.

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

/// The hash of one frame's layout: its name, type name, size, alignment and fields.
pub const fn layout_hash(name: &str, type_name: &str, size: usize, align: usize, fields: &[FieldInfo]) -> u64 {
    mix_frame(FNV_OFFSET, name, type_name, size, align, fields)
}

/// A frame's layout, as the hash sees it.
type Layout = (&'static str, &'static str, usize, usize, &'static [FieldInfo]);

const fn layout<F: Frame>() -> Layout {
    (F::NAME, F::TYPE_NAME, ::core::mem::size_of::<F>(), ::core::mem::align_of::<F>(), F::FIELDS)
}

/// The frames, in the order sensors, driver, hvc, engine, mg1, mg2.
const LAYOUTS: [Layout; 6] = [
    layout::<Sensors>(),
    layout::<DriverCmd>(),
    layout::<HvcCmd>(),
    layout::<EngineCmd>(),
    layout::<Mg1Cmd>(),
    layout::<Mg2Cmd>(),
];

/// The interface hash of this build's frames: their layouts, one after another.
pub const INTERFACE_HASH: u64 = {
    let (mut h, mut i) = (FNV_OFFSET, 0);
    while i < LAYOUTS.len() {
        let (name, type_name, size, align, fields) = LAYOUTS[i];
        h = mix_frame(h, name, type_name, size, align, fields);
        i += 1;
    }
    h
};

/// The hash of one frame's layout alone.
pub const fn frame_hash<F: Frame>() -> u64 {
    let (name, type_name, size, align, fields) = layout::<F>();
    layout_hash(name, type_name, size, align, fields)
}

/// Per-frame hashes, in [`FRAME_NAMES`] order.
pub const FRAME_HASHES: [u64; 6] = {
    let (mut out, mut i) = ([0; 6], 0);
    while i < LAYOUTS.len() {
        let (name, type_name, size, align, fields) = LAYOUTS[i];
        out[i] = layout_hash(name, type_name, size, align, fields);
        i += 1;
    }
    out
};

/// The frame names in [`FRAME_HASHES`] order.
pub const FRAME_NAMES: [&str; 6] = ["sensors", "driver", "hvc", "engine", "mg1", "mg2"];
