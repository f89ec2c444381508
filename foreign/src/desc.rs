//! An FMU as a file: the zip archive, its `modelDescription.xml` (FMI 2.0
//! or 3.0), and the binary for this platform. Nothing here runs foreign
//! code: the launcher reads an FMU with it before anything starts (its
//! parameters are the unit's characteristics), the unit host before it
//! loads one.

use std::io::Read;
use std::path::{Path, PathBuf};

/// The FMI standard an FMU follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl FmiVersion {
    /// The directory of `binaries/` that holds this platform's library.
    pub fn platform_dir(self) -> &'static str {
        match self {
            FmiVersion::V2 => "linux64",
            FmiVersion::V3 => "x86_64-linux",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            FmiVersion::V2 => "FMI 2.0",
            FmiVersion::V3 => "FMI 3.0",
        }
    }
}

/// A variable's type, as the unit host can exchange it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VarType {
    /// FMI 2.0 `Real`, FMI 3.0 `Float64`.
    Real,
    /// FMI 2.0 `Integer`, FMI 3.0 `Int32`.
    Integer,
    Boolean,
    /// Any other (its element's name): not exchanged with a frame.
    Other(String),
}

impl VarType {
    pub fn name(&self) -> &str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::Other(s) => s,
        }
    }
}

/// A variable's causality (FMI 2.0 and 3.0 share the names that matter).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
    CalculatedParameter,
    Local,
    Independent,
    Other(String),
}

impl Causality {
    fn parse(s: &str) -> Causality {
        match s {
            "input" => Causality::Input,
            "output" => Causality::Output,
            "parameter" => Causality::Parameter,
            "calculatedParameter" => Causality::CalculatedParameter,
            "local" => Causality::Local,
            "independent" => Causality::Independent,
            other => Causality::Other(other.to_string()),
        }
    }

    pub fn name(&self) -> &str {
        match self {
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Local => "local",
            Causality::Independent => "independent",
            Causality::Other(s) => s,
        }
    }
}

/// A variable's variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// One variable of `ModelVariables`.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
    /// The declared unit (its own, or its declared type's); `None`: none declared.
    pub unit: Option<String>,
    pub start: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub description: Option<String>,
}

/// What the unit host needs of a `modelDescription.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    pub version: FmiVersion,
    pub model_name: String,
    /// FMI 2.0's `guid`, FMI 3.0's `instantiationToken`.
    pub token: String,
    /// The model's own `version` attribute, if it has one.
    pub model_version: Option<String>,
    pub generation_tool: Option<String>,
    /// `CoSimulation`'s `modelIdentifier`: the binary's name.
    pub model_identifier: String,
    pub variables: Vec<Variable>,
}

impl ModelDescription {
    /// What the unit announces as its build: the model's name, version and
    /// GUID (or token).
    pub fn build_label(&self) -> String {
        let version = self.model_version.as_deref().map(|v| format!(" {v}")).unwrap_or_default();
        format!("{}{version} {}", self.model_name, self.token)
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }
}

/// An FMU that cannot be used, naming the file and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("{}: cannot read it: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: not an FMU: it is not a zip archive ({why}); an FMU is a zip of modelDescription.xml and binaries/", path.display())]
    NotZip { path: PathBuf, why: String },
    #[error("{}: not an FMU: the archive has no modelDescription.xml at its top", path.display())]
    NoDescription { path: PathBuf },
    #[error("{}: modelDescription.xml does not parse: {why}", path.display())]
    BadXml { path: PathBuf, why: String },
    #[error("{}: modelDescription.xml: {why}", path.display())]
    BadDescription { path: PathBuf, why: String },
    #[error(
        "{}: fmiVersion \"{version}\" is not supported: the unit host runs FMI 2.0 and FMI 3.0 co-simulation FMUs",
        path.display()
    )]
    Version { path: PathBuf, version: String },
    #[error(
        "{}: a model-exchange-only FMU (no <CoSimulation> in modelDescription.xml): the unit host steps co-simulation FMUs; export the model for co-simulation",
        path.display()
    )]
    ModelExchangeOnly { path: PathBuf },
    #[error("{}: no binary for this platform: the FMU has no {wanted}{}", path.display(), platforms_text(have))]
    NoBinary { path: PathBuf, wanted: String, have: Vec<String> },
    #[error("{}: unpacking it into {}: {why}", path.display(), dir.display())]
    Unpack { path: PathBuf, dir: PathBuf, why: String },
}

