//! The model description (`modelDescription.xml`) of FMI 2.0 and 3.0, from
//! the one variable table.

use std::fmt::Write;

use bus::FieldType;

use crate::model::LOG_CATEGORIES;
use crate::package::Fmi;
use crate::vars::{Causality, Kind, Start, UNITS, VarType, Variable};

/// What the description says about the FMU besides its variables.
pub struct Header<'a> {
    pub kind: Kind,
    pub fmi: Fmi,
    pub model_name: &'a str,
    pub description: &'a str,
    pub guid: &'a str,
    pub generation_tool: &'a str,
    /// The default experiment's stop time (the whole car: its cycle's end).
    pub stop_time_s: Option<f64>,
}

/// XML text with `&`, `<`, `>` and `"` escaped.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// A number as XML holds it: the shortest text that reads back as the same `f64`.
fn num(x: f64) -> String {
    format!("{x:?}")
}

fn units(out: &mut String) {
    out.push_str("  <UnitDefinitions>\n");
    for u in UNITS {
        let _ = write!(out, "    <Unit name=\"{}\">\n      <BaseUnit", esc(u.name));
        for (name, exp) in u.base {
            if exp != 0 {
                let _ = write!(out, " {name}=\"{exp}\"");
            }
        }
        if u.factor != 1.0 {
            let _ = write!(out, " factor=\"{}\"", num(u.factor));
        }
        if u.offset != 0.0 {
            let _ = write!(out, " offset=\"{}\"", num(u.offset));
        }
        out.push_str("/>\n");
        for (name, factor, offset) in u.display {
            let _ = write!(out, "      <DisplayUnit name=\"{}\" factor=\"{}\"", esc(name), num(*factor));
            if *offset != 0.0 {
                let _ = write!(out, " offset=\"{}\"", num(*offset));
            }
            out.push_str("/>\n");
        }
        out.push_str("    </Unit>\n");
    }
    out.push_str("  </UnitDefinitions>\n");
}

fn causality(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn start_text(s: &Start) -> String {
    match s {
        Start::Real(x) => num(*x),
        Start::Integer(i) => i.to_string(),
        Start::Boolean(b) => b.to_string(),
        Start::String(s) => esc(s),
    }
}

/// The type-specific attributes (unit, display unit, start) of a variable.
fn attributes(v: &Variable) -> String {
    let mut a = String::new();
    if let Some(u) = v.unit {
        let _ = write!(a, " unit=\"{}\"", esc(u));
    }
    if let Some(d) = v.display_unit {
        let _ = write!(a, " displayUnit=\"{}\"", esc(d));
    }
    a
}

fn variable_2(out: &mut String, vr: usize, v: &Variable) {
    let _ = write!(
        out,
        "    <ScalarVariable name=\"{}\" valueReference=\"{vr}\" description=\"{}\" causality=\"{}\" variability=\"{}\">\n      <{}",
        esc(&v.name),
        esc(&v.description),
        causality(v.causality),
        v.variability(),
        match v.ty {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        },
    );
    if let Some(s) = &v.start {
        let _ = write!(out, " start=\"{}\"", start_text(s));
    }
    out.push_str(&attributes(v));
    out.push_str("/>\n    </ScalarVariable>\n");
}

/// 3.0's element name for a variable.
fn element_3(v: &Variable) -> &'static str {
    match (v.ty, v.field_type) {
        (VarType::Real, _) => "Float64",
        (VarType::Integer, Some(FieldType::U64)) => "UInt64",
        (VarType::Integer, Some(FieldType::U32)) => "UInt32",
        (VarType::Integer, _) => "Int32",
        (VarType::Boolean, _) => "Boolean",
        (VarType::String, _) => "String",
    }
}

fn variable_3(out: &mut String, vr: usize, v: &Variable) {
    let el = element_3(v);
    let _ = write!(
        out,
        "    <{el} name=\"{}\" valueReference=\"{vr}\" description=\"{}\" causality=\"{}\" variability=\"{}\"",
        esc(&v.name),
        esc(&v.description),
        causality(v.causality),
        v.variability(),
    );
    out.push_str(&attributes(v));
    match &v.start {
        Some(Start::String(s)) => {
            let _ = write!(out, ">\n      <Start value=\"{}\"/>\n    </{el}>\n", esc(s));
        }
        Some(s) => {
            let _ = writeln!(out, " start=\"{}\"/>", start_text(s));
        }
        None => out.push_str("/>\n"),
    }
}

/// `modelDescription.xml` for these variables.
pub fn model_description(h: &Header<'_>, vars: &[Variable]) -> String {
    let v3 = h.fmi == Fmi::V3;
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        out,
        "<fmiModelDescription fmiVersion=\"{}\" modelName=\"{}\" {}=\"{}\" description=\"{}\" generationTool=\"{}\" \
         variableNamingConvention=\"structured\"{}>",
        if v3 { "3.0" } else { "2.0" },
        esc(h.model_name),
        if v3 { "instantiationToken" } else { "guid" },
        esc(h.guid),
        esc(h.description),
        esc(h.generation_tool),
        if v3 { "" } else { " numberOfEventIndicators=\"0\"" },
    );
    let _ = writeln!(
        out,
        "  <CoSimulation modelIdentifier=\"{}\" canHandleVariableCommunicationStepSize=\"true\"{}/>",
        h.kind.model_identifier(),
        if v3 { "" } else { " canNotUseMemoryManagementFunctions=\"true\"" },
    );
    units(&mut out);
    out.push_str("  <LogCategories>\n");
    for (name, d) in LOG_CATEGORIES {
        let _ = writeln!(out, "    <Category name=\"{name}\" description=\"{}\"/>", esc(d));
    }
    out.push_str("  </LogCategories>\n");
    let stop = h.stop_time_s.map(|t| format!(" stopTime=\"{}\"", num(t))).unwrap_or_default();
    let _ = writeln!(out, "  <DefaultExperiment startTime=\"0.0\"{stop} stepSize=\"0.001\"/>");
    out.push_str("  <ModelVariables>\n");
    for (vr, v) in vars.iter().enumerate() {
        if v3 { variable_3(&mut out, vr, v) } else { variable_2(&mut out, vr, v) }
    }
    if v3 {
        // 3.0 names its independent variable (2.0's is implicit)
        let _ = writeln!(
            out,
            "    <Float64 name=\"time\" valueReference=\"{}\" causality=\"independent\" variability=\"continuous\" unit=\"s\" description=\"the FMU's time\"/>",
            vars.len()
        );
    }
    out.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs: Vec<usize> = (0..vars.len()).filter(|&i| vars[i].causality == Causality::Output).collect();
    // no output depends on an input of the same instant: the commands set at
    // t act over [t, t + h), so connecting the FMU in a loop makes no
    // algebraic loop
    if v3 {
        for &i in &outputs {
            let _ = writeln!(out, "    <Output valueReference=\"{i}\" dependencies=\"\"/>");
        }
        for &i in &outputs {
            let _ = writeln!(out, "    <InitialUnknown valueReference=\"{i}\"/>");
        }
    } else {
        out.push_str("    <Outputs>\n");
        for &i in &outputs {
            let _ = writeln!(out, "      <Unknown index=\"{}\" dependencies=\"\"/>", i + 1);
        }
        out.push_str("    </Outputs>\n    <InitialUnknowns>\n");
        for &i in &outputs {
            let _ = writeln!(out, "      <Unknown index=\"{}\"/>", i + 1);
        }
        out.push_str("    </InitialUnknowns>\n");
    }
    out.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    out
}
