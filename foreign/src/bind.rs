//! An FMU's variables bound to a unit's frames: which input is fed from
//! which field, which output makes which field of the unit's command frame,
//! which parameters the network file may set and XCP may calibrate. Every
//! check of the two tools' meeting is here (names, types, units,
//! causality), so the launcher refuses a bad FMU before anything starts
//! and the unit host never runs one.
//!
//! Names are the contract's: an input named `sensors.mg2_speed_radps`
//! reads that field of `Sensors(k)`; `hvc.mg2_torque_req_nm` the HVC's
//! frame of tick k-1; an output `mg2.torque_cmd_nm` writes that field of
//! MG2's frame of tick k. `[units.UNIT.fmu_map]` maps other names:
//! `"FMU variable" = "frame.field"`.

use std::collections::BTreeMap;

use bus::{FieldInfo, FieldType, UnitId, unit_of};

use crate::desc::{Causality, ModelDescription, VarType, Variability, Variable};

pub use bus::{FRAMES, FieldRef, field_by_name};

/// How a value crosses: the FMU's type for a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
}

/// One FMU input fed from a field.
#[derive(Debug, Clone, PartialEq)]
pub struct InputBinding {
    pub vr: u32,
    pub kind: Kind,
    pub from: FieldRef,
}

/// One FMU output making a field of the unit's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputBinding {
    pub vr: u32,
    pub kind: Kind,
    /// The field's index in the unit's frame.
    pub field: usize,
}

/// A parameter of the FMU the network file may set (before initialisation).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamBinding {
    pub name: String,
    pub vr: u32,
    pub kind: Kind,
    /// Set from the network file's `params` (else the FMU's start holds).
    pub value: Option<f64>,
}

/// A tunable Real parameter: one of the unit's characteristics (calibrated
/// between steps, over XCP or from a calibration file).
#[derive(Debug, Clone, PartialEq)]
pub struct Tunable {
    pub name: String,
    pub vr: u32,
    pub min: f64,
    pub max: f64,
    pub doc: String,
    /// Its value at tick 0: the network file's, or the FMU's start.
    pub value: f64,
}

/// An FMU bound to a unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    pub unit: UnitId,
    pub inputs: Vec<InputBinding>,
    pub outputs: Vec<OutputBinding>,
    pub params: Vec<ParamBinding>,
    pub tunables: Vec<Tunable>,
}

/// Two units that mean the same: ours (from a suffix, e.g. `N*m`) and one
/// as an FMU writes it (`N.m`, `Nm`, `N*m`; an empty unit is `1`).
pub fn units_agree(fmu: &str, ours: &str) -> bool {
    fn norm(u: &str) -> String {
        let u: String = u.chars().filter(|c| !c.is_whitespace()).collect();
        let u = u.replace(['.', '·'], "*").replace('^', "").replace("°C", "degC").replace("deg_C", "degC");
        match u.as_str() {
            "" => "1".into(),
            "Nm" => "N*m".into(),
            "s-1" => "1/s".into(),
            _ => u,
        }
    }
    norm(fmu) == norm(ours)
}

fn kind_of(v: &Variable) -> Option<Kind> {
    match v.ty {
        VarType::Real => Some(Kind::Real),
        VarType::Integer => Some(Kind::Integer),
        VarType::Boolean => Some(Kind::Boolean),
        VarType::Other(_) => None,
    }
}

/// Whether a variable of this type can carry a field of that storage type:
/// a number (`f64`) only a Real; a count, enum, bits or flag (`u32`) an
/// Integer, or a Real holding a whole number (many tools export every
/// signal as a Real; the host checks each value), a flag also a Boolean.
fn type_fits(kind: Kind, field: &FieldInfo) -> bool {
    match field.ty {
        FieldType::F64 => kind == Kind::Real,
        FieldType::U32 => kind != Kind::Boolean || field.name.ends_with("_flag"),
        FieldType::U64 => kind == Kind::Integer || kind == Kind::Real,
    }
}

