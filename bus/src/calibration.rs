//! Calibration as events with a tick, the pure part: a parameter change is
//! an event (unit, parameter, value, tick `k`) that the owning unit checks
//! and applies before it steps tick `k`; the plant records every event it
//! sends, so a rerun or a replay with the same events is bit-identical.
//! Events come from a calibration file (at their ticks) or live (XCP, the
//! desk: at the next tick boundary). How they travel is the transport's.

// `ZeroCopySend` is an `unsafe` trait (see `frames`).
#![allow(unsafe_code)]

use std::collections::VecDeque;
use std::sync::mpsc::Receiver;

use serde::{Deserialize, Serialize};

use crate::frames::zero_copy;
use crate::{Controller, ParamSpec, UnitId};

/// A unit started during a run reads this many past events (and so
/// catches up with what was calibrated before it).
pub const HISTORY: usize = 64;
/// A subscriber holds this many events.
pub const BUFFER: usize = 64;
/// The plant sends at most this many events a tick; more wait for the next.
pub const MAX_PER_TICK: usize = 8;
/// Live events taken in ahead of their tick.
const MAX_WAITING: usize = 64;

/// Why a calibration is refused. Each displays as the one line a user sees.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// The event names a parameter number the unit does not have.
    #[error("{unit} has {count} calibratable parameters, not one numbered {index}")]
    NoSuchIndex { unit: String, count: usize, index: usize },
    /// The unit's parameter of that number has another name (another build).
    #[error("{unit}'s parameter {index} is {name}, not the one the calibration names (another build?)")]
    OtherName { unit: String, index: usize, name: String },
    /// The value is outside the parameter's range.
    #[error("{unit}.{param} = {value}: allowed {range}")]
    OutOfRange { unit: String, param: String, value: f64, range: String },
    /// Not a parameter of the run's table.
    #[error("{unit}.{param} is not a calibratable parameter of this network (there are: {known})")]
    Unknown { unit: String, param: String, known: String },
    /// A characteristic of a unit the network does not have.
    #[error("`{0}` is not a unit of the network")]
    NoUnit(String),
    /// The unit cannot set a parameter it listed (a controller's own refusal).
    #[error("{unit} has no calibratable parameter {index}")]
    NotSettable { unit: &'static str, index: usize },
}

/// `unit`'s parameter `param` (named by `name_hash`) is `value` from tick `tick` on.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CalEvent {
    pub tick: u64,
    pub name_hash: u64,
    pub value: f64,
    /// [`UnitId::index`].
    pub unit: u32,
    /// The parameter's index in the unit's [`Controller::params`].
    pub param: u32,
}
zero_copy!(CalEvent, "bus::CalEvent.v1");

/// Checks a calibration of `params[index]` (named by `name_hash`) to
/// `value`: the error says what is wrong (unknown index, another name, out
/// of range).
pub fn check_calibration<'a>(
    unit: &str,
    params: &'a [ParamSpec],
    index: usize,
    name_hash: u64,
    value: f64,
) -> Result<&'a ParamSpec, CalibrationError> {
    let Some(p) = params.get(index) else {
        return Err(CalibrationError::NoSuchIndex { unit: unit.into(), count: params.len(), index });
    };
    if p.name_hash() != name_hash {
        return Err(CalibrationError::OtherName { unit: unit.into(), index, name: p.name.into() });
    }
    if !p.allows(value) {
        return Err(CalibrationError::OutOfRange { unit: unit.into(), param: p.name.into(), value, range: p.range() });
    }
    Ok(p)
}

/// A unit parameter of the run: its range and its value at tick 0 (the
/// run file's `[[characteristic]]`, what XCP, the A2L and the desk offer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Characteristic {
    pub unit: String,
    pub param: String,
    /// Its place in the unit's list.
    pub index: u32,
    pub min: f64,
    pub max: f64,
    #[serde(default)]
    pub min_exclusive: bool,
    pub value: f64,
    #[serde(default)]
    pub doc: String,
}

impl Characteristic {
    pub fn new(unit: UnitId, index: usize, spec: &ParamSpec, value: f64) -> Characteristic {
        Characteristic {
            unit: unit.name().into(),
            param: spec.name.into(),
            index: index as u32,
            min: spec.min,
            max: spec.max,
            min_exclusive: spec.min_exclusive,
            value,
            doc: spec.doc.into(),
        }
    }

    /// A controller's characteristics, with its values now.
    pub fn of<C: Controller>(c: &C) -> Vec<Characteristic> {
        let specs = c.params();
        specs
            .iter()
            .enumerate()
            .map(|(i, s)| Characteristic::new(C::UNIT, i, s, c.param(i).unwrap_or(f64::NAN)))
            .collect()
    }

