//! The FMU file: a zip of the model description, the binary and the
//! resources, written next to its destination and renamed into place (a
//! failed export leaves nothing half-written).

use std::io::Write;
use std::path::{Path, PathBuf};

use vehicle::Vehicle;

use crate::vars::{Causality, Kind, variables};
use crate::xml::{Header, model_description};
use crate::{DEFAULT_AMBIENT_DEGC, FMU_TOML, FmuToml, VEHICLE_TOML, guid};

/// The FMI version of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fmi {
    V2,
    V3,
}

impl Fmi {
    pub fn version(self) -> &'static str {
        match self {
            Fmi::V2 => "2.0",
            Fmi::V3 => "3.0",
        }
    }

    /// Where the binary goes in the archive.
    fn platform_dir(self) -> &'static str {
        match self {
            Fmi::V2 => "binaries/linux64",
            Fmi::V3 => "binaries/x86_64-linux",
        }
    }
}

/// An export's inputs.
#[derive(Debug, Clone)]
pub struct Export {
    pub kind: Kind,
    pub fmi: Fmi,
    /// The vehicle file it carries.
    pub vehicle: PathBuf,
    /// The shared library of FMI functions (`fmu_abi`'s `libfmu_abi.so`).
    pub binary: PathBuf,
    pub out: PathBuf,
    /// What exports it (the generation tool).
    pub tool: String,
}

/// What was exported.
#[derive(Debug, Clone)]
pub struct Exported {
    pub guid: String,
    pub model_identifier: &'static str,
    pub inputs: usize,
    pub outputs: usize,
    pub parameters: usize,
    pub bytes: u64,
}

/// Writes the FMU; the error says what is wrong (the vehicle's checks, an unreadable binary, the destination).
pub fn export(e: &Export) -> Result<Exported, String> {
    let vehicle_text = std::fs::read_to_string(&e.vehicle)
        .map_err(|err| format!("{}: cannot read the vehicle file: {err}", e.vehicle.display()))?;
    let vehicle = Vehicle::from_toml_str(&vehicle_text, &e.vehicle).map_err(|err| err.to_string())?;
    let binary = std::fs::read(&e.binary)
        .map_err(|err| format!("{}: cannot read the FMU's binary: {err}", e.binary.display()))?;
    let ambient = vehicle.spec.engine.thermal.as_ref().map_or(DEFAULT_AMBIENT_DEGC, |t| t.ambient_degc);
    let vars = variables(e.kind, ambient);
    let guid = guid(e.kind, e.fmi.version(), &vehicle_text);
    let (what, stop_time_s) = match e.kind {
        Kind::Plant => ("plant", None),
        Kind::WholeCar => ("whole car", driver::Cycle::udds().ok().map(|c| c.duration_s())),
    };
    let model_name = format!("{} {what}", vehicle.name());
    let description = format!(
        "{}: the {what} of the hev-soft-ecu network ({}), stepping at 1 ms inside; names are the record's channels",
        vehicle.name(),
        match e.kind {
            Kind::Plant =>
                "power-split gear train with the carrier-1 clutch, engine, MG1 and MG2 with their inverters, battery, brakes",
            Kind::WholeCar => "the plant with the driver, HVC, engine ECU, MG1 and MG2 ECUs",
        }
    );
    let header = Header {
        kind: e.kind,
        fmi: e.fmi,
        model_name: &model_name,
        description: &description,
        guid: &guid,
        generation_tool: &e.tool,
        stop_time_s,
    };
    let xml = model_description(&header, &vars);
    let fmu_toml = toml::to_string(&FmuToml { kind: e.kind, exported_by: e.tool.clone() })
        .map_err(|err| format!("writing {FMU_TOML}: {err}"))?;
    let id = e.kind.model_identifier();
    let files: [(String, &[u8], u32); 4] = [
        ("modelDescription.xml".into(), xml.as_bytes(), 0o644),
        (format!("{}/{id}.so", e.fmi.platform_dir()), &binary, 0o755),
        (format!("resources/{FMU_TOML}"), fmu_toml.as_bytes(), 0o644),
        (format!("resources/{VEHICLE_TOML}"), vehicle_text.as_bytes(), 0o644),
    ];
    let bytes = write_zip(&e.out, &files)?;
    let count = |c: Causality| vars.iter().filter(|v| v.causality == c).count();
    Ok(Exported {
        guid,
        model_identifier: id,
        inputs: count(Causality::Input),
        outputs: count(Causality::Output),
        parameters: count(Causality::Parameter),
        bytes,
    })
}

fn write_zip(out: &Path, files: &[(String, &[u8], u32)]) -> Result<u64, String> {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "fmu".into());
    let tmp = out.with_file_name(format!(".{name}.{}.partial", std::process::id()));
    let fail = |what: &str, err: &dyn std::fmt::Display| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: {what}: {err}", out.display())
    };
    let file = std::fs::File::create(&tmp).map_err(|err| fail("cannot create it", &err))?;
    let mut zip = zip::ZipWriter::new(file);
    for (path, data, mode) in files {
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .unix_permissions(*mode);
        zip.start_file(path.as_str(), options).map_err(|err| fail("writing the archive", &err))?;
        zip.write_all(data).map_err(|err| fail("writing the archive", &err))?;
    }
    let file = zip.finish().map_err(|err| fail("writing the archive", &err))?;
    file.sync_all().map_err(|err| fail("writing the archive", &err))?;
    let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
    std::fs::rename(&tmp, out).map_err(|err| fail("cannot move it into place", &err))?;
    Ok(bytes)
}
