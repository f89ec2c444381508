//! `vehicle.SECTION.KEY` axes: a run's vehicle is the base vehicle file
//! (the row's `vehicle`, else the network's) with those keys set. The
//! derived file is checked as every vehicle file is (its bounds, its
//! planetary sets, its maps) before any run, and written into the run's
//! directory as `vehicle.toml`, which every unit of the run loads.

use std::path::Path;

use super::values::Value;

/// The name of the derived vehicle file in a run's directory.
pub const VEHICLE_FILE: &str = "vehicle.toml";

/// The base vehicle file's text with each `(SECTION.KEY, value)` set; the
/// error names the key and says what the file has.
pub(super) fn derive(base: &Path, edits: &[(String, Value)]) -> Result<String, String> {
    let text = std::fs::read_to_string(base).map_err(|e| format!("{}: {e}", base.display()))?;
    let mut t: toml::Table =
        text.parse().map_err(|e: toml::de::Error| format!("{}: {}", base.display(), input::one_line(e.message())))?;
    for (key, v) in edits {
        set(&mut t, key, v).map_err(|why| format!("vehicle.{key} = {v}: {why} ({})", base.display()))?;
    }
    toml::to_string(&t).map_err(|e| format!("writing the derived vehicle: {e}"))
}

fn set(t: &mut toml::Table, key: &str, v: &Value) -> Result<(), String> {
    let (sections, last) = key.rsplit_once('.').ok_or("a vehicle key is SECTION.KEY")?;
    let mut cur = t;
    for s in sections.split('.') {
        cur = match cur.get_mut(s) {
            Some(toml::Value::Table(x)) => x,
            _ => return Err(format!("the vehicle file has no [{sections}]")),
        };
    }
    let x = v.number().ok_or("a vehicle key's value is a number")?;
    let numbers: Vec<&str> = cur
        .iter()
        .filter(|(_, v)| matches!(v, toml::Value::Integer(_) | toml::Value::Float(_)))
        .map(|(k, _)| k.as_str())
        .collect();
    let numbers = numbers.join(", ");
    match cur.get_mut(last) {
        Some(slot @ toml::Value::Integer(_)) => {
            if x.fract() != 0.0 || x.abs() > 1e15 {
                return Err(format!("`{last}` is a whole number in the vehicle file"));
            }
            *slot = toml::Value::Integer(x as i64);
        }
        Some(slot @ toml::Value::Float(_)) => *slot = toml::Value::Float(x),
        Some(other) => return Err(format!("`{last}` is {} in the vehicle file, not a number", other.type_str())),
        None => return Err(format!("[{sections}] has no number `{last}`; its numbers are {numbers}")),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prius() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")
    }

    #[test]
    fn a_key_is_set_in_the_vehicle_and_keeps_its_type() {
        let text = derive(
            &prius(),
            &[("gears.final_driven_teeth".into(), Value::Num(81.0)), ("battery.capacity_ah".into(), Value::Int(8))],
        )
        .unwrap();
        let v = vehicle::Vehicle::from_toml_str(&text, &prius()).unwrap();
        assert_eq!(v.spec.gears.final_driven_teeth, 81);
        assert_eq!(v.spec.battery.capacity_ah, 8.0);
        assert_eq!(v.name(), "prius-2010", "the derived vehicle keeps its name");
    }

    #[test]
    fn a_wrong_key_says_what_the_file_has() {
        let e = derive(&prius(), &[("gears.final_drive_ratio".into(), Value::Num(3.3))]).unwrap_err();
        assert!(e.contains("vehicle.gears.final_drive_ratio = 3.3") && e.contains("final_driven_teeth"), "{e}");
        let e = derive(&prius(), &[("nonesuch.x".into(), Value::Num(1.0))]).unwrap_err();
        assert!(e.contains("no [nonesuch]"), "{e}");
        let e = derive(&prius(), &[("gears.final_driven_teeth".into(), Value::Num(80.5))]).unwrap_err();
        assert!(e.contains("whole number"), "{e}");
    }
}