    /// `unit.param`.
    pub fn full_name(&self) -> String {
        format!("{}.{}", self.unit, self.param)
    }

    pub fn allows(&self, v: f64) -> bool {
        crate::in_range(v, self.min, self.max, self.min_exclusive)
    }

    pub fn range(&self) -> String {
        crate::range_text(self.min, self.max, self.min_exclusive)
    }

    fn unit_id(&self) -> Option<UnitId> {
        UnitId::from_name(&self.unit)
    }
}

/// The run's characteristics, by unit and name.
#[derive(Debug, Clone, Default)]
pub struct CalTable {
    pub items: Vec<Characteristic>,
}

impl CalTable {
    pub fn new(items: Vec<Characteristic>) -> CalTable {
        CalTable { items }
    }

    pub fn find(&self, unit: &str, param: &str) -> Option<&Characteristic> {
        self.items.iter().find(|c| c.unit == unit && c.param == param)
    }

    /// The event setting `unit.param` to `value` from `tick`; the error says
    /// what is wrong (an unknown unit or parameter, naming those there are;
    /// out of range).
    pub fn event(&self, unit: &str, param: &str, value: f64, tick: u64) -> Result<CalEvent, CalibrationError> {
        let Some(c) = self.find(unit, param) else {
            let names: Vec<String> = self.items.iter().map(Characteristic::full_name).collect();
            return Err(CalibrationError::Unknown { unit: unit.into(), param: param.into(), known: names.join(", ") });
        };
        self.checked(c, value, tick)
    }

    /// The event setting `c` to `value` from `tick`; an error if out of range.
    pub fn checked(&self, c: &Characteristic, value: f64, tick: u64) -> Result<CalEvent, CalibrationError> {
        if !c.allows(value) {
            return Err(CalibrationError::OutOfRange {
                unit: c.unit.clone(),
                param: c.param.clone(),
                value,
                range: c.range(),
            });
        }
        let unit = c.unit_id().ok_or_else(|| CalibrationError::NoUnit(c.unit.clone()))?;
        Ok(CalEvent { tick, name_hash: crate::name_hash(&c.param), value, unit: unit.index() as u32, param: c.index })
    }

    /// An event that came from outside (a view's calibration): it must name
    /// one of the table's characteristics, by unit, index and name, with a
    /// value in its range.
    pub fn check_event(&self, e: &CalEvent) -> Result<&Characteristic, CalibrationError> {
        let unit = UnitId::ALL.get(e.unit as usize).map(|u| u.name()).unwrap_or("?");
        let Some(c) = self.items.iter().find(|c| c.unit == unit && c.index == e.param) else {
            return Err(CalibrationError::NoSuchIndex {
                unit: unit.into(),
                count: self.items.iter().filter(|c| c.unit == unit).count(),
                index: e.param as usize,
            });
        };
        if crate::name_hash(&c.param) != e.name_hash {
            let (index, name) = (e.param as usize, c.param.clone());
            return Err(CalibrationError::OtherName { unit: unit.into(), index, name });
        }
        self.checked(c, e.value, e.tick)?;
        Ok(c)
    }

    /// The unit and parameter an event names (from the table).
    pub fn names(&self, e: &CalEvent) -> (&'static str, String) {
        let unit = UnitId::ALL.get(e.unit as usize).map(|u| u.name()).unwrap_or("?");
        let param = self
            .items
            .iter()
            .find(|c| c.unit == unit && c.index == e.param)
            .map(|c| c.param.clone())
            .unwrap_or_else(|| format!("#{}", e.param));
        (unit, param)
    }
}

/// The plant's calibration events: those planned (a calibration file's, at
/// their ticks) and those that come live (XCP's, at the next boundary).
#[derive(Debug, Default)]
pub struct Schedule {
    planned: VecDeque<CalEvent>,
    live: Option<Receiver<CalEvent>>,
    waiting: VecDeque<CalEvent>,
}

impl Schedule {
    /// `planned` in tick order.
    pub fn new(mut planned: Vec<CalEvent>, live: Option<Receiver<CalEvent>>) -> Schedule {
        planned.sort_by_key(|e| e.tick);
        Schedule { planned: planned.into(), live, waiting: VecDeque::new() }
    }

    /// Nothing planned, nothing can come.
    pub fn is_idle(&self) -> bool {
        self.planned.is_empty() && self.live.is_none() && self.waiting.is_empty()
    }

    /// A live event that came another way (a view's, through the
    /// transport), to apply at the next boundary; `false` (and dropped)
    /// when [`MAX_WAITING`] are already waiting.
    pub fn push_live(&mut self, e: CalEvent) -> bool {
        if self.waiting.len() >= MAX_WAITING {
            return false;
        }
        self.waiting.push_back(e);
        true
    }

