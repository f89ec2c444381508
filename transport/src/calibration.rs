//! Calibration as events with a tick. A parameter change is an event
//! (unit, parameter, value, tick `k`) that the plant sends on the
//! `calibrate` service just before the bus frame of `k`; the owning unit
//! checks it and applies it before it steps tick `k`. The plant records
//! every event it sends, so a rerun or a replay with the same events is
//! bit-identical. Events come from a calibration file (at their ticks) or
//! live from XCP (at the next tick boundary).

// iceoryx2's `ZeroCopySend` derive emits an `unsafe impl`: `CalEvent` is
// `#[repr(C)]` plain data, which is what the trait requires.
#![allow(unsafe_code)]

use std::collections::VecDeque;
use std::sync::mpsc::Receiver;

use bus::{Controller, ParamSpec, UnitId, check_calibration};
use iceoryx2::prelude::ZeroCopySend;
use input::calibration::CalEntry;
use serde::{Deserialize, Serialize};

/// A unit started during a run reads this many past events (and so
/// catches up with what was calibrated before it).
pub const HISTORY: usize = 64;
/// A subscriber holds this many events.
pub const BUFFER: usize = 64;
/// The plant sends at most this many events a tick; more wait for the next.
pub const MAX_PER_TICK: usize = 8;
/// Live events taken in ahead of their tick.
const MAX_WAITING: usize = 64;

/// `unit`'s parameter `param` (named by `name_hash`) is `value` from tick `tick` on.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("transport::CalEvent.v1")]
pub struct CalEvent {
    pub tick: u64,
    pub name_hash: u64,
    pub value: f64,
    /// [`UnitId::index`].
    pub unit: u32,
    /// The parameter's index in the unit's [`Controller::params`].
    pub param: u32,
}

/// A unit parameter of the run: its range and its value at tick 0 (the
/// run file's `[[characteristic]]`, what XCP and the A2L offer).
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
        bus::in_range(v, self.min, self.max, self.min_exclusive)
    }

    pub fn range(&self) -> String {
        bus::range_text(self.min, self.max, self.min_exclusive)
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

    /// The event a calibration entry stands for; `Err` says what is wrong
    /// (an unknown unit or parameter, naming those there are; out of range).
    pub fn event(&self, e: &CalEntry) -> Result<CalEvent, String> {
        let Some(c) = self.find(&e.unit, &e.param) else {
            let names: Vec<String> = self.items.iter().map(Characteristic::full_name).collect();
            return Err(format!(
                "{}.{} is not a calibratable parameter of this network (there are: {})",
                e.unit,
                e.param,
                names.join(", ")
            ));
        };
        self.checked(c, e.value, e.tick)
    }

    /// The event setting `c` to `value` from `tick`; `Err` if out of range.
    pub fn checked(&self, c: &Characteristic, value: f64, tick: u64) -> Result<CalEvent, String> {
        if !c.allows(value) {
            return Err(format!("{} = {value}: allowed {}", c.full_name(), c.range()));
        }
        let unit = c.unit_id().ok_or_else(|| format!("`{}` is not a unit of the network", c.unit))?;
        Ok(CalEvent { tick, name_hash: bus::name_hash(&c.param), value, unit: unit.index() as u32, param: c.index })
    }

    /// The entry an event stands for (names from the table).
    pub fn entry(&self, e: &CalEvent) -> CalEntry {
        let unit = UnitId::ALL.get(e.unit as usize).map(|u| u.name()).unwrap_or("?");
        let param = self
            .items
            .iter()
            .find(|c| c.unit == unit && c.index == e.param)
            .map(|c| c.param.clone())
            .unwrap_or_else(|| format!("#{}", e.param));
        CalEntry { tick: e.tick, unit: unit.into(), param, value: e.value }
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
/// checking them against its own list.
pub fn apply<C: Controller>(ctl: &mut C, events: &mut Vec<CalEvent>, k: u64) -> Result<usize, String> {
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
        let e = CalEntry { tick: 7, unit: "mg1_ecu".into(), param: "speed_bandwidth_radps".into(), value: 80.0 };
        let ev = t.event(&e).unwrap();
        assert_eq!((ev.tick, ev.unit, ev.param, ev.value), (7, 4, 0, 80.0));
        assert_eq!(t.entry(&ev), e);
        assert!(t.event(&CalEntry { value: 0.0, ..e.clone() }).unwrap_err().contains("allowed above 0 to 300"));
        let unknown = t.event(&CalEntry { param: "nope".into(), ..e }).unwrap_err();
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
}
