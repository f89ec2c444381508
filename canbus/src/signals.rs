//! Each frame field as a CAN signal: an unsigned raw integer of `bits`,
//! `physical = raw * factor + offset`, over a range chosen from the
//! field's physics (the Prius's machines, the cycles' speeds, with room to
//! spare), at the resolution `factor`. A value outside its range is sent
//! as the range's end (and counted: [`crate::Codec::saturated`]).

use bus::FieldType;

/// How one field goes on the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// Raw bits (1 to 32).
    pub bits: u32,
    /// Resolution: one raw step in the field's unit.
    pub factor: f64,
    /// The physical value of raw 0: the range's low end.
    pub offset: f64,
}

impl Scaling {
    const fn new(bits: u32, factor: f64, offset: f64) -> Scaling {
        Scaling { bits, factor, offset }
    }

    /// The largest raw value.
    pub fn raw_max(&self) -> u64 {
        (1u64 << self.bits) - 1
    }

    /// The physical range, both ends included.
    pub fn min(&self) -> f64 {
        self.offset
    }

    pub fn max(&self) -> f64 {
        self.offset + self.raw_max() as f64 * self.factor
    }

    /// `value` as its raw integer, and whether it had to be clamped to the range (a non-finite value is sent as raw
    /// 0 and counts as clamped).
    pub fn raw(&self, value: f64) -> (u64, bool) {
        if !value.is_finite() {
            return (0, true);
        }
        let r = ((value - self.offset) / self.factor).round();
        if r < 0.0 {
            (0, true)
        } else if r > self.raw_max() as f64 {
            (self.raw_max(), true)
        } else {
            (r as u64, false)
        }
    }

    /// The physical value of `raw`, as a DBC reader computes it.
    pub fn physical(&self, raw: u64) -> f64 {
        raw as f64 * self.factor + self.offset
    }
}

/// Bits of the rolling tick counter every message starts with (the tick modulo 65,536).
pub const TICK_BITS: u32 = 16;

/// The tick counter's scaling.
pub const TICK: Scaling = Scaling::new(TICK_BITS, 1.0, 0.0);

