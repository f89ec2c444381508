//! What a sweep's plan is made of: the values of its axes, what each axis
//! sets, its columns and rows (shared by the file's reading and its axes).

use bus::UnitId;
use serde::{Deserialize, Serialize};

/// More runs than this is a mistake (give `limit`).
pub const MAX_RUNS: usize = 1_000_000;

/// How the axes combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Combine {
    /// Every combination (the last axis varying fastest).
    #[default]
    Product,
    /// The i-th value of every axis (all of one length).
    Zip,
}

/// A Monte Carlo draw per seed.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, rename_all = "lowercase")]
pub enum Draw {
    /// Uniform in `[low, high)`.
    Uniform([f64; 2]),
    /// Normal with `[mean, standard deviation]`.
    Normal([f64; 2]),
}

/// One value of an axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Value {
    Int(i64),
    Num(f64),
    Bool(bool),
    Text(String),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Int(i) => write!(f, "{i}"),
            Value::Num(x) => write!(f, "{x}"),
            Value::Bool(b) => write!(f, "{b}"),
            Value::Text(s) => write!(f, "{s}"),
        }
    }
}

impl Value {
    /// As a number, where it is one.
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Num(x) => Some(*x),
            _ => None,
        }
    }

    pub(super) fn toml(&self) -> toml::Value {
        match self {
            Value::Int(i) => toml::Value::Integer(*i),
            Value::Num(x) => toml::Value::Float(*x),
            Value::Bool(b) => toml::Value::Boolean(*b),
            Value::Text(s) => toml::Value::String(s.clone()),
        }
    }
}

/// What an axis sets.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Kind {
    Vehicle,
    Cycle,
    InitialSoc,
    Duration,
    Seed,
    /// The build a unit runs (`build.UNIT`): its own name, another binary
    /// next to `launch`, or a path.
    Build(String),
    /// A unit's parameter (`UNIT.PARAM`).
    Param(String, String),
    /// A numeric key of the vehicle file (`vehicle.SECTION.KEY`, e.g.
    /// `vehicle.gears.final_driven_teeth`): each run gets the vehicle with
    /// that key set, checked with the vehicle file's own bounds.
    VehicleKey(String),
}

pub(super) const KINDS: &str = "vehicle, cycle, initial_soc_frac, duration_s, seed, build.UNIT (a unit's build), UNIT.PARAM (a unit's parameter) or vehicle.SECTION.KEY (a number of the vehicle file)";

impl Kind {
    pub(super) fn of(key: &str) -> Result<Kind, String> {
        Ok(match key {
            "vehicle" => Kind::Vehicle,
            "cycle" => Kind::Cycle,
            "initial_soc_frac" => Kind::InitialSoc,
            "duration_s" => Kind::Duration,
            "seed" => Kind::Seed,
            _ => {
                let Some((unit, rest)) = key.split_once('.') else {
                    return Err(format!("unknown axis; an axis is one of {KINDS}"));
                };
                if unit == "vehicle" {
                    if rest.split('.').count() < 2 || rest.split('.').any(str::is_empty) {
                        return Err(
                            "a vehicle key is vehicle.SECTION.KEY, e.g. vehicle.gears.final_driven_teeth".into()
                        );
                    }
                    return Ok(Kind::VehicleKey(rest.to_string()));
                }
                if unit == "build" {
                    let u = unit_of(rest)?;
                    if u == UnitId::Plant {
                        return Err(
                            "the plant is the simulator every run is measured on; sweep a controller's build".into()
                        );
                    }
                    Kind::Build(rest.to_string())
                } else {
                    unit_of(unit)?;
                    if rest.is_empty() || rest.contains('.') {
                        return Err(format!("unknown axis; an axis is one of {KINDS}"));
                    }
                    Kind::Param(unit.to_string(), rest.to_string())
                }
            }
        })
    }

    /// Numbers only (or a unit's parameter: numbers or booleans).
    pub(super) fn numeric(&self) -> bool {
        matches!(self, Kind::InitialSoc | Kind::Duration)
    }

    /// A number that keeps a whole number whole (a unit's parameter, a
    /// vehicle key: the file's type decides).
    pub(super) fn keeps_integers(&self) -> bool {
        matches!(self, Kind::Param(..) | Kind::VehicleKey(_))
    }
}

pub(super) fn unit_of(name: &str) -> Result<UnitId, String> {
    UnitId::from_name(name).ok_or_else(|| {
        let known: Vec<&str> = UnitId::ALL.iter().map(|u| u.name()).collect();
        format!("`{name}` is not a unit; the units are {}", known.join(", "))
    })
}

/// A column of the sweep's table: an axis or a sampled value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Column {
    pub key: String,
    pub kind: Kind,
    /// Drawn per seed (`[sample]`), not an axis.
    pub sampled: bool,
    /// The axes its `when` looks at.
    #[serde(default)]
    pub when: Vec<String>,
}

/// One run of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub index: usize,
    /// `<index>-<values>`: its directory under `runs/`.
    pub name: String,
    /// One per column; `None` where an axis's `when` does not hold.
    pub values: Vec<Option<Value>>,
}

/// An axis as the file gives it.
pub(super) struct Axis {
    pub values: Vec<Value>,
    /// (earlier axis, value) pairs that must all hold.
    pub when: Vec<(usize, Value)>,
}