fn fmu_type_for(field: &FieldInfo) -> &'static str {
    match field.ty {
        FieldType::F64 => "a Real",
        FieldType::U32 if field.name.ends_with("_flag") => "an Integer, a Boolean or a Real of whole numbers",
        _ => "an Integer or a Real of whole numbers",
    }
}

/// Checks a variable against the field it carries: type and unit.
fn check_fits(v: &Variable, f: FieldRef) -> Result<Kind, String> {
    let info = f.info();
    let kind = kind_of(v).filter(|k| type_fits(*k, info)).ok_or_else(|| {
        format!(
            "variable `{}` is {} {}, but {} is a {} field: it needs {}",
            v.name,
            article(v.ty.name()),
            v.ty.name(),
            f.name(),
            info.ty.name(),
            fmu_type_for(info)
        )
    })?;
    if let Some(u) = &v.unit {
        let ours = info.unit();
        if !units_agree(u, ours) {
            return Err(format!(
                "variable `{}` is in {u}, but {} is in {ours} (its name's suffix): convert in the FMU, or map another variable",
                v.name,
                f.name()
            ));
        }
    }
    Ok(kind)
}

fn article(w: &str) -> &'static str {
    if w.starts_with(['A', 'E', 'I', 'O', 'U', 'a', 'e', 'i', 'o', 'u']) { "an" } else { "a" }
}

/// Binds an FMU's variables to `unit`'s frames, with `map` (`[units.UNIT.fmu_map]`:
/// FMU variable → `frame.field`) and `params` (`[units.UNIT.params]`). The
/// error says what is wrong, naming the variable and the field.
pub fn bind(
    desc: &ModelDescription,
    unit: UnitId,
    map: &BTreeMap<String, String>,
    params: &toml::Table,
) -> Result<Binding, String> {
    if unit == UnitId::Plant {
        return Err("the plant is not a controller: an FMU stands in for one of the five controllers".into());
    }
    let own = unit.index();
    let own_name = FRAMES[own].0;
    for (var, field) in map {
        let v = desc.variable(var).ok_or_else(|| {
            format!("fmu_map: the FMU has no variable `{var}` (its inputs and outputs: {})", io_names(desc))
        })?;
        if !matches!(v.causality, Causality::Input | Causality::Output) {
            return Err(format!(
                "fmu_map: `{var}` is a {} of the FMU: only its inputs and outputs carry frame fields",
                v.causality.name()
            ));
        }
        if field_by_name(field).is_none() {
            return Err(format!("fmu_map: `{var}` = \"{field}\": {}", not_a_field(field)));
        }
    }
    let target = |v: &Variable| map.get(&v.name).cloned().unwrap_or_else(|| v.name.clone());
    let mut inputs = Vec::new();
    let mut outputs: Vec<(OutputBinding, String)> = Vec::new();
    for v in &desc.variables {
        match v.causality {
            Causality::Input => {
                let t = target(v);
                let Some(f) = field_by_name(&t) else {
                    return Err(format!(
                        "input `{}` is fed by no frame field: name it FRAME.FIELD (e.g. sensors.mg2_speed_radps, {}), or map it in [units.{}.fmu_map] (`\"{}\" = \"sensors.FIELD\"`); {}",
                        v.name,
                        frame_names(),
                        unit.name(),
                        v.name,
                        not_a_field(&t)
                    ));
                };
                let kind = check_fits(v, f)?;
                inputs.push(InputBinding { vr: v.value_reference, kind, from: f });
            }
            Causality::Output => {
                let t = target(v);
                let Some(f) = field_by_name(&t) else {
                    // an output of its own (a diagnostic): not on the bus
                    continue;
                };
                if f.frame != own {
                    return Err(format!(
                        "output `{}` would write {}: {} writes only its own frame, {own_name}",
                        v.name,
                        f.name(),
                        unit.name()
                    ));
                }
                if f.field == 0 {
                    return Err(format!(
                        "output `{}` would write {}: the unit host writes the tick (FMU time / 1 ms)",
                        v.name,
                        f.name()
                    ));
                }
                let kind = check_fits(v, f)?;
                if let Some((_, other)) = outputs.iter().find(|(o, _)| o.field == f.field) {
                    return Err(format!("outputs `{other}` and `{}` both write {}", v.name, f.name()));
                }
                outputs.push((OutputBinding { vr: v.value_reference, kind, field: f.field }, v.name.clone()));
            }
            _ => {}
        }
    }
    for (i, field) in FRAMES[own].1.iter().enumerate().skip(1) {
        if !outputs.iter().any(|(o, _)| o.field == i) {
            let name = format!("{own_name}.{}", field.name);
            let why = match desc.variable(&name) {
                Some(v) => {
                    format!(" (the FMU has `{name}`, but as {} {})", article(v.causality.name()), v.causality.name())
                }
                None => String::new(),
            };
            return Err(format!(
                "{name} is not produced: every field of {}'s frame must be an output of the FMU{why} (named {name}, or mapped in [units.{}.fmu_map])",
                unit.name(),
                unit.name()
            ));
        }
    }
    let (params, tunables) = bind_params(desc, params)?;
    Ok(Binding { unit, inputs, outputs: outputs.into_iter().map(|(o, _)| o).collect(), params, tunables })
}

