//! A desk's layout: a grid of instruments, in TOML, each naming frame
//! fields (`sensors.vehicle_speed_mps`) or characteristics
//! (`mg1_ecu.speed_bandwidth_radps`) by the names the A2L and the record
//! use. [`Layout::parse`] checks every name against the network's and
//! refuses a layout with the names that exist; what it returns is what the
//! page builds (as JSON).
//!
//! ```toml
//! title = "UDDS"
//! columns = 3          # the grid's columns
//! window_s = 30        # a plotter's window unless it gives its own
//!
//! [[instrument]]
//! kind = "plotter"     # plotter, display, slider, input, state
//! title = "Speed"
//! signals = ["sensors.vehicle_speed_mps", "driver.ref_speed_mps"]
//! span = 2             # columns it takes
//! ```

use bus::calibration::Characteristic;
use bus::{FRAMES, field_by_name};
use serde::{Deserialize, Serialize};

/// The layout shipped as `layouts/default.toml` (also built in: a
/// `launch` outside the workspace has it).
pub const DEFAULT: &str = include_str!("../../layouts/default.toml");

/// The most instruments, and signals in one plotter.
const MAX_INSTRUMENTS: usize = 64;
const MAX_SIGNALS: usize = 8;
/// A plotter's window: at least 10 ms, at most an hour.
const WINDOW_S: (f64, f64) = (0.01, 3600.0);

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLayout {
    #[serde(default)]
    title: String,
    #[serde(default = "default_columns")]
    columns: u32,
    #[serde(default = "default_window")]
    window_s: f64,
    #[serde(default)]
    instrument: Vec<RawInstrument>,
}

fn default_columns() -> u32 {
    3
}

fn default_window() -> f64 {
    30.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInstrument {
    kind: String,
    #[serde(default)]
    title: Option<String>,
    #[serde(default)]
    span: Option<u32>,
    #[serde(default)]
    signals: Option<Vec<String>>,
    #[serde(default)]
    signal: Option<String>,
    #[serde(default)]
    window_s: Option<f64>,
    #[serde(default)]
    decimals: Option<u32>,
    #[serde(default)]
    limits: Option<[f64; 2]>,
    #[serde(default)]
    characteristic: Option<String>,
    #[serde(default)]
    min: Option<f64>,
    #[serde(default)]
    max: Option<f64>,
    #[serde(default)]
    step: Option<f64>,
}

/// A frame field, with its unit (from its name's suffix).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Signal {
    pub name: String,
    pub unit: &'static str,
}

/// A characteristic an instrument sets, with the range it offers (the
/// characteristic's, or narrower where the layout asks).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    pub name: String,
    pub unit: String,
    pub min: f64,
    pub max: f64,
    /// The characteristic's own range, as a text ("[0.1, 100]").
    pub range: String,
    pub value: f64,
    pub doc: String,
}

/// One instrument of the grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Instrument {
    Plotter { title: String, span: u32, signals: Vec<Signal>, window_s: f64 },
    Display { title: String, span: u32, signal: Signal, decimals: u32, limits: Option<[f64; 2]> },
    Slider { title: String, span: u32, setting: Setting, step: f64 },
    Input { title: String, span: u32, setting: Setting },
    State { title: String, span: u32 },
}

/// A checked layout.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Layout {
    pub title: String,
    pub columns: u32,
    pub instruments: Vec<Instrument>,
}

/// Why a layout is refused: every problem, one a line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the layout {source_name} is refused:\n  {}", .problems.join("\n  "))]
pub struct LayoutError {
    pub source_name: String,
    pub problems: Vec<String>,
}

/// The names a frame field may have: `frame.field` of the contract's frames.
fn frame_field(name: &str) -> Result<Signal, String> {
    if let Some(r) = field_by_name(name) {
        return Ok(Signal { name: name.to_string(), unit: r.info().unit() });
    }
    let frame = name.split_once('.').map(|(f, _)| f).unwrap_or(name);
    match FRAMES.iter().find(|(n, _)| *n == frame) {
        Some((n, fields)) => {
            let names: Vec<&str> = fields.iter().map(|f| f.name).collect();
            Err(format!("`{name}` is not a field of the {n} frame; it has: {}", names.join(", ")))
        }
        None => {
            let frames: Vec<&str> = FRAMES.iter().map(|(n, _)| *n).collect();
            Err(format!(
                "`{name}` is not a frame field: a signal is FRAME.FIELD with FRAME one of {} (`launch a2l` lists every field)",
                frames.join(", ")
            ))
        }
    }
}

/// The unit of a characteristic, from its name's suffix (`_radps` -> rad/s).
fn unit_of(param: &str) -> String {
    bus::unit_of(param).unwrap_or("?").to_string()
}