fn platforms_text(have: &[String]) -> String {
    if have.is_empty() {
        " (it has no binaries at all: a source-only FMU must be built first, e.g. with fmpy's build_platform_binary)"
            .into()
    } else {
        format!(" (it has binaries for {})", have.join(", "))
    }
}

/// An FMU file: its description read, its archive not yet unpacked.
#[derive(Debug, Clone)]
pub struct FmuFile {
    pub path: PathBuf,
    pub desc: ModelDescription,
}

impl FmuFile {
    /// Opens and checks an FMU: a zip with a parsable `modelDescription.xml`
    /// of FMI 2.0 or 3.0 co-simulation and a binary for this platform.
    pub fn open(path: &Path) -> Result<FmuFile, FmuError> {
        let p = || path.to_path_buf();
        let file = std::fs::File::open(path).map_err(|source| FmuError::Io { path: p(), source })?;
        let mut zip = zip::ZipArchive::new(file).map_err(|e| FmuError::NotZip { path: p(), why: e.to_string() })?;
        let mut xml = String::new();
        {
            let mut entry = zip.by_name("modelDescription.xml").map_err(|_| FmuError::NoDescription { path: p() })?;
            entry
                .read_to_string(&mut xml)
                .map_err(|e| FmuError::BadXml { path: p(), why: format!("reading it: {e}") })?;
        }
        let desc = parse(&xml).map_err(|e| match e {
            ParseError::Xml(why) => FmuError::BadXml { path: p(), why },
            ParseError::Bad(why) => FmuError::BadDescription { path: p(), why },
            ParseError::Version(version) => FmuError::Version { path: p(), version },
            ParseError::ModelExchangeOnly => FmuError::ModelExchangeOnly { path: p() },
        })?;
        let wanted = binary_entry(&desc);
        if zip.index_for_name(&wanted).is_none() {
            let mut have: Vec<String> = zip
                .file_names()
                .filter_map(|n| n.ok())
                .filter_map(|n| n.strip_prefix("binaries/").and_then(|n| n.split('/').next()).map(str::to_string))
                .filter(|n| !n.is_empty())
                .collect();
            have.sort();
            have.dedup();
            return Err(FmuError::NoBinary { path: p(), wanted, have });
        }
        Ok(FmuFile { path: path.to_path_buf(), desc })
    }

    /// Unpacks the archive into `dir` (made if missing); returns the path of
    /// the binary for this platform in it.
    pub fn unpack(&self, dir: &Path) -> Result<PathBuf, FmuError> {
        let err = |why: String| FmuError::Unpack { path: self.path.clone(), dir: dir.to_path_buf(), why };
        let file =
            std::fs::File::open(&self.path).map_err(|source| FmuError::Io { path: self.path.clone(), source })?;
        let mut zip = zip::ZipArchive::new(file).map_err(|e| err(e.to_string()))?;
        std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        // `extract` refuses entries that would land outside `dir`
        zip.extract(dir).map_err(|e| err(e.to_string()))?;
        Ok(dir.join(binary_entry(&self.desc)))
    }
}

/// The archive's path of the binary for this platform.
fn binary_entry(d: &ModelDescription) -> String {
    format!("binaries/{}/{}.so", d.version.platform_dir(), d.model_identifier)
}

#[derive(Debug)]
enum ParseError {
    Xml(String),
    Bad(String),
    Version(String),
    ModelExchangeOnly,
}

