//! Calibration files: a list of events, each setting one unit parameter to
//! a value from the start of a tick on. `launch run --calibration FILE`
//! replays one; every run that was calibrated writes the events it applied
//! to `calibration.toml` in its output directory, in this format, so a
//! live-tuned run can be rerun bit for bit:
//!
//! ```toml
//! [[event]]
//! tick = 20000
//! unit = "mg1_ecu"
//! param = "speed_bandwidth_radps"
//! value = 80.0
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::InputError;

/// One calibration event: `unit`'s `param` is `value` from tick `tick` on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalEntry {
    pub tick: u64,
    pub unit: String,
    pub param: String,
    pub value: f64,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalFile {
    #[serde(default)]
    event: Vec<CalEntry>,
}

/// Reads a calibration file: its events in tick order (events of one tick
/// keep the file's order). Each event's unit, parameter and range are the
/// caller's to check; here: the shape, and finite values.
pub fn load(path: &Path) -> Result<Vec<CalEntry>, InputError> {
    let f: CalFile = crate::load_toml(path, "a calibration file lists [[event]] tables (tick, unit, param, value)")?;
    for (i, e) in f.event.iter().enumerate() {
        if !e.value.is_finite() {
            return Err(InputError::new(path, "not a finite number").key(format!("event[{i}].value")).value(e.value));
        }
    }
    let mut events = f.event;
    events.sort_by_key(|e| e.tick);
    Ok(events)
}

/// The text of a calibration file holding `events`.
pub fn to_text(events: &[CalEntry]) -> String {
    let mut s = String::from("# calibration events: each sets a unit parameter from the start of its tick on\n");
    for e in events {
        s.push_str(&entry_text(e));
    }
    s
}

/// One event as an `[[event]]` table (appended to a file as events come).
pub fn entry_text(e: &CalEntry) -> String {
    // `{:?}` of an f64 is its shortest round-trip form, always with a point or exponent
    format!("\n[[event]]\ntick = {}\nunit = \"{}\"\nparam = \"{}\"\nvalue = {:?}\n", e.tick, e.unit, e.param, e.value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_sorted_and_refuses_bad_values() {
        let dir = std::env::temp_dir().join(format!("calfile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("c.toml");
        let a = CalEntry { tick: 9, unit: "mg1_ecu".into(), param: "speed_bandwidth_radps".into(), value: 0.1 + 0.2 };
        let b = CalEntry { tick: 3, unit: "driver".into(), param: "preview_s".into(), value: 1e-300 };
        std::fs::write(&p, to_text(&[a.clone(), b.clone()])).unwrap();
        assert_eq!(load(&p).unwrap(), vec![b, a]);
        std::fs::write(&p, "[[event]]\ntick = 1\nunit = \"x\"\nparam = \"y\"\nvalue = nan\n").unwrap();
        assert!(load(&p).unwrap_err().to_string().contains("event[0].value"));
        std::fs::write(&p, "[[event]]\ntick = -1\nunit = \"x\"\nparam = \"y\"\nvalue = 1.0\n").unwrap();
        assert!(load(&p).unwrap_err().to_string().contains("c.toml:2"));
        std::fs::write(&p, "[[event]]\ntick = 1\nunit = \"x\"\nvalue = 1.0\n").unwrap();
        assert!(load(&p).unwrap_err().to_string().contains("param"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