fn setting(name: &str, r: &RawInstrument, chars: &[Characteristic]) -> Result<Setting, String> {
    let Some(c) = chars.iter().find(|c| c.full_name() == name) else {
        let names: Vec<String> = chars.iter().map(Characteristic::full_name).collect();
        return Err(if names.is_empty() {
            format!("`{name}`: this network has no calibratable parameters")
        } else {
            format!("`{name}` is not a characteristic of this network; there are: {}", names.join(", "))
        });
    };
    // a range open at its low end starts a thousandth above it
    let low = if c.min_exclusive { c.min + (c.max - c.min) * 1e-3 } else { c.min };
    let (min, max) = (r.min.unwrap_or(low), r.max.unwrap_or(c.max));
    if !c.allows(min) || !c.allows(max) || min >= max {
        return Err(format!(
            "`{name}`: min {min} and max {max} must be finite, min < max, within its range {}",
            c.range()
        ));
    }
    Ok(Setting {
        name: name.to_string(),
        unit: unit_of(&c.param),
        min,
        max,
        range: c.range(),
        value: c.value,
        doc: c.doc.clone(),
    })
}

/// The fields an instrument of kind `kind` may not have (set ones are refused).
fn stray(r: &RawInstrument, allowed: &[&str]) -> Vec<&'static str> {
    let set = [
        ("signals", r.signals.is_some()),
        ("signal", r.signal.is_some()),
        ("window_s", r.window_s.is_some()),
        ("decimals", r.decimals.is_some()),
        ("limits", r.limits.is_some()),
        ("characteristic", r.characteristic.is_some()),
        ("min", r.min.is_some()),
        ("max", r.max.is_some()),
        ("step", r.step.is_some()),
    ];
    set.into_iter().filter(|(n, on)| *on && !allowed.contains(n)).map(|(n, _)| n).collect()
}

fn instrument(r: &RawInstrument, window_s: f64, chars: &[Characteristic]) -> Result<Instrument, String> {
    let span = r.span.unwrap_or(1);
    let allowed: &[&str] = match r.kind.as_str() {
        "plotter" => &["signals", "window_s"],
        "display" => &["signal", "decimals", "limits"],
        "slider" => &["characteristic", "min", "max", "step"],
        "input" => &["characteristic"],
        "state" => &[],
        other => {
            return Err(format!("kind `{other}` is not an instrument: plotter, display, slider, input or state"));
        }
    };
    let extra = stray(r, allowed);
    if !extra.is_empty() {
        return Err(format!("a {} takes no {} (it takes: {})", r.kind, extra.join(", "), allowed.join(", ")));
    }
    let need = |v: &Option<String>, what: &str| v.clone().ok_or_else(|| format!("a {} needs `{what}`", r.kind));
    let title = |default: &str| r.title.clone().unwrap_or_else(|| default.to_string());
    Ok(match r.kind.as_str() {
        "plotter" => {
            let names = r.signals.clone().unwrap_or_default();
            if names.is_empty() || names.len() > MAX_SIGNALS {
                return Err(format!("a plotter needs `signals`, 1 to {MAX_SIGNALS} of them"));
            }
            let signals = names.iter().map(|n| frame_field(n)).collect::<Result<Vec<_>, _>>()?;
            let w = r.window_s.unwrap_or(window_s);
            if !(WINDOW_S.0..=WINDOW_S.1).contains(&w) {
                return Err(format!("window_s = {w}: a window is {} to {} s", WINDOW_S.0, WINDOW_S.1));
            }
            Instrument::Plotter { title: title(&names.join(", ")), span, signals, window_s: w }
        }
        "display" => {
            let signal = frame_field(&need(&r.signal, "signal")?)?;
            let decimals = r.decimals.unwrap_or(2);
            if decimals > 12 {
                return Err(format!("decimals = {decimals}: at most 12"));
            }
            if let Some([lo, hi]) = r.limits
                && !(lo.is_finite() && hi.is_finite() && lo < hi)
            {
                return Err(format!("limits = [{lo}, {hi}]: two finite numbers, the low one first"));
            }
            Instrument::Display { title: title(&signal.name), span, signal, decimals, limits: r.limits }
        }
        "slider" => {
            let s = setting(&need(&r.characteristic, "characteristic")?, r, chars)?;
            let step = r.step.unwrap_or((s.max - s.min) / 1000.0);
            if !(step.is_finite() && step > 0.0) {
                return Err(format!("step = {step}: a positive number"));
            }
            Instrument::Slider { title: title(&s.name), span, setting: s, step }
        }
        "input" => {
            let s = setting(&need(&r.characteristic, "characteristic")?, r, chars)?;
            Instrument::Input { title: title(&s.name), span, setting: s }
        }
        _ => Instrument::State { title: title("run"), span },
    })
}

impl Layout {
    /// The shipped layout for a network with characteristics `chars`: its
    /// sliders and input fields of characteristics the network does not
    /// have (a unit swapped for another build) are left out.
    pub fn default_for(chars: &[Characteristic]) -> Result<Layout, LayoutError> {
        let mut raw: RawLayout = toml::from_str(DEFAULT)
            .map_err(|e| LayoutError { source_name: "(built in)".into(), problems: vec![e.to_string()] })?;
        raw.instrument.retain(|r| r.characteristic.as_ref().is_none_or(|n| chars.iter().any(|c| c.full_name() == *n)));
        Layout::check(raw, "(built in)", chars)
    }