/// Parses a `modelDescription.xml` of FMI 2.0 or 3.0.
fn parse(xml: &str) -> Result<ModelDescription, ParseError> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| ParseError::Xml(e.to_string()))?;
    let root = doc.root_element();
    if root.tag_name().name() != "fmiModelDescription" {
        return Err(ParseError::Bad(format!(
            "the root element is <{}>, not <fmiModelDescription>",
            root.tag_name().name()
        )));
    }
    let need = |attr: &str| {
        root.attribute(attr)
            .map(str::to_string)
            .ok_or_else(|| ParseError::Bad(format!("<fmiModelDescription> has no `{attr}`")))
    };
    let fmi_version = need("fmiVersion")?;
    let version = if fmi_version == "2.0" {
        FmiVersion::V2
    } else if fmi_version.starts_with("3.") {
        FmiVersion::V3
    } else {
        return Err(ParseError::Version(fmi_version));
    };
    let model_name = need("modelName")?;
    let token = need(if version == FmiVersion::V2 { "guid" } else { "instantiationToken" })?;
    let cs = root.children().find(|n| n.has_tag_name("CoSimulation"));
    let Some(cs) = cs else {
        return Err(ParseError::ModelExchangeOnly);
    };
    let model_identifier = cs
        .attribute("modelIdentifier")
        .ok_or_else(|| ParseError::Bad("<CoSimulation> has no `modelIdentifier`".into()))?
        .to_string();
    if model_identifier.is_empty() || model_identifier.contains(['/', '\\']) || model_identifier.contains("..") {
        return Err(ParseError::Bad(format!("modelIdentifier \"{model_identifier}\" is not a file name")));
    }
    let type_units = declared_units(&root, version);
    let vars = root
        .children()
        .find(|n| n.has_tag_name("ModelVariables"))
        .ok_or_else(|| ParseError::Bad("no <ModelVariables>".into()))?;
    let mut variables = Vec::new();
    for n in vars.children().filter(roxmltree::Node::is_element) {
        let v = match version {
            FmiVersion::V2 => variable_v2(&n, &type_units)?,
            FmiVersion::V3 => variable_v3(&n, &type_units)?,
        };
        if let Some(v) = v {
            variables.push(v);
        }
    }
    Ok(ModelDescription {
        version,
        model_name,
        token,
        model_version: root.attribute("version").map(str::to_string),
        generation_tool: root.attribute("generationTool").map(str::to_string),
        model_identifier,
        variables,
    })
}

/// The units of the declared types (`TypeDefinitions`), by type name.
fn declared_units(root: &roxmltree::Node, version: FmiVersion) -> Vec<(String, String)> {
    let Some(defs) = root.children().find(|n| n.has_tag_name("TypeDefinitions")) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for t in defs.children().filter(roxmltree::Node::is_element) {
        let (name, unit) = match version {
            // <SimpleType name=".."><Real unit=".."/></SimpleType>
            FmiVersion::V2 => (
                t.attribute("name"),
                t.children().filter(roxmltree::Node::is_element).find_map(|c| c.attribute("unit")),
            ),
            // <Float64Type name=".." unit=".."/>
            FmiVersion::V3 => (t.attribute("name"), t.attribute("unit")),
        };
        if let (Some(n), Some(u)) = (name, unit) {
            out.push((n.to_string(), u.to_string()));
        }
    }
    out
}

fn number(n: &roxmltree::Node, attr: &str, name: &str) -> Result<Option<f64>, ParseError> {
    let Some(s) = n.attribute(attr) else {
        return Ok(None);
    };
    let v = match s.trim() {
        "true" => 1.0,
        "false" => 0.0,
        t => t
            .parse::<f64>()
            .map_err(|_| ParseError::Bad(format!("variable `{name}`: {attr}=\"{s}\" is not a number")))?,
    };
    Ok(Some(v))
}

fn variability(s: Option<&str>, default: Variability, name: &str) -> Result<Variability, ParseError> {
    Ok(match s {
        None => default,
        Some("constant") => Variability::Constant,
        Some("fixed") => Variability::Fixed,
        Some("tunable") => Variability::Tunable,
        Some("discrete") => Variability::Discrete,
        Some("continuous") => Variability::Continuous,
        Some(other) => return Err(ParseError::Bad(format!("variable `{name}`: unknown variability \"{other}\""))),
    })
}

