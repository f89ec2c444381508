//! What watches a run from inside the plant: every tick's frames go to one
//! list of [`Observer`]s, each with one job (the recorder, the XCP slave,
//! the monitor's snapshots, the latency probe). The plant loop calls them
//! in order once the tick's frames are in, before it steps; what they do
//! never changes what the units see.

use bus::lockstep::RealtimeStats;
use bus::{BusFrames, CalEvent, PerUnit, UnitId};

use crate::NetError;
use crate::settings::PlantProbe;

/// When tick `k`'s frames moved (CLOCK_MONOTONIC, ns), taken on the ticks
/// an observer asks for ([`Observer::wants_timing`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Timing {
    /// The bus frame went out (just before it was published).
    pub bus_out_ns: u64,
    /// Each controller's frame came in (0: not in).
    pub in_ns: PerUnit<u64>,
    /// The last frame the plant waited for came in (0: the tick ended without it).
    pub all_in_ns: u64,
}

impl Timing {
    /// A controller's answer, ns after the bus frame (0: not in).
    pub fn response_ns(&self, u: UnitId) -> u32 {
        match self.in_ns[u] {
            0 => 0,
            t => t.saturating_sub(self.bus_out_ns).min(u32::MAX as u64) as u32,
        }
    }
}

/// One tick as the observers see it.
#[derive(Debug, Clone, Copy)]
pub struct Tick<'a> {
    pub k: u64,
    /// The frames of tick `k` (`Sensors(k)` and the controllers' frames of
    /// `k`), as the plant applies them.
    pub row: &'a BusFrames,
    /// The calibration events applied from tick `k`.
    pub calibrations: &'a [CalEvent],
    /// Controller frame fields a CAN client set in `row` (`launch run --can-server`).
    pub overrides: &'a [crate::messages::FrameOverride],
    /// Paced at 1 kHz of wall clock.
    pub realtime: bool,
    /// Real time: the account of misses, losses and events so far.
    pub account: Option<&'a RealtimeStats>,
    /// When the frames moved, if an observer asked for this tick's.
    pub timing: Option<&'a Timing>,
}

/// Watches every tick of a run from inside the plant.
pub trait Observer {
    /// Before tick 0, once every unit is in: may hold the start (until a
    /// client is ready). `terminating` says whether the run is being stopped.
    fn before_start(&mut self, _terminating: &dyn Fn() -> bool) -> Result<(), NetError> {
        Ok(())
    }

    /// Whether it wants tick `k`'s [`Timing`] (taken only when one does).
    fn wants_timing(&self, _k: u64) -> bool {
        false
    }

    /// Tick `k`, once its frames are in, before the plant steps it. In
    /// lockstep it may wait (never drop); in real time it never waits. An
    /// error ends the run.
    fn tick(&mut self, t: &Tick<'_>) -> Result<(), NetError>;

    /// The run is over (or ending early); `last` holds its last tick's frames.
    fn finish(&mut self, _last: &BusFrames) {}
}

/// The latency probe: timestamps of the first ticks, for `launch bench latency`.
#[derive(Debug)]
pub(crate) struct Probe {
    ticks: u64,
    pub probe: PlantProbe,
}

impl Probe {
    /// Room for `n` ticks' timestamps.
    pub fn new(n: u64) -> Probe {
        let n_us = n as usize;
        let probe = PlantProbe {
            bus_out_ns: Vec::with_capacity(n_us),
            in_ns: std::array::from_fn(|_| Vec::with_capacity(n_us)),
            all_in_ns: Vec::with_capacity(n_us),
        };
        Probe { ticks: n, probe }
    }
}

impl Observer for Probe {
    fn wants_timing(&self, k: u64) -> bool {
        k < self.ticks
    }

    fn tick(&mut self, t: &Tick<'_>) -> Result<(), NetError> {
        let Some(timing) = t.timing.filter(|_| t.k < self.ticks) else { return Ok(()) };
        let p = &mut self.probe;
        p.bus_out_ns.push(timing.bus_out_ns);
        for ((_, &at), slot) in timing.in_ns.iter().zip(p.in_ns.iter_mut()) {
            if at != 0 {
                slot.push(at);
            }
        }
        if timing.all_in_ns != 0 {
            p.all_in_ns.push(timing.all_in_ns);
        }
        Ok(())
    }
}