    /// The events to apply at tick `k` (at most [`MAX_PER_TICK`], each
    /// stamped `k`) into `out` (cleared first).
    pub fn due(&mut self, k: u64, out: &mut Vec<CalEvent>) {
        out.clear();
        while self.planned.front().is_some_and(|e| e.tick <= k) {
            if let Some(e) = self.planned.pop_front() {
                self.waiting.push_back(e);
            }
        }
        if let Some(rx) = &self.live {
            // live ones wait in their channel (bounded: its sender is told
            // to wait) until there is room
            while self.waiting.len() < MAX_WAITING
                && let Ok(e) = rx.try_recv()
            {
                self.waiting.push_back(e);
            }
        }
        while out.len() < MAX_PER_TICK
            && let Some(e) = self.waiting.pop_front()
        {
            out.push(CalEvent { tick: k, ..e });
        }
    }
}

/// A unit's side: applies the events for it whose tick has come, after
/// checking them against its own list; keeps the later ones.
pub fn apply<C: Controller>(ctl: &mut C, events: &mut Vec<CalEvent>, k: u64) -> Result<usize, CalibrationError> {
    let mut applied = 0;
    let mut keep = Vec::new();
    for e in events.drain(..) {
        if e.unit as usize != C::UNIT.index() {
            continue;
        }
        if e.tick > k {
            keep.push(e);
            continue;
        }
        let name = C::UNIT.name();
        let p = check_calibration(name, ctl.params(), e.param as usize, e.name_hash, e.value)?;
        tracing::info!("tick {k}: {name}.{} = {} (calibration of tick {})", p.name, e.value, e.tick);
        ctl.calibrate(e.param as usize, e.value)?;
        applied += 1;
    }
    *events = keep;
    Ok(applied)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> CalTable {
        let spec = ParamSpec { name: "speed_bandwidth_radps", min: 0.0, max: 300.0, min_exclusive: true, doc: "" };
        CalTable::new(vec![Characteristic::new(UnitId::Mg1Ecu, 0, &spec, 40.0)])
    }

    #[test]
    fn entries_become_checked_events_and_back() {
        let t = table();
        let ev = t.event("mg1_ecu", "speed_bandwidth_radps", 80.0, 7).unwrap();
        assert_eq!((ev.tick, ev.unit, ev.param, ev.value), (7, 4, 0, 80.0));
        assert_eq!(t.names(&ev), ("mg1_ecu", "speed_bandwidth_radps".to_string()));
        let low = t.event("mg1_ecu", "speed_bandwidth_radps", 0.0, 7).unwrap_err().to_string();
        assert!(low.contains("allowed above 0 to 300"), "{low}");
        let unknown = t.event("mg1_ecu", "nope", 1.0, 7).unwrap_err().to_string();
        assert!(unknown.contains("there are: mg1_ecu.speed_bandwidth_radps"), "{unknown}");
    }

    #[test]
    fn the_schedule_stamps_events_with_their_tick_and_caps_each_tick() {
        let ev = |tick| CalEvent { tick, ..CalEvent::default() };
        let (tx, rx) = std::sync::mpsc::channel();
        let mut s = Schedule::new(vec![ev(5), ev(2)], Some(rx));
        let mut out = Vec::new();
        s.due(1, &mut out);
        assert!(out.is_empty());
        s.due(2, &mut out);
        assert_eq!(out.iter().map(|e| e.tick).collect::<Vec<_>>(), vec![2]);
        for _ in 0..MAX_PER_TICK + 1 {
            tx.send(ev(0)).unwrap();
        }
        s.due(3, &mut out);
        assert_eq!(out.len(), MAX_PER_TICK);
        assert!(out.iter().all(|e| e.tick == 3));
        s.due(5, &mut out);
        assert_eq!(out.iter().map(|e| e.tick).collect::<Vec<_>>(), vec![5, 5]);
    }

    const P: &[ParamSpec] = &[
        ParamSpec { name: "gain_per_s", min: 0.0, max: 10.0, min_exclusive: true, doc: "a gain" },
        ParamSpec { name: "share_frac", min: 0.0, max: 1.0, min_exclusive: false, doc: "a share" },
    ];

    #[test]
    fn a_calibration_is_checked_against_the_units_own_list() {
        let msg = |r: Result<&ParamSpec, CalibrationError>| r.unwrap_err().to_string();
        assert!(check_calibration("u", P, 1, P[1].name_hash(), 0.5).is_ok());
        assert!(msg(check_calibration("u", P, 2, P[1].name_hash(), 0.5)).contains("numbered 2"));
        assert!(msg(check_calibration("u", P, 0, P[1].name_hash(), 0.5)).contains("another build"));
        assert!(msg(check_calibration("u", P, 1, P[1].name_hash(), 2.0)).contains("allowed 0 to 1"));
    }
}