/// The parameters: the network file's values checked against the FMU's
/// (a name it has, a number, in its range), and the tunable Reals.
fn bind_params(desc: &ModelDescription, given: &toml::Table) -> Result<(Vec<ParamBinding>, Vec<Tunable>), String> {
    let is_param = |v: &&Variable| {
        v.causality == Causality::Parameter && matches!(v.variability, Variability::Fixed | Variability::Tunable)
    };
    for (key, value) in given {
        let Some(v) = desc.variable(key).filter(is_param) else {
            let names: Vec<&str> = desc.variables.iter().filter(is_param).map(|v| v.name.as_str()).collect();
            let known =
                if names.is_empty() { "it has none".to_string() } else { format!("it has {}", names.join(", ")) };
            return Err(format!("params: `{key}` is not a parameter of the FMU ({known})"));
        };
        if kind_of(v).is_none() {
            return Err(format!(
                "params: `{key}` is a {} parameter: the unit host sets Real, Integer and Boolean ones",
                v.ty.name()
            ));
        }
        let x = number(value).ok_or_else(|| format!("params: `{key}` = {value}: a number"))?;
        if v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m) || !x.is_finite() {
            return Err(format!("params: `{key}` = {x}: outside the FMU's range, {}", range(v)));
        }
    }
    let mut params = Vec::new();
    let mut tunables = Vec::new();
    for v in desc.variables.iter().filter(is_param) {
        let Some(kind) = kind_of(v) else { continue };
        let value = given.get(&v.name).and_then(number);
        if let (Some(u), Some(ours)) = (&v.unit, unit_of(&v.name))
            && !units_agree(u, ours)
        {
            return Err(format!("parameter `{}` is in {u}, but its name's suffix says {ours}", v.name));
        }
        params.push(ParamBinding { name: v.name.clone(), vr: v.value_reference, kind, value });
        if kind == Kind::Real && v.variability == Variability::Tunable {
            tunables.push(Tunable {
                name: v.name.clone(),
                vr: v.value_reference,
                min: v.min.unwrap_or(f64::MIN),
                max: v.max.unwrap_or(f64::MAX),
                doc: v.description.clone().unwrap_or_else(|| format!("FMU parameter {}", v.name)),
                value: value.or(v.start).unwrap_or(0.0),
            });
        }
    }
    Ok((params, tunables))
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Boolean(b) => Some(if *b { 1.0 } else { 0.0 }),
        _ => None,
    }
}

fn range(v: &Variable) -> String {
    let lo = v.min.map(|m| m.to_string()).unwrap_or_else(|| "-inf".into());
    let hi = v.max.map(|m| m.to_string()).unwrap_or_else(|| "inf".into());
    format!("{lo} to {hi}")
}

