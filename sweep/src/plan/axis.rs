//! One axis of a sweep file: a list of values, a range (`from`, `to`,
//! `step` or `count`), a seed's `{ count }`, and `when`; each value checked
//! for the kind the axis takes.

use super::values::{Axis, Column, Kind, MAX_RUNS, Value};

/// Why an axis cannot be used, and the value that is wrong (if one is).
type AxisError = (String, Option<String>);

/// Reads one axis: a list, a range, or a table of either with `when`.
pub(super) fn parse(kind: &Kind, v: &toml::Value, columns: &[Column], earlier: &[Axis]) -> Result<Axis, AxisError> {
    let (list, when) = match v {
        toml::Value::Array(a) => (values(kind, a)?, Vec::new()),
        toml::Value::Table(t) => {
            let allowed = ["values", "from", "to", "step", "count", "when"];
            if let Some(k) = t.keys().find(|k| !allowed.contains(&k.as_str())) {
                return Err((
                    format!(
                        "unknown key `{k}`; an axis is a list, or a table of `values` or `from`, `to` and `step` or `count`, and `when`"
                    ),
                    None,
                ));
            }
            let list = match (t.get("values"), t.get("from"), t.get("to")) {
                (Some(toml::Value::Array(a)), None, None) => values(kind, a)?,
                (Some(_), None, None) => return Err(("`values` is a list".into(), None)),
                (None, _, _) => range(kind, t)?,
                _ => return Err(("give `values` or a range (`from`, `to`), not both".into(), None)),
            };
            let when = match t.get("when") {
                None => Vec::new(),
                Some(toml::Value::Table(w)) => conditions(w, columns, earlier)?,
                Some(_) => return Err(("`when` is a table: { AXIS = VALUE }".into(), None)),
            };
            (list, when)
        }
        other => return Err(("an axis is a list of values or a range table".into(), Some(other.to_string()))),
    };
    if list.is_empty() {
        return Err(("the axis is empty; give it at least one value".into(), Some("[]".into())));
    }
    Ok(Axis { values: list, when })
}

/// `when = { AXIS = VALUE, ... }`: each an earlier axis and one of its values.
fn conditions(w: &toml::Table, columns: &[Column], earlier: &[Axis]) -> Result<Vec<(usize, Value)>, AxisError> {
    let mut out = Vec::new();
    for (k, v) in w {
        let Some(i) = columns.iter().position(|c| &c.key == k) else {
            return Err((format!("when: `{k}` is not an axis before this one"), None));
        };
        let value = values(&columns[i].kind, std::slice::from_ref(v))?.remove(0);
        if !earlier[i].values.contains(&value) {
            return Err((format!("when: `{value}` is not a value of the axis `{k}`"), Some(value.to_string())));
        }
        out.push((i, value));
    }
    Ok(out)
}

/// A list's values, each of the kind the axis takes.
fn values(kind: &Kind, a: &[toml::Value]) -> Result<Vec<Value>, AxisError> {
    a.iter()
        .map(|v| {
            let bad = |what: &str| Err((format!("{what} (not {})", v.type_str()), Some(v.to_string())));
            match (kind, v) {
                (Kind::Vehicle | Kind::Cycle | Kind::Build(_), toml::Value::String(s)) if !s.trim().is_empty() => {
                    Ok(Value::Text(s.clone()))
                }
                (Kind::Vehicle, _) => bad("a vehicle file's path"),
                (Kind::Cycle, _) => bad("`udds`, `hwfet` or a cycle CSV's path"),
                (Kind::Build(_), _) => bad("a build's name (e.g. hvc_ecu_ecms) or path"),
                (Kind::Seed, toml::Value::Integer(i)) if *i >= 0 => Ok(Value::Int(*i)),
                (Kind::Seed, _) => bad("a seed is a whole number, 0 or more"),
                (k, toml::Value::Integer(i)) if k.numeric() => Ok(Value::Num(*i as f64)),
                (Kind::VehicleKey(_), toml::Value::Integer(i)) => Ok(Value::Int(*i)),
                (k, toml::Value::Float(x)) if k.numeric() || k.keeps_integers() => {
                    if x.is_finite() {
                        Ok(Value::Num(*x))
                    } else {
                        bad("a finite number")
                    }
                }
                (Kind::Param(..), toml::Value::Integer(i)) => Ok(Value::Int(*i)),
                (Kind::Param(..), toml::Value::Boolean(b)) => Ok(Value::Bool(*b)),
                (Kind::Param(..), _) => bad("a parameter's value is a number or a boolean"),
                (Kind::VehicleKey(_), _) => bad("a vehicle key's value is a number"),
                _ => bad("a number"),
            }
        })
        .collect()
}

/// `{ from, to, step }` or `{ from, to, count }` (both ends included), or a
/// seed's `{ count }` (0 to count - 1).
fn range(kind: &Kind, t: &toml::Table) -> Result<Vec<Value>, AxisError> {
    let num = |k: &str| -> Result<Option<f64>, AxisError> {
        match t.get(k) {
            None => Ok(None),
            Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
            Some(toml::Value::Float(x)) if x.is_finite() => Ok(Some(*x)),
            Some(v) => Err((format!("`{k}` is a finite number"), Some(v.to_string()))),
        }
    };
    let count = match t.get("count") {
        None => None,
        Some(toml::Value::Integer(n)) if *n >= 1 && (*n as usize) <= MAX_RUNS => Some(*n as usize),
        Some(v) => return Err((format!("`count` is a whole number from 1 to {MAX_RUNS}"), Some(v.to_string()))),
    };
    if *kind == Kind::Seed {
        return match (count, t.contains_key("from") || t.contains_key("step")) {
            (Some(n), false) => Ok((0..n as i64).map(Value::Int).collect()),
            _ => Err(("a seed axis is a list of whole numbers or { count = N } (seeds 0 to N - 1)".into(), None)),
        };
    }
    if !(kind.numeric() || kind.keeps_integers()) {
        return Err(("this axis takes a list of values (a range is for numbers)".into(), None));
    }
    let (Some(from), Some(to)) = (num("from")?, num("to")?) else {
        return Err(("a range needs `from` and `to`, and `step` or `count`".into(), None));
    };
    let xs: Vec<f64> = match (num("step")?, count) {
        (Some(_), Some(_)) => return Err(("give `step` or `count`, not both".into(), None)),
        (None, None) => return Err(("a range needs `step` or `count`".into(), None)),
        (None, Some(1)) => vec![from],
        (None, Some(n)) => (0..n).map(|i| from + (to - from) * i as f64 / (n - 1) as f64).collect(),
        (Some(step), None) => {
            if step <= 0.0 || to < from {
                return Err((
                    "a range goes up: `step` above 0 and `to` at least `from`".into(),
                    Some(format!("from {from} to {to} step {step}")),
                ));
            }
            let n = ((to - from) / step * (1.0 + 1e-12) + 1e-9).floor() as usize + 1;
            if n > MAX_RUNS {
                return Err((format!("more than {MAX_RUNS} values"), Some(format!("step {step}"))));
            }
            (0..n).map(|i| from + step * i as f64).collect()
        }
    };
    // 12 significant digits: 2.75, not 2.7500000000000004
    Ok(xs.into_iter().map(|x| Value::Num(format!("{x:.11e}").parse().unwrap_or(x))).collect())
}
