//! The interface hash sees every change of a frame's layout, and the units
//! come from the names' suffixes.

use bus::{FieldInfo, FieldType, INTERFACE_HASH, frame_hash, layout_hash, unit_of};

const BASE: [FieldInfo; 2] = [
    FieldInfo { name: "tick", ty: FieldType::U64, offset: 0 },
    FieldInfo { name: "x_m", ty: FieldType::F64, offset: 8 },
];

fn h(fields: &[FieldInfo], size: usize) -> u64 {
    layout_hash("f", "bus::F", size, 8, fields)
}

#[test]
fn any_layout_change_changes_the_hash() {
    let base = h(&BASE, 16);
    let mut renamed = BASE;
    renamed[1].name = "x_s";
    let mut retyped = BASE;
    retyped[1].ty = FieldType::U64;
    let mut moved = BASE;
    moved[1].offset = 16;
    assert_ne!(base, h(&renamed, 16));
    assert_ne!(base, h(&retyped, 16));
    assert_ne!(base, h(&moved, 16));
    assert_ne!(base, h(&BASE, 24));
    assert_ne!(base, h(&BASE[..1], 16));
    assert_ne!(base, layout_hash("g", "bus::F", 16, 8, &BASE));
    assert_ne!(base, layout_hash("f", "bus::G", 16, 8, &BASE));
    assert_eq!(base, h(&BASE, 16));
}

#[test]
fn the_interface_hash_covers_every_frame() {
    let frames = [
        frame_hash::<bus::Sensors>(),
        frame_hash::<bus::DriverCmd>(),
        frame_hash::<bus::HvcCmd>(),
        frame_hash::<bus::EngineCmd>(),
        frame_hash::<bus::Mg1Cmd>(),
        frame_hash::<bus::Mg2Cmd>(),
    ];
    assert_eq!(frames, bus::FRAME_HASHES);
    assert!(!frames.contains(&INTERFACE_HASH));
    let mut unique = frames.to_vec();
    unique.dedup();
    assert_eq!(unique.len(), 6, "each frame has its own layout hash");
}

#[test]
fn units_from_suffixes() {
    assert_eq!(unit_of("vehicle_speed_mps"), Some("m/s"));
    assert_eq!(unit_of("vehicle_accel_mps2"), Some("m/s^2"));
    assert_eq!(unit_of("mg1_speed_radps"), Some("rad/s"));
    assert_eq!(unit_of("engine_torque_nm"), Some("N*m"));
    assert_eq!(unit_of("battery_soc_frac"), Some("1"));
    assert_eq!(unit_of("time_s"), Some("s"));
    assert_eq!(unit_of("tick"), Some("1"));
    assert_eq!(unit_of("speed"), None);
}