    /// Parses and checks `text` (named `source_name` in errors) against the
    /// network's frame fields and its characteristics `chars`.
    pub fn parse(text: &str, source_name: &str, chars: &[Characteristic]) -> Result<Layout, LayoutError> {
        let raw: RawLayout = toml::from_str(text).map_err(|e| LayoutError {
            source_name: source_name.to_string(),
            problems: vec![e.to_string().trim().to_string()],
        })?;
        Layout::check(raw, source_name, chars)
    }

    fn check(raw: RawLayout, source_name: &str, chars: &[Characteristic]) -> Result<Layout, LayoutError> {
        let mut problems = Vec::new();
        if !(1..=12).contains(&raw.columns) {
            problems.push(format!("columns = {}: 1 to 12", raw.columns));
        }
        if raw.instrument.is_empty() || raw.instrument.len() > MAX_INSTRUMENTS {
            problems.push(format!("1 to {MAX_INSTRUMENTS} [[instrument]] tables, not {}", raw.instrument.len()));
        }
        let mut instruments = Vec::new();
        for (i, r) in raw.instrument.iter().enumerate() {
            let span = r.span.unwrap_or(1);
            if span == 0 || span > raw.columns {
                problems.push(format!(
                    "instrument {} ({}): span = {span}: 1 to columns ({})",
                    i + 1,
                    r.kind,
                    raw.columns
                ));
            }
            match instrument(r, raw.window_s, chars) {
                Ok(x) => instruments.push(x),
                Err(e) => problems.push(format!("instrument {} ({}): {e}", i + 1, r.kind)),
            }
        }
        if !problems.is_empty() {
            return Err(LayoutError { source_name: source_name.to_string(), problems });
        }
        Ok(Layout { title: raw.title, columns: raw.columns, instruments })
    }

    /// The frame fields it shows, each once, in order.
    pub fn signals(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        let mut add = |s: &Signal| {
            if !out.contains(&s.name) {
                out.push(s.name.clone());
            }
        };
        for i in &self.instruments {
            match i {
                Instrument::Plotter { signals, .. } => signals.iter().for_each(&mut add),
                Instrument::Display { signal, .. } => add(signal),
                _ => {}
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(name: &'static str, min: f64, max: f64) -> bus::ParamSpec {
        bus::ParamSpec { name, min, max, min_exclusive: true, doc: "" }
    }

    fn chars() -> Vec<Characteristic> {
        vec![Characteristic::new(bus::UnitId::Mg1Ecu, 0, &param("speed_bandwidth_radps", 0.0, 300.0), 12.0)]
    }

    #[test]
    fn the_default_layout_names_the_networks_signals() {
        let mut all = chars();
        all.push(Characteristic::new(bus::UnitId::Mg2Ecu, 0, &param("torque_trim_gain_per_s", 0.0, 1000.0), 1.0));
        let l = Layout::parse(DEFAULT, "layouts/default.toml", &all).unwrap();
        assert!(l.signals().contains(&"sensors.vehicle_speed_mps".to_string()));
        assert!(l.instruments.iter().any(|i| matches!(i, Instrument::Slider { .. })));
    }

    #[test]
    fn unknown_names_are_refused_with_the_names_that_exist() {
        let text = r#"
            [[instrument]]
            kind = "plotter"
            signals = ["sensors.vehicle_sped_mps"]
            [[instrument]]
            kind = "slider"
            characteristic = "mg1_ecu.speed_bandwith_radps"
            [[instrument]]
            kind = "display"
            signal = "wheels.speed"
            [[instrument]]
            kind = "gauge"
        "#;
        let e = Layout::parse(text, "bad.toml", &chars()).unwrap_err();
        assert_eq!(e.problems.len(), 4, "{e}");
        assert!(e.problems[0].contains("vehicle_speed_mps"), "{}", e.problems[0]);
        assert!(e.problems[1].contains("there are: mg1_ecu.speed_bandwidth_radps"), "{}", e.problems[1]);
        assert!(e.problems[2].contains("sensors, driver"), "{}", e.problems[2]);
        assert!(e.problems[3].contains("plotter, display"), "{}", e.problems[3]);
    }

    #[test]
    fn ranges_and_fields_are_checked() {
        let slider = |extra: &str| {
            format!("[[instrument]]\nkind = \"slider\"\ncharacteristic = \"mg1_ecu.speed_bandwidth_radps\"\n{extra}")
        };
        assert!(Layout::parse(&slider("min = 1\nmax = 50"), "l", &chars()).is_ok());
        let e = Layout::parse(&slider("max = 500"), "l", &chars()).unwrap_err();
        assert!(e.problems[0].contains("within its range"), "{e}");
        let e = Layout::parse(&slider("signal = \"sensors.tick\""), "l", &chars()).unwrap_err();
        assert!(e.problems[0].contains("takes no signal"), "{e}");
        let e = Layout::parse("columns = 2\n[[instrument]]\nkind = \"state\"\nspan = 3", "l", &chars()).unwrap_err();
        assert!(e.problems[0].contains("span = 3"), "{e}");
        let e = Layout::parse("colums = 2", "l", &chars()).unwrap_err();
        assert!(e.to_string().contains("colums"), "{e}");
    }
}
