//! The FMU's variables, one table for the model description and for the
//! binary: every name is the record's channel for the same value
//! (`frame.field`, as in `record.mf4` and the A2L), its unit the field's.
//! The value reference is the position in the table.

use bus::{FRAMES, FieldRef, FieldType, Frame, Sensors};

/// What an FMU holds: the plant alone, or the plant with our five controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Inputs: the command fields the plant reads; outputs: `Sensors`.
    Plant,
    /// Input: the driver's target speed (or a cycle by name); outputs: every frame field.
    WholeCar,
}

impl Kind {
    /// The model identifier (the binary's file name in the FMU, a C identifier).
    pub fn model_identifier(self) -> &'static str {
        match self {
            Kind::Plant => "hev_plant",
            Kind::WholeCar => "hev_whole_car",
        }
    }
}

/// An FMI base type (2.0's; 3.0 maps `Real` to Float64, `Integer` of a
/// `u32` field to UInt32 and of the tick to UInt64).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
}

/// Where a variable's value lives in the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// A frame's field.
    Field(FieldRef),
    /// The start SOC, as a fraction.
    InitialSoc,
    /// The engine starts at ambient temperature.
    ColdStart,
    /// The ambient temperature of a cold start.
    Ambient,
    /// Another vehicle file than the one embedded.
    VehicleFile,
    /// The whole car's cycle (a built-in name, a CSV path, or `input`).
    Cycle,
    /// The whole car's target speed and acceleration inputs.
    TargetSpeed,
    TargetAccel,
    /// The fuel used so far, summed tick by tick as the run's summary does.
    FuelUsed,
}

/// A start value.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

/// One variable of the FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub ty: VarType,
    pub causality: Causality,
    pub source: Source,
    /// The unit (Real only), as [`fmi_unit`] spells it.
    pub unit: Option<&'static str>,
    pub display_unit: Option<&'static str>,
    /// Inputs and parameters only (outputs are calculated).
    pub start: Option<Start>,
    pub description: String,
    /// Storage of the frame field behind it (`u64` for the tick).
    pub field_type: Option<FieldType>,
}

impl Variable {
    /// Continuous for a Real input or output, discrete for the others, fixed for a parameter.
    pub fn variability(&self) -> &'static str {
        match (self.causality, self.ty) {
            (Causality::Parameter, _) => "fixed",
            (_, VarType::Real) => "continuous",
            _ => "discrete",
        }
    }
}

/// Our unit (from the field's suffix, `bus::unit_of`) as FMI tools spell it.
pub fn fmi_unit(ours: &str) -> &'static str {
    match ours {
        "m/s" => "m/s",
        "m/s^2" => "m/s2",
        "rad/s" => "rad/s",
        "N*m" => "N.m",
        "W" => "W",
        "J" => "J",
        "V" => "V",
        "A" => "A",
        "g/s" => "g/s",
        "rad" => "rad",
        "m" => "m",
        "s" => "s",
        "degC" => "degC",
        "g" => "g",
        _ => "1",
    }
}

/// A unit's SI base exponents (kg, m, s, A, K, rad), factor and offset to
/// the SI base, and its display units (name, factor, offset).
#[derive(Debug)]
pub struct UnitDef {
    pub name: &'static str,
    pub base: [(&'static str, i32); 6],
    pub factor: f64,
    pub offset: f64,
    pub display: &'static [(&'static str, f64, f64)],
}