/// The scaling of field `field` (of storage type `ty`), by its name and unit; `None` for a field no rule covers (a
/// test checks every field of every frame has one).
pub fn scaling(field: &str, ty: FieldType) -> Option<Scaling> {
    if field == "tick" {
        return Some(TICK);
    }
    // by name first: the fields whose range is not their unit's usual one
    let named = match field {
        // at the wheels: torques ten times the machines'
        "wheel_torque_req_nm"
        | "friction_brake_torque_req_nm"
        | "regen_wheel_torque_nm"
        | "friction_brake_torque_nm" => Some(Scaling::new(16, 0.5, -16_000.0)),
        "clutch_torque_nm" => Some(Scaling::new(16, 0.05, -1_600.0)),
        "wheel_speed_radps" => Some(Scaling::new(16, 0.01, -300.0)),
        "distance_m" => Some(Scaling::new(32, 0.001, 0.0)),
        "speed_error_mps" => Some(Scaling::new(16, 0.001, -32.0)),
        "braking_time_s" => Some(Scaling::new(24, 0.001, 0.0)),
        "battery_current_a" | "mg1_dc_current_a" | "mg2_dc_current_a" => Some(Scaling::new(16, 0.02, -650.0)),
        "fault_bits" => Some(Scaling::new(16, 1.0, 0.0)),
        "net_held_units_bits" | "net_lost_units_bits" => Some(Scaling::new(8, 1.0, 0.0)),
        _ => None,
    };
    if named.is_some() {
        return named;
    }
    let suffix = |s: &str| field.ends_with(s);
    let s = if suffix("_flag") {
        Scaling::new(1, 1.0, 0.0)
    } else if suffix("_enum") {
        Scaling::new(4, 1.0, 0.0)
    } else if suffix("_mps") {
        // every speed of a road car, forward and back
        Scaling::new(16, 0.002, -20.0)
    } else if suffix("_mps2") {
        Scaling::new(16, 0.001, -32.0)
    } else if suffix("_radps") {
        // the engine, MG1 and MG2 (13,500 rpm = 1,414 rad/s) both ways
        Scaling::new(16, 0.05, -1_600.0)
    } else if suffix("_nm") {
        // the engine's and the machines' torques
        Scaling::new(16, 0.02, -650.0)
    } else if suffix("_a") {
        // the machines' phase and d/q currents
        Scaling::new(16, 0.05, -1_600.0)
    } else if suffix("_rad") {
        // an angle wrapped to [0, 2 pi)
        Scaling::new(16, 0.0001, 0.0)
    } else if suffix("_frac") {
        Scaling::new(16, 0.00002, 0.0)
    } else if suffix("_v") {
        Scaling::new(16, 0.02, 0.0)
    } else if suffix("_w") {
        Scaling::new(16, 5.0, -100_000.0)
    } else if suffix("_degc") {
        Scaling::new(16, 0.005, -50.0)
    } else if suffix("_gps") {
        Scaling::new(16, 0.0005, 0.0)
    } else {
        return None;
    };
    // an integer field is sent whole
    match ty {
        FieldType::F64 => Some(s),
        FieldType::U32 | FieldType::U64 if s.factor == 1.0 && s.offset == 0.0 => Some(s),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_of_every_frame_has_a_scaling_that_holds_what_the_prius_does() {
        for (frame, fields) in bus::FRAMES {
            for f in fields {
                let s = scaling(f.name, f.ty).unwrap_or_else(|| panic!("{frame}.{} has no scaling", f.name));
                assert!((1..=32).contains(&s.bits), "{frame}.{}", f.name);
                // the resolution round-trips: a value in range comes back within half a step
                for v in [s.min(), s.max(), 0.5 * (s.min() + s.max())] {
                    let (raw, clamped) = s.raw(v);
                    assert!(!clamped, "{frame}.{} {v}", f.name);
                    let tol = 0.5 * s.factor * (1.0 + 1e-9) + 4.0 * f64::EPSILON * v.abs();
                    assert!((s.physical(raw) - v).abs() <= tol, "{frame}.{} {v}", f.name);
                }
            }
        }
        // ranges the record of UDDS, US06 and the motorway reach (the figures of `launch can-log`'s test), with margin
        let fits = |name: &str, lo: f64, hi: f64| {
            let s = scaling(name, FieldType::F64).unwrap_or_else(|| panic!("{name}"));
            assert!(s.min() <= lo && s.max() >= hi, "{name}: {} to {} does not hold {lo} to {hi}", s.min(), s.max());
        };
        fits("mg2_speed_radps", -1_414.0, 1_414.0);
        fits("wheel_torque_req_nm", -8_000.0, 8_000.0);
        fits("mg2_phase_a_current_a", -1_000.0, 1_000.0);
        fits("dc_bus_voltage_v", 0.0, 1_000.0);
        fits("engine_power_req_w", 0.0, 200_000.0);
        fits("distance_m", 0.0, 1e6);
        fits("battery_soc_frac", 0.0, 1.0);
    }

    #[test]
    fn out_of_range_and_non_finite_values_are_clamped_and_say_so() {
        let s = scaling("battery_soc_frac", FieldType::F64).unwrap();
        assert_eq!(s.raw(-0.1), (0, true));
        assert_eq!(s.raw(5.0), (s.raw_max(), true));
        assert_eq!(s.raw(f64::NAN), (0, true));
        assert_eq!(s.raw(0.5), (25_000, false));
        // an integer field needs an integer scaling
        assert!(scaling("x_m", FieldType::U32).is_none());
        assert!(scaling("x_flag", FieldType::U32).is_some());
        assert!(scaling("nothing_known", FieldType::F64).is_none());
    }
}