fn common(n: &roxmltree::Node) -> Result<(String, u32), ParseError> {
    let name = n.attribute("name").ok_or_else(|| ParseError::Bad("a variable without a `name`".into()))?.to_string();
    let vr = n
        .attribute("valueReference")
        .ok_or_else(|| ParseError::Bad(format!("variable `{name}` has no valueReference")))?;
    let vr = vr
        .trim()
        .parse::<u32>()
        .map_err(|_| ParseError::Bad(format!("variable `{name}`: valueReference \"{vr}\" is not a number")))?;
    Ok((name, vr))
}

fn unit_of(own: Option<&str>, declared: Option<&str>, types: &[(String, String)]) -> Option<String> {
    own.map(str::to_string)
        .or_else(|| declared.and_then(|d| types.iter().find(|(n, _)| n == d).map(|(_, u)| u.clone())))
}

/// FMI 2.0: `<ScalarVariable name valueReference causality variability><Real unit start/></ScalarVariable>`.
fn variable_v2(n: &roxmltree::Node, types: &[(String, String)]) -> Result<Option<Variable>, ParseError> {
    if !n.has_tag_name("ScalarVariable") {
        return Ok(None);
    }
    let (name, value_reference) = common(n)?;
    let Some(t) = n.children().find(roxmltree::Node::is_element) else {
        return Err(ParseError::Bad(format!("variable `{name}` has no type element (<Real/>, <Integer/>, ...)")));
    };
    let ty = match t.tag_name().name() {
        "Real" => VarType::Real,
        "Integer" => VarType::Integer,
        "Boolean" => VarType::Boolean,
        other => VarType::Other(other.to_string()),
    };
    let causality = Causality::parse(n.attribute("causality").unwrap_or("local"));
    let default = if causality == Causality::Parameter { Variability::Fixed } else { Variability::Continuous };
    Ok(Some(Variable {
        variability: variability(n.attribute("variability"), default, &name)?,
        unit: unit_of(t.attribute("unit"), t.attribute("declaredType"), types),
        start: if matches!(ty, VarType::Other(_)) { None } else { number(&t, "start", &name)? },
        min: number(&t, "min", &name)?,
        max: number(&t, "max", &name)?,
        description: n.attribute("description").map(str::to_string),
        name,
        value_reference,
        ty,
        causality,
    }))
}