/// Every unit the variables use.
#[rustfmt::skip]
pub const UNITS: &[UnitDef] = &[
    UnitDef { name: "1", base: [("kg", 0), ("m", 0), ("s", 0), ("A", 0), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[("%", 100.0, 0.0)] },
    UnitDef { name: "m/s", base: [("kg", 0), ("m", 1), ("s", -1), ("A", 0), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[("km/h", 3.6, 0.0), ("mph", 2.236_936_292_054_402, 0.0)] },
    UnitDef { name: "m/s2", base: [("kg", 0), ("m", 1), ("s", -2), ("A", 0), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[] },
    UnitDef { name: "rad/s", base: [("kg", 0), ("m", 0), ("s", -1), ("A", 0), ("K", 0), ("rad", 1)], factor: 1.0, offset: 0.0, display: &[("rpm", 9.549_296_585_513_72, 0.0)] },
    UnitDef { name: "N.m", base: [("kg", 1), ("m", 2), ("s", -2), ("A", 0), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[] },
    UnitDef { name: "W", base: [("kg", 1), ("m", 2), ("s", -3), ("A", 0), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[("kW", 0.001, 0.0)] },
    UnitDef { name: "J", base: [("kg", 1), ("m", 2), ("s", -2), ("A", 0), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[("kWh", 1.0 / 3.6e6, 0.0)] },
    UnitDef { name: "V", base: [("kg", 1), ("m", 2), ("s", -3), ("A", -1), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[] },
    UnitDef { name: "A", base: [("kg", 0), ("m", 0), ("s", 0), ("A", 1), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[] },
    UnitDef { name: "g/s", base: [("kg", 1), ("m", 0), ("s", -1), ("A", 0), ("K", 0), ("rad", 0)], factor: 0.001, offset: 0.0, display: &[] },
    UnitDef { name: "g", base: [("kg", 1), ("m", 0), ("s", 0), ("A", 0), ("K", 0), ("rad", 0)], factor: 0.001, offset: 0.0, display: &[("kg", 0.001, 0.0)] },
    UnitDef { name: "rad", base: [("kg", 0), ("m", 0), ("s", 0), ("A", 0), ("K", 0), ("rad", 1)], factor: 1.0, offset: 0.0, display: &[("deg", 57.295_779_513_082_32, 0.0)] },
    UnitDef { name: "m", base: [("kg", 0), ("m", 1), ("s", 0), ("A", 0), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[("km", 0.001, 0.0)] },
    UnitDef { name: "s", base: [("kg", 0), ("m", 0), ("s", 1), ("A", 0), ("K", 0), ("rad", 0)], factor: 1.0, offset: 0.0, display: &[] },
    UnitDef { name: "degC", base: [("kg", 0), ("m", 0), ("s", 0), ("A", 0), ("K", 1), ("rad", 0)], factor: 1.0, offset: 273.15, display: &[] },
];

/// The display unit a variable of this unit is shown in by default.
fn display_of(unit: &str) -> Option<&'static str> {
    match unit {
        "m/s" => Some("km/h"),
        "rad/s" => Some("rpm"),
        "W" => Some("kW"),
        _ => None,
    }
}

fn field_var(at: FieldRef, causality: Causality) -> Variable {
    let f = at.info();
    let frame = FRAMES[at.frame].0;
    let ty = match f.ty {
        FieldType::F64 => VarType::Real,
        FieldType::U32 | FieldType::U64 => VarType::Integer,
    };
    let unit = (ty == VarType::Real).then(|| fmi_unit(f.unit()));
    let start = match (causality, ty) {
        (Causality::Input, VarType::Real) => Some(Start::Real(0.0)),
        (Causality::Input, _) => Some(Start::Integer(0)),
        _ => None,
    };
    let description = match (at.frame, f.name) {
        (0, "tick") => "the tick of Sensors: the FMU's time in ms".to_string(),
        (_, "tick") => format!("the tick of the {frame} frame (the one before the sensors' tick)"),
        _ => format!("{} [{}]", at.name(), f.unit()),
    };
    Variable {
        name: at.name(),
        ty,
        causality,
        source: Source::Field(at),
        unit,
        display_unit: unit.and_then(display_of),
        start,
        description,
        field_type: Some(f.ty),
    }
}

fn param(name: &str, ty: VarType, source: Source, unit: Option<&'static str>, start: Start, d: &str) -> Variable {
    let input = matches!(source, Source::TargetSpeed | Source::TargetAccel);
    Variable {
        name: name.into(),
        ty,
        causality: if input { Causality::Input } else { Causality::Parameter },
        source,
        unit,
        display_unit: unit.and_then(display_of),
        start: Some(start),
        description: d.into(),
        field_type: None,
    }
}

/// The plant's parameters, with the start values of the vehicle exported.
fn plant_params(ambient_degc: f64) -> Vec<Variable> {
    vec![
        param(
            "plant.initial_soc_frac",
            VarType::Real,
            Source::InitialSoc,
            Some("1"),
            Start::Real(crate::DEFAULT_SOC_FRAC),
            "the battery's state of charge at time 0 (inside the vehicle's window, battery.soc_min_frac to soc_max_frac)",
        ),
        param(
            "plant.cold_start_flag",
            VarType::Boolean,
            Source::ColdStart,
            None,
            Start::Boolean(false),
            "the engine starts at the ambient temperature (the FTP's cold start), not warm; needs the vehicle's [engine.thermal]",
        ),
        param(
            "plant.ambient_temperature_degc",
            VarType::Real,
            Source::Ambient,
            Some("degC"),
            Start::Real(ambient_degc),
            "where a cold start starts (the vehicle's engine.thermal.ambient_degc; used only with [engine.thermal])",
        ),
        param(
            "plant.vehicle_file",
            VarType::String,
            Source::VehicleFile,
            None,
            Start::String(String::new()),
            "another vehicle file (a path) instead of resources/vehicle.toml, the vehicle this FMU was exported with; empty: that one",
        ),
    ]
}

/// Every variable of an FMU of `kind`, in value-reference order.
pub fn variables(kind: Kind, ambient_degc: f64) -> Vec<Variable> {
    let mut v = plant_params(ambient_degc);
    match kind {
        Kind::Plant => {
            let inputs = plant::COMMAND_INPUTS.iter().filter_map(|name| bus::field_by_name(name));
            v.extend(inputs.map(|at| field_var(at, Causality::Input)));
            let sensors = (0..Sensors::FIELDS.len()).map(|field| FieldRef { frame: 0, field });
            v.extend(sensors.map(|at| field_var(at, Causality::Output)));
        }
        Kind::WholeCar => {
            v.push(param(
                "driver.cycle",
                VarType::String,
                Source::Cycle,
                None,
                Start::String("udds".into()),
                "what the driver follows: a built-in cycle (udds, hwfet), a cycle CSV's path, or `input` (car.target_speed_mps and car.target_accel_mps2)",
            ));
            v.push(param(
                "car.target_speed_mps",
                VarType::Real,
                Source::TargetSpeed,
                Some("m/s"),
                Start::Real(0.0),
                "the speed the driver follows when driver.cycle is `input`",
            ));
            v.push(param(
                "car.target_accel_mps2",
                VarType::Real,
                Source::TargetAccel,
                Some("m/s2"),
                Start::Real(0.0),
                "the acceleration the driver's feed-forward uses when driver.cycle is `input` (0: none)",
            ));
            for (frame, (_, fields)) in FRAMES.iter().enumerate() {
                v.extend((0..fields.len()).map(|field| field_var(FieldRef { frame, field }, Causality::Output)));
            }
            v.push(Variable {
                name: "car.fuel_used_g".into(),
                ty: VarType::Real,
                causality: Causality::Output,
                source: Source::FuelUsed,
                unit: Some("g"),
                display_unit: None,
                start: None,
                description: "fuel used since time 0, summed tick by tick as the run's summary sums it".into(),
                field_type: None,
            });
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_every_real_has_a_defined_unit() {
        for kind in [Kind::Plant, Kind::WholeCar] {
            let v = variables(kind, 25.0);
            let mut names: Vec<_> = v.iter().map(|x| x.name.as_str()).collect();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), v.len(), "{kind:?}");
            for x in &v {
                assert_eq!(x.unit.is_some(), x.ty == VarType::Real, "{}", x.name);
                if let Some(u) = x.unit {
                    assert!(UNITS.iter().any(|d| d.name == u), "{}: {u}", x.name);
                }
            }
        }
    }

    #[test]
    fn the_plant_takes_every_command_it_reads_and_gives_every_sensor() {
        let v = variables(Kind::Plant, 25.0);
        let inputs: Vec<_> = v.iter().filter(|x| x.causality == Causality::Input).map(|x| x.name.clone()).collect();
        assert_eq!(inputs.len(), plant::COMMAND_INPUTS.len());
        for name in plant::COMMAND_INPUTS {
            assert!(inputs.iter().any(|i| i == name), "{name}");
        }
        let outputs = v.iter().filter(|x| x.causality == Causality::Output).count();
        assert_eq!(outputs, Sensors::FIELDS.len());
    }
}
