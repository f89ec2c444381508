//! The run cut into spans of ticks whose rows the plant handed to the slave
//! (a master connected), with a DAQ running or not, and spans it did not,
//! each timed by the plant's own clock from tick 0: a DAQ's share of a
//! run, seen from where the time goes (`launch bench network --xcp`
//! compares the spans with a DAQ against those without a master within
//! one run).

use std::time::Instant;

/// Spans kept at most (a master that comes and goes all day, or a hostile
/// one): the spans then end at the tick the last one closed.
const MAX_SPANS: usize = 10_000;

/// Ticks `from_tick..to_tick`, from `from_s` to `to_s` of wall time after
/// tick 0 began; `handed`: their rows went to the slave; `daq`: and a DAQ
/// list ran.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    pub from_tick: u64,
    pub to_tick: u64,
    pub from_s: f64,
    pub to_s: f64,
    pub handed: bool,
    pub daq: bool,
}

/// What a span is: handed, DAQ.
type Kind = (bool, bool);

/// The spans so far: a clock read at tick 0 and at each change, none
/// between.
#[derive(Debug, Default)]
pub(crate) struct Spans {
    t0: Option<Instant>,
    done: Vec<Span>,
    /// The open span: its first tick, its start, its kind.
    open: Option<(u64, f64, Kind)>,
    /// The tick after the last one seen.
    next_tick: u64,
}

impl Spans {
    /// Tick `k`, handed to the slave or not, with a DAQ running or not.
    pub(crate) fn tick(&mut self, k: u64, handed: bool, daq: bool) {
        let kind = (handed, daq);
        if self.done.len() >= MAX_SPANS {
            return;
        }
        self.next_tick = k + 1;
        match self.open {
            Some((_, _, was)) if was == kind => {}
            _ => {
                let now = self.seconds();
                self.close(k, now);
                if self.done.len() < MAX_SPANS {
                    self.open = Some((k, now, kind));
                }
            }
        }
    }

    /// Closes the open span at the run's end (now): every span, in order.
    pub(crate) fn end(&mut self) -> Vec<Span> {
        let now = self.seconds();
        self.close(self.next_tick, now);
        std::mem::take(&mut self.done)
    }

    fn close(&mut self, to_tick: u64, to_s: f64) {
        if let Some((from_tick, from_s, (handed, daq))) = self.open.take() {
            self.done.push(Span { from_tick, to_tick, from_s, to_s, handed, daq });
        }
    }

    /// Seconds since the first tick (0 at it).
    fn seconds(&mut self) -> f64 {
        match self.t0 {
            Some(t0) => t0.elapsed().as_secs_f64(),
            None => {
                self.t0 = Some(Instant::now());
                0.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spans_alternate_and_cover_every_tick_once_in_order() {
        let mut s = Spans::default();
        let handed = |k: u64| (10..25).contains(&k) || (40..41).contains(&k) || k >= 90;
        let daq = |k: u64| (12..20).contains(&k) || k >= 95;
        for k in 0..100 {
            s.tick(k, handed(k), daq(k));
        }
        let spans = s.end();
        let ticks: Vec<(u64, u64, Kind)> = spans.iter().map(|s| (s.from_tick, s.to_tick, (s.handed, s.daq))).collect();
        let (n, h, d) = ((false, false), (true, false), (true, true));
        let want = [
            (0, 10, n),
            (10, 12, h),
            (12, 20, d),
            (20, 25, h),
            (25, 40, n),
            (40, 41, h),
            (41, 90, n),
            (90, 95, h),
            (95, 100, d),
        ];
        assert_eq!(ticks, want);
        assert_eq!(spans[0].from_s, 0.0);
        for w in spans.windows(2) {
            assert_eq!(w[0].to_s, w[1].from_s);
            assert!(w[1].from_s >= w[0].from_s);
        }
    }

    #[test]
    fn a_master_that_comes_and_goes_all_day_leaves_at_most_max_spans() {
        let mut s = Spans::default();
        for k in 0..3 * MAX_SPANS as u64 {
            s.tick(k, k % 2 == 0, false);
        }
        let spans = s.end();
        assert_eq!(spans.len(), MAX_SPANS);
        assert_eq!(spans.last().map(|p| p.to_tick), Some(MAX_SPANS as u64));
    }

    #[test]
    fn a_run_without_ticks_has_no_spans() {
        assert!(Spans::default().end().is_empty());
    }
}
