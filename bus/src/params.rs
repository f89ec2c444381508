//! Unit parameters that can be calibrated while a run goes: each unit lists
//! its own ([`crate::Controller::params`]), in a fixed order, with the range
//! it accepts. A calibration event names a parameter by its unit, its index
//! in that list and a hash of its name, so a unit of a build whose list
//! differs refuses it instead of setting the wrong one.

/// One calibratable parameter of a unit (a key of `[units.UNIT.params]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// The key, ending in its unit (`speed_bandwidth_radps`).
    pub name: &'static str,
    /// The allowed range: `min` (excluded when `min_exclusive`) to `max`.
    pub min: f64,
    pub max: f64,
    pub min_exclusive: bool,
    /// One line: what it sets.
    pub doc: &'static str,
}

impl ParamSpec {
    /// Whether `v` is finite and in the allowed range.
    pub fn allows(&self, v: f64) -> bool {
        in_range(v, self.min, self.max, self.min_exclusive)
    }

    /// "above 0 to 300" or "0 to 1".
    pub fn range(&self) -> String {
        range_text(self.min, self.max, self.min_exclusive)
    }

    /// What a calibration event carries to check the name: [`name_hash`].
    pub const fn name_hash(&self) -> u64 {
        name_hash(self.name)
    }

    /// The unit, from the name's suffix.
    pub fn unit(&self) -> &'static str {
        crate::unit_of(self.name).unwrap_or("?")
    }
}

/// Whether `v` is finite and from `min` (excluded when `min_exclusive`) to `max`.
pub fn in_range(v: f64, min: f64, max: f64, min_exclusive: bool) -> bool {
    let low_ok = if min_exclusive { v > min } else { v >= min };
    v.is_finite() && low_ok && v <= max
}

/// A range as its messages say it: "above 0 to 300", "0 to 1".
pub fn range_text(min: f64, max: f64, min_exclusive: bool) -> String {
    let above = if min_exclusive { "above " } else { "" };
    format!("{above}{min} to {max}")
}

/// FNV-1a of a parameter's name.
pub const fn name_hash(name: &str) -> u64 {
    let b = name.as_bytes();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut i = 0;
    while i < b.len() {
        h ^= b[i] as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
        i += 1;
    }
    h
}

/// The position of `name` in `params`.
pub fn param_index(params: &[ParamSpec], name: &str) -> Option<usize> {
    params.iter().position(|p| p.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: &[ParamSpec] = &[
        ParamSpec { name: "gain_per_s", min: 0.0, max: 10.0, min_exclusive: true, doc: "a gain" },
        ParamSpec { name: "share_frac", min: 0.0, max: 1.0, min_exclusive: false, doc: "a share" },
    ];

    #[test]
    fn ranges_hashes_and_checks() {
        assert!(!P[0].allows(0.0) && P[0].allows(1e-9) && P[0].allows(10.0) && !P[0].allows(10.1));
        assert!(P[1].allows(0.0) && !P[1].allows(f64::NAN) && !P[1].allows(f64::INFINITY));
        assert_eq!(P[0].range(), "above 0 to 10");
        assert_ne!(P[0].name_hash(), P[1].name_hash());
        assert_eq!(param_index(P, "share_frac"), Some(1));
        assert_eq!(P[0].unit(), "1/s");
    }
}