fn frame_names() -> String {
    FRAMES.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

/// Why `s` is not a field: no such frame, or the frame's fields.
fn not_a_field(s: &str) -> String {
    let Some((frame, field)) = s.split_once('.') else {
        return format!("`{s}` is not FRAME.FIELD (the frames: {})", frame_names());
    };
    match FRAMES.iter().find(|(n, _)| *n == frame) {
        None => format!("there is no frame `{frame}` (the frames: {})", frame_names()),
        Some((n, fields)) => {
            let names: Vec<&str> = fields.iter().map(|f| f.name).collect();
            format!("{n} has no field `{field}` (its fields: {})", names.join(", "))
        }
    }
}

fn io_names(desc: &ModelDescription) -> String {
    let names: Vec<&str> = desc
        .variables
        .iter()
        .filter(|v| matches!(v.causality, Causality::Input | Causality::Output))
        .map(|v| v.name.as_str())
        .collect();
    if names.is_empty() { "none".into() } else { names.join(", ") }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::desc::FmiVersion;
    use bus::{Frame, Mg2Cmd};

    fn var(name: &str, vr: u32, ty: VarType, causality: Causality, unit: Option<&str>) -> Variable {
        Variable {
            name: name.into(),
            value_reference: vr,
            ty,
            causality,
            variability: Variability::Continuous,
            unit: unit.map(str::to_string),
            start: None,
            min: None,
            max: None,
            description: None,
        }
    }

    /// An FMU producing every field of MG2's frame, reading MG2's speed and the HVC's request.
    fn mg2_desc() -> ModelDescription {
        let mut variables = vec![
            var("sensors.mg2_speed_radps", 0, VarType::Real, Causality::Input, Some("rad/s")),
            var("hvc.mg2_torque_req_nm", 1, VarType::Real, Causality::Input, Some("N.m")),
        ];
        for (i, f) in Mg2Cmd::FIELDS.iter().enumerate().skip(1) {
            let ty = if f.ty == FieldType::F64 { VarType::Real } else { VarType::Integer };
            variables.push(var(&format!("mg2.{}", f.name), 10 + i as u32, ty, Causality::Output, None));
        }
        let mut kp = var("kp", 99, VarType::Real, Causality::Parameter, None);
        kp.variability = Variability::Tunable;
        kp.start = Some(2.0);
        kp.min = Some(0.0);
        variables.push(kp);
        ModelDescription {
            version: FmiVersion::V2,
            model_name: "M".into(),
            token: "{g}".into(),
            model_version: None,
            generation_tool: None,
            model_identifier: "m".into(),
            variables,
        }
    }

    #[test]
    fn names_bind_inputs_and_outputs_and_parameters() {
        let b = bind(&mg2_desc(), UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).unwrap();
        assert_eq!(b.inputs.len(), 2);
        assert_eq!(b.inputs[0].from.name(), "sensors.mg2_speed_radps");
        assert_eq!(b.inputs[1].from.name(), "hvc.mg2_torque_req_nm");
        assert_eq!(b.outputs.len(), Mg2Cmd::FIELDS.len() - 1);
        assert_eq!(b.tunables.len(), 1);
        assert_eq!((b.tunables[0].value, b.tunables[0].min), (2.0, 0.0));
        let mut p = toml::Table::new();
        p.insert("kp".into(), toml::Value::Float(3.0));
        let b = bind(&mg2_desc(), UnitId::Mg2Ecu, &BTreeMap::new(), &p).unwrap();
        assert_eq!(b.tunables[0].value, 3.0);
    }

    #[test]
    fn a_missing_output_is_refused_naming_it() {
        let mut d = mg2_desc();
        d.variables.retain(|v| v.name != "mg2.derate_flag");
        let e = bind(&d, UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).unwrap_err();
        assert!(e.starts_with("mg2.derate_flag is not produced"), "{e}");
    }

    #[test]
    fn a_unit_that_disagrees_is_refused_naming_both() {
        let mut d = mg2_desc();
        d.variables[0].unit = Some("rpm".into());
        let e = bind(&d, UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).unwrap_err();
        assert!(e.contains("is in rpm") && e.contains("rad/s"), "{e}");
        assert!(units_agree("N.m", "N*m") && units_agree("Nm", "N*m") && units_agree("", "1"));
        assert!(units_agree("m/s2", "m/s^2") && !units_agree("rpm", "rad/s") && !units_agree("kW", "W"));
    }

    #[test]
    fn type_and_causality_are_checked() {
        let mut d = mg2_desc();
        d.variables[0].ty = VarType::Integer;
        let e = bind(&d, UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).unwrap_err();
        assert!(e.contains("is an Integer") && e.contains("needs a Real"), "{e}");
        // an enum takes an Integer or a Real of whole numbers, not a Boolean
        let mut d = mg2_desc();
        let mode = d.variables.iter_mut().find(|v| v.name == "mg2.control_mode_enum").unwrap();
        mode.ty = VarType::Real;
        assert!(bind(&d, UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).is_ok());
        let mode = d.variables.iter_mut().find(|v| v.name == "mg2.control_mode_enum").unwrap();
        mode.ty = VarType::Boolean;
        let e = bind(&d, UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).unwrap_err();
        assert!(e.contains("is a Boolean") && e.contains("an Integer or a Real of whole numbers"), "{e}");
        // the speed as an output: it would write the plant's frame
        let mut d = mg2_desc();
        d.variables[0].causality = Causality::Output;
        let e = bind(&d, UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).unwrap_err();
        assert!(e.contains("writes only its own frame, mg2"), "{e}");
        // an output declared as an input
        let mut d = mg2_desc();
        d.variables.iter_mut().find(|v| v.name == "mg2.torque_cmd_nm").unwrap().causality = Causality::Input;
        let e = bind(&d, UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).unwrap_err();
        assert!(e.contains("mg2.torque_cmd_nm is not produced") && e.contains("as an input"), "{e}");
    }

    #[test]
    fn the_map_renames_and_its_mistakes_are_named() {
        let mut d = mg2_desc();
        d.variables[0].name = "w".into();
        let e = bind(&d, UnitId::Mg2Ecu, &BTreeMap::new(), &toml::Table::new()).unwrap_err();
        assert!(e.contains("input `w` is fed by no frame field"), "{e}");
        let map = BTreeMap::from([("w".to_string(), "sensors.mg2_speed_radps".to_string())]);
        let b = bind(&d, UnitId::Mg2Ecu, &map, &toml::Table::new()).unwrap();
        assert_eq!(b.inputs[0].from.name(), "sensors.mg2_speed_radps");
        let map = BTreeMap::from([("w".to_string(), "sensors.mg2_speed_rpm".to_string())]);
        let e = bind(&d, UnitId::Mg2Ecu, &map, &toml::Table::new()).unwrap_err();
        assert!(e.contains("sensors has no field `mg2_speed_rpm`"), "{e}");
        let map = BTreeMap::from([("nope".to_string(), "sensors.tick".to_string())]);
        let e = bind(&d, UnitId::Mg2Ecu, &map, &toml::Table::new()).unwrap_err();
        assert!(e.contains("no variable `nope`"), "{e}");
    }

    #[test]
    fn parameters_are_checked_against_the_fmu() {
        let mut p = toml::Table::new();
        p.insert("ki".into(), toml::Value::Float(1.0));
        let e = bind(&mg2_desc(), UnitId::Mg2Ecu, &BTreeMap::new(), &p).unwrap_err();
        assert!(e.contains("`ki` is not a parameter of the FMU (it has kp)"), "{e}");
        p.clear();
        p.insert("kp".into(), toml::Value::Float(-1.0));
        let e = bind(&mg2_desc(), UnitId::Mg2Ecu, &BTreeMap::new(), &p).unwrap_err();
        assert!(e.contains("outside the FMU's range, 0 to inf"), "{e}");
    }
}
