//! Our car in other tools: the plant, and the whole car (the plant with our
//! five controllers), as FMI co-simulation FMUs for Linux x86-64.
//!
//! This crate is the safe part: the variables ([`vars`], named as the
//! record's channels), what the FMU simulates ([`sim`], the network's own
//! code at 1 ms), the FMI state machine with every check ([`model`]), the
//! model description ([`xml`]) and the package ([`export`]). The C
//! functions an importer calls are `fmu_abi`'s, a shared library over
//! [`model::Model`]; the launcher copies it into the FMU's `binaries/`.
//!
//! An FMU's `resources/` holds `fmu.toml` (what it is) and `vehicle.toml`
//! (the car it was exported with); its binary reads both at instantiation
//! and checks the GUID against them, so a changed resource or another
//! build's binary is refused rather than run.

pub mod model;
mod package;
pub mod sim;
pub mod vars;
mod xml;

use std::path::{Path, PathBuf};

use vehicle::Vehicle;

pub use package::{Export, Fmi, export};
pub use vars::Kind;

/// The start SOC of an FMU unless set (the networks' 0.65: between Fig. 4.2's 60 % and 70 %).
pub const DEFAULT_SOC_FRAC: f64 = 0.65;
/// The ambient temperature a vehicle without a thermal model shows.
pub const DEFAULT_AMBIENT_DEGC: f64 = 25.0;
/// The resource files.
pub const FMU_TOML: &str = "fmu.toml";
pub const VEHICLE_TOML: &str = "vehicle.toml";

/// `resources/fmu.toml`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FmuToml {
    kind: Kind,
    /// What exported it, for people reading the file.
    exported_by: String,
}

/// What an FMU's resources hold.
#[derive(Debug, Clone)]
pub struct Resources {
    pub kind: Kind,
    pub vehicle_text: String,
    pub vehicle: Vehicle,
}

impl Resources {
    /// Reads and checks `dir/fmu.toml` and `dir/vehicle.toml`.
    pub fn read(dir: &Path) -> Result<Resources, String> {
        let read = |name: &str| {
            let p = dir.join(name);
            std::fs::read_to_string(&p).map_err(|e| format!("{}: cannot read it: {e}", p.display()))
        };
        let fmu: FmuToml = toml::from_str(&read(FMU_TOML)?).map_err(|e| format!("resources/{FMU_TOML}: {e}"))?;
        let vehicle_text = read(VEHICLE_TOML)?;
        let vehicle = Vehicle::from_toml_str(&vehicle_text, &dir.join(VEHICLE_TOML))
            .map_err(|e| format!("the vehicle this FMU carries fails its checks: {e}"))?;
        Ok(Resources { kind: fmu.kind, vehicle_text, vehicle })
    }
}

/// FNV-1a, 64 bits, from `seed`.
fn fnv(seed: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(seed, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3))
}

/// The GUID (2.0) or instantiation token (3.0) of an FMU: it changes with
/// the vehicle, the interface hash, the variables and this build's version.
pub fn guid(kind: Kind, fmi: &str, vehicle_text: &str) -> String {
    let mut text = format!("{kind:?} {fmi} {:#x} {}\n", bus::INTERFACE_HASH, env!("CARGO_PKG_VERSION"));
    for v in vars::variables(kind, 0.0) {
        text.push_str(&format!("{} {:?} {:?}\n", v.name, v.ty, v.causality));
    }
    text.push_str(vehicle_text);
    let a = fnv(0xcbf2_9ce4_8422_2325, text.as_bytes());
    let b = fnv(0x6c62_272e_07bb_0142, text.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// The directory a resource location URI names (`file:///abs/path/`, as
/// importers give it, percent-encoded; a plain path is taken as it is).
pub fn resource_dir(uri: &str) -> Result<PathBuf, String> {
    let path = match uri.strip_prefix("file://") {
        Some(rest) if rest.starts_with('/') => rest,
        // file://localhost/path
        Some(rest) => rest.find('/').map(|i| &rest[i..]).unwrap_or(""),
        None => uri.strip_prefix("file:").unwrap_or(uri),
    };
    let mut bytes = Vec::with_capacity(path.len());
    let mut it = path.bytes();
    while let Some(b) = it.next() {
        if b == b'%' {
            let hex: Vec<u8> = it.by_ref().take(2).collect();
            let v = std::str::from_utf8(&hex).ok().and_then(|h| u8::from_str_radix(h, 16).ok());
            match v {
                Some(v) if hex.len() == 2 => bytes.push(v),
                _ => return Err(format!("resource location {uri}: a bad percent-escape")),
            }
        } else {
            bytes.push(b);
        }
    }
    let s = String::from_utf8(bytes).map_err(|_| format!("resource location {uri}: not UTF-8"))?;
    if s.is_empty() {
        return Err(format!("resource location `{uri}` names no directory"));
    }
    Ok(PathBuf::from(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resource_uri_becomes_its_directory() {
        assert_eq!(resource_dir("file:///tmp/a%20b/resources/").unwrap(), PathBuf::from("/tmp/a b/resources/"));
        assert_eq!(resource_dir("file://localhost/x/y").unwrap(), PathBuf::from("/x/y"));
        assert_eq!(resource_dir("file:/x").unwrap(), PathBuf::from("/x"));
        assert_eq!(resource_dir("/plain").unwrap(), PathBuf::from("/plain"));
        assert!(resource_dir("file:///a%2").is_err());
        assert!(resource_dir("").is_err());
    }

    #[test]
    fn the_guid_changes_with_the_vehicle_kind_and_version() {
        let a = guid(Kind::Plant, "2.0", "x");
        assert_eq!(a, guid(Kind::Plant, "2.0", "x"));
        assert_eq!(a.len(), 38);
        assert_ne!(a, guid(Kind::Plant, "2.0", "y"));
        assert_ne!(a, guid(Kind::WholeCar, "2.0", "x"));
        assert_ne!(a, guid(Kind::Plant, "3.0", "x"));
    }
}
