//! The run cut into spans of ticks whose rows the plant handed to the slave
//! (a master connected) and spans it did not, each timed by the plant's
//! own clock from tick 0: a DAQ's share of a run, seen from where the
//! time goes (`launch bench network --xcp` compares the two kinds of span
//! within one run).

use std::time::Instant;

/// Spans kept at most (a master that comes and goes all day, or a hostile
/// one): the spans then end at the tick the last one closed.
const MAX_SPANS: usize = 10_000;

/// Ticks `from_tick..to_tick`, from `from_s` to `to_s` of wall time after
/// tick 0 began; `handed`: their rows went to the slave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    pub from_tick: u64,
    pub to_tick: u64,
    pub from_s: f64,
    pub to_s: f64,
    pub handed: bool,
}

/// The spans so far: a clock read at tick 0 and at each change, none
/// between.
#[derive(Debug, Default)]
pub(crate) struct Spans {
    t0: Option<Instant>,
    done: Vec<Span>,
    /// The open span: its first tick, its start, whether it is handed.
    open: Option<(u64, f64, bool)>,
    /// The tick after the last one seen.
    next_tick: u64,
}

impl Spans {
    /// Tick `k`, handed to the slave or not.
    pub(crate) fn tick(&mut self, k: u64, handed: bool) {
        if self.done.len() >= MAX_SPANS {
            return;
        }
        self.next_tick = k + 1;
        match self.open {
            Some((_, _, was)) if was == handed => {}
            _ => {
                let now = self.seconds();
                self.close(k, now);
                if self.done.len() < MAX_SPANS {
                    self.open = Some((k, now, handed));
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
        if let Some((from_tick, from_s, handed)) = self.open.take() {
            self.done.push(Span { from_tick, to_tick, from_s, to_s, handed });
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
        for k in 0..100 {
            s.tick(k, handed(k));
        }
        let spans = s.end();
        let ticks: Vec<(u64, u64, bool)> = spans.iter().map(|s| (s.from_tick, s.to_tick, s.handed)).collect();
        assert_eq!(
            ticks,
            [(0, 10, false), (10, 25, true), (25, 40, false), (40, 41, true), (41, 90, false), (90, 100, true)]
        );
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
            s.tick(k, k % 2 == 0);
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
