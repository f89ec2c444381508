//! Units from signal names: every boundary name ends in its unit.

/// Suffix → unit, longest suffixes first where one is a suffix of another.
#[rustfmt::skip]
const SUFFIXES: &[(&str, &str)] = &[
    ("_mps2", "m/s^2"), ("_per_s2", "1/s^2"), ("_per_s", "1/s"), ("_mps", "m/s"), ("_radps", "rad/s"),
    ("_rpm", "rpm"), ("_nm", "N*m"), ("_kw", "kW"),
    ("_w", "W"), ("_j", "J"), ("_v", "V"), ("_a", "A"), ("_gps", "g/s"), ("_frac", "1"), ("_rad", "rad"),
    ("_m", "m"), ("_s", "s"), ("_degc", "degC"), ("_mph", "mph"), ("_coef", "1"), ("_n", "N"), ("_flag", "1"),
    ("_enum", "1"), ("_bits", "1"), ("_count", "1"),
];

/// The unit of a signal, from its name's suffix; `tick` is the tick count. `None` when the name carries no known unit.
pub fn unit_of(name: &str) -> Option<&'static str> {
    if name == "tick" {
        return Some("1");
    }
    SUFFIXES.iter().find(|(suffix, _)| name.ends_with(suffix)).map(|(_, unit)| *unit)
}
