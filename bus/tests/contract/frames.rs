//! The frames' layout (no padding, a tick first, a unit in every name), their
//! values and bytes, and the announcement's strings.

#![allow(clippy::unwrap_used)]

use bus::*;

fn check_layout<F: Frame>() {
    let sum: usize = F::FIELDS.iter().map(|f| f.ty.size()).sum();
    assert_eq!(sum, std::mem::size_of::<F>(), "{} has padding", F::NAME);
    assert_eq!(F::FIELDS[0].name, "tick", "{} must start with its tick", F::NAME);
    for f in F::FIELDS {
        assert!(bus::unit_of(f.name).is_some(), "{}.{} has no unit suffix", F::NAME, f.name);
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
    let f =
        EngineCmd { tick: 7, throttle_frac: 0.5, torque_target_nm: 12.0, fuel_enable_flag: 1, engine_state_enum: 2 };
    let mut v = vec![0.0; EngineCmd::FIELDS.len()];
    f.write_values(&mut v);
    assert_eq!(v, vec![7.0, 0.5, 12.0, 1.0, 2.0]);
}

/// `write_le` puts each field's value, little-endian, at its offset: what
/// `write_values` says, byte for byte.
fn check_le<F: Frame>(f: &F) {
    let mut v = vec![0.0; F::FIELDS.len()];
    f.write_values(&mut v);
    let mut b = vec![0xAAu8; F::SIZE + 3];
    f.write_le(&mut b);
    for (x, field) in v.iter().zip(F::FIELDS) {
        let at = &b[field.offset..field.offset + field.ty.size()];
        let got = match field.ty {
            FieldType::F64 => f64::from_le_bytes(at.try_into().unwrap()),
            FieldType::U64 => u64::from_le_bytes(at.try_into().unwrap()) as f64,
            FieldType::U32 => u32::from_le_bytes(at.try_into().unwrap()) as f64,
        };
        assert_eq!(got.to_bits(), x.to_bits(), "{}.{}", F::NAME, field.name);
    }
    assert_eq!(&b[F::SIZE..], &[0xAA; 3], "{} writes past its size", F::NAME);
}

#[test]
fn each_field_s_bytes_are_its_value_little_endian_at_its_offset() {
    let mut s =
        Sensors { tick: 0x0102_0304_0506, vehicle_speed_mps: -1.5, fault_bits: 0xDEAD_BEEF, ..Sensors::default() };
    s.mg2_torque_nm = 1e300;
    check_le(&s);
    check_le(&EngineCmd {
        tick: 9,
        throttle_frac: 0.25,
        torque_target_nm: -3.0,
        fuel_enable_flag: 1,
        engine_state_enum: 3,
    });
    check_le(&DriverCmd { tick: 3, ..DriverCmd::default() });
    check_le(&HvcCmd { tick: 4, ..HvcCmd::default() });
    check_le(&Mg1Cmd { tick: 5, ..Mg1Cmd::default() });
    check_le(&Mg2Cmd { tick: 6, ..Mg2Cmd::default() });
}

#[test]
fn a_row_s_bytes_are_its_frames_back_to_back() {
    let mut f = BusFrames::default();
    (f.sensors.tick, f.sensors.vehicle_speed_mps, f.hvc.tick, f.mg2.q_current_ref_a) = (7, 2.5, 7, -3.0);
    let mut b = vec![0u8; BusFrames::LE_SIZE];
    f.write_le(&mut b);
    let one = |at: usize, size: usize, w: &dyn Fn(&mut [u8])| {
        let mut x = vec![0u8; size];
        w(&mut x);
        assert_eq!(&b[at..at + size], &x[..], "at {at}");
    };
    one(FRAME_LE_OFFSETS[0], Sensors::SIZE, &|x| f.sensors.write_le(x));
    one(FRAME_LE_OFFSETS[2], HvcCmd::SIZE, &|x| f.hvc.write_le(x));
    one(FRAME_LE_OFFSETS[5], Mg2Cmd::SIZE, &|x| f.mg2.write_le(x));
    assert_eq!(FRAME_LE_OFFSETS[5] + Mg2Cmd::SIZE, BusFrames::LE_SIZE);
}

#[test]
fn frames_round_trip_through_their_values() {
    let mut s =
        Sensors { tick: 42, vehicle_speed_mps: 1.5, clutch_engaged_flag: 1, fault_bits: 7, ..Sensors::default() };
    s.mg2_torque_nm = -12.25;
    let mut v = vec![0.0; Sensors::FIELDS.len()];
    s.write_values(&mut v);
    assert_eq!(Sensors::from_values(&v), Some(s));
    assert_eq!(Sensors::from_values(&v[1..]), None);
    // the offsets are the struct's, and tile it
    let f = Sensors::FIELDS.iter().find(|f| f.name == "mg2_torque_nm").unwrap();
    assert_eq!(f.offset, std::mem::offset_of!(Sensors, mg2_torque_nm));
    let last = Sensors::FIELDS.last().unwrap();
    assert_eq!(last.offset + last.ty.size(), Sensors::SIZE);
}

#[test]
fn announce_carries_its_strings() {
    let a = Announce::new(bus::UnitId::Mg2Ecu, 77, "/x/mg2_ecu", "mg2_ecu 0.1.0");
    assert_eq!(a.binary(), "/x/mg2_ecu");
    assert_eq!(a.build(), "mg2_ecu 0.1.0");
    assert_eq!(a.unit_id(), Some(bus::UnitId::Mg2Ecu));
    let long = "é".repeat(200);
    assert!(Announce::new(bus::UnitId::Plant, 1, &long, "").binary().len() <= 256);
}

#[test]
fn set_fields_sets_what_its_mask_names_and_never_the_tick_or_the_sensors() {
    let mut f = BusFrames::default();
    f.hvc.tick = 7;
    let mut v = [0.0; bus::MAX_FIELDS];
    v[0] = 99.0;
    let mg2 = bus::HvcCmd::FIELDS.iter().position(|x| x.name == "mg2_torque_req_nm").unwrap();
    let clutch = bus::HvcCmd::FIELDS.iter().position(|x| x.name == "clutch_engage_flag").unwrap();
    v[mg2] = -42.5;
    v[clutch] = 1.0;
    assert!(f.set_fields(2, 1 | 1 << mg2 | 1 << clutch, &v));
    assert_eq!((f.hvc.tick, f.hvc.mg2_torque_req_nm, f.hvc.clutch_engage_flag), (7, -42.5, 1));
    assert_eq!(f.hvc.mg1_torque_req_nm, 0.0, "a field the mask does not name is kept");
    let before = f;
    assert!(!f.set_fields(0, u64::MAX, &v), "the sensors are the plant's");
    assert!(!f.set_fields(6, u64::MAX, &v));
    assert_eq!(f, before);
}