/// FMI 3.0: `<Float64 name valueReference causality variability unit start/>`.
fn variable_v3(n: &roxmltree::Node, types: &[(String, String)]) -> Result<Option<Variable>, ParseError> {
    let tag = n.tag_name().name();
    let ty = match tag {
        "Float64" => VarType::Real,
        "Int32" => VarType::Integer,
        "Boolean" => VarType::Boolean,
        "Float32" | "Int8" | "UInt8" | "Int16" | "UInt16" | "UInt32" | "Int64" | "UInt64" | "String" | "Binary"
        | "Clock" | "Enumeration" => VarType::Other(tag.to_string()),
        _ => return Ok(None),
    };
    let (name, value_reference) = common(n)?;
    let causality = Causality::parse(n.attribute("causality").unwrap_or("local"));
    let default = if causality == Causality::Parameter {
        Variability::Fixed
    } else if ty == VarType::Real {
        Variability::Continuous
    } else {
        Variability::Discrete
    };
    let numeric = !matches!(ty, VarType::Other(_));
    Ok(Some(Variable {
        variability: variability(n.attribute("variability"), default, &name)?,
        unit: unit_of(n.attribute("unit"), n.attribute("declaredType"), types),
        start: if numeric { number(n, "start", &name)? } else { None },
        min: if numeric { number(n, "min", &name)? } else { None },
        max: if numeric { number(n, "max", &name)? } else { None },
        description: n.attribute("description").map(str::to_string),
        name,
        value_reference,
        ty,
        causality,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const V2: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Mg2Pi" guid="{abc}" version="0.3">
  <CoSimulation modelIdentifier="Mg2Pi"/>
  <UnitDefinitions><Unit name="rad/s"/></UnitDefinitions>
  <TypeDefinitions><SimpleType name="AngularVelocity"><Real quantity="AngularVelocity" unit="rad/s"/></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="sensors.mg2_speed_radps" valueReference="1" causality="input"><Real declaredType="AngularVelocity" start="0"/></ScalarVariable>
    <ScalarVariable name="mg2.control_mode_enum" valueReference="2" causality="output"><Integer/></ScalarVariable>
    <ScalarVariable name="kp" valueReference="3" causality="parameter" variability="tunable"><Real start="2.5" min="0" max="10"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="4" causality="parameter"><String start="x"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn an_fmi2_description_gives_its_variables_with_units_and_starts() {
        let d = parse(V2).unwrap();
        assert_eq!((d.version, d.model_identifier.as_str()), (FmiVersion::V2, "Mg2Pi"));
        assert_eq!(d.build_label(), "Mg2Pi 0.3 {abc}");
        let s = d.variable("sensors.mg2_speed_radps").unwrap();
        assert_eq!(
            (s.unit.as_deref(), s.causality.clone(), s.ty.clone()),
            (Some("rad/s"), Causality::Input, VarType::Real)
        );
        let kp = d.variable("kp").unwrap();
        assert_eq!(
            (kp.start, kp.min, kp.max, kp.variability),
            (Some(2.5), Some(0.0), Some(10.0), Variability::Tunable)
        );
        assert_eq!(d.variable("label").unwrap().ty, VarType::Other("String".into()));
        assert_eq!(d.variable("mg2.control_mode_enum").unwrap().ty, VarType::Integer);
    }

    #[test]
    fn an_fmi3_description_gives_its_variables() {
        let xml = r#"<fmiModelDescription fmiVersion="3.0" modelName="M" instantiationToken="{t}">
          <CoSimulation modelIdentifier="m"/>
          <UnitDefinitions><Unit name="N.m"/></UnitDefinitions>
          <TypeDefinitions><Float64Type name="Torque" unit="N.m"/></TypeDefinitions>
          <ModelVariables>
            <Float64 name="time" valueReference="0" causality="independent"/>
            <Float64 name="mg2.torque_cmd_nm" valueReference="1" causality="output" declaredType="Torque"/>
            <Int32 name="mg2.derate_flag" valueReference="2" causality="output"/>
          </ModelVariables></fmiModelDescription>"#;
        let d = parse(xml).unwrap();
        assert_eq!((d.version, d.token.as_str()), (FmiVersion::V3, "{t}"));
        let t = d.variable("mg2.torque_cmd_nm").unwrap();
        assert_eq!(t.unit.as_deref(), Some("N.m"));
        assert_eq!(d.variable("mg2.derate_flag").unwrap().variability, Variability::Discrete);
    }

    #[test]
    fn what_is_not_a_co_simulation_fmu_of_2_or_3_is_refused() {
        assert!(matches!(parse("<fmiModelDescription"), Err(ParseError::Xml(_))));
        let v1 = r#"<fmiModelDescription fmiVersion="1.0" modelName="M" guid="g"/>"#;
        assert!(matches!(parse(v1), Err(ParseError::Version(v)) if v == "1.0"));
        let me = r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g"><ModelExchange modelIdentifier="m"/><ModelVariables/></fmiModelDescription>"#;
        assert!(matches!(parse(me), Err(ParseError::ModelExchangeOnly)));
        let bad_vr = r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g"><CoSimulation modelIdentifier="m"/><ModelVariables><ScalarVariable name="x" valueReference="-1"><Real/></ScalarVariable></ModelVariables></fmiModelDescription>"#;
        assert!(
            matches!(parse(bad_vr), Err(ParseError::Bad(w)) if w.contains("valueReference")),
            "{:?}",
            parse(bad_vr)
        );
        let escape = r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g"><CoSimulation modelIdentifier="../x"/><ModelVariables/></fmiModelDescription>"#;
        assert!(matches!(parse(escape), Err(ParseError::Bad(_))));
    }
}
