//! What the desk plots from: each signal's values by tick (live: every
//! tick of the last minutes; after the run: the record's rows), and the
//! per-pixel envelopes a plotter draws. An envelope column holds the
//! minimum and maximum of every value in its ticks, so a one-tick spike is
//! in its column however many ticks a pixel covers.

use std::collections::VecDeque;

use serde::Serialize;

/// A signal's values at ticks `first_tick + i * step_ticks`; a tick the
/// desk did not get holds NaN.
#[derive(Debug, Clone)]
pub struct Series {
    first_tick: u64,
    step_ticks: u64,
    values: VecDeque<f64>,
    /// The most values kept (the oldest go).
    capacity: usize,
}

/// A plotter's columns over ticks `t0..t1`: column `i` covers ticks
/// `t0 + floor(i * (t1 - t0) / n)` up to (not including) the next
/// column's first; its `min` and `max` are null where it has no value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Envelope {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

/// The first tick of column `i` of `n` over `t0..t1` (the page and the tests use the same).
pub fn column_start(t0: u64, t1: u64, n: usize, i: usize) -> u64 {
    t0 + ((t1 - t0) as u128 * i as u128 / n.max(1) as u128) as u64
}

impl Series {
    pub fn new(step_ticks: u64, capacity: usize) -> Series {
        Series { first_tick: 0, step_ticks: step_ticks.max(1), values: VecDeque::new(), capacity: capacity.max(1) }
    }

    /// The value of tick `tick` (ticks in order; a gap fills with NaN, an
    /// earlier tick than the last is ignored).
    pub fn push(&mut self, tick: u64, v: f64) {
        if tick == self.end_tick() && self.values.len() < self.capacity && !self.values.is_empty() {
            self.values.push_back(v);
            return;
        }
        if self.values.is_empty() {
            self.first_tick = tick;
            self.values.push_back(v);
            return;
        }
        let next = self.end_tick();
        if tick < next {
            return;
        }
        let gap = ((tick - next) / self.step_ticks) as usize;
        // a gap longer than what is kept empties it
        if gap >= self.capacity {
            self.values.clear();
            self.first_tick = tick;
        } else {
            self.values.extend(std::iter::repeat_n(f64::NAN, gap));
        }
        self.values.push_back(v);
        let over = self.values.len().saturating_sub(self.capacity);
        if over > 0 {
            self.values.drain(..over);
            self.first_tick += over as u64 * self.step_ticks;
        }
    }

    /// The tick after the last one held.
    pub fn end_tick(&self) -> u64 {
        self.first_tick + self.values.len() as u64 * self.step_ticks
    }

    pub fn first_tick(&self) -> u64 {
        self.first_tick
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The last value and its tick.
    pub fn last(&self) -> Option<(u64, f64)> {
        let v = *self.values.back()?;
        Some((self.end_tick() - self.step_ticks, v))
    }

    /// The value held for tick `tick` (the latest row at or before it).
    pub fn at(&self, tick: u64) -> Option<f64> {
        if tick < self.first_tick {
            return None;
        }
        let i = ((tick - self.first_tick) / self.step_ticks) as usize;
        self.values.get(i).copied().filter(|v| !v.is_nan())
    }

    /// The index range of the values in ticks `a..b`.
    fn index_range(&self, a: u64, b: u64) -> (usize, usize) {
        let idx = |t: u64| -> usize {
            if t <= self.first_tick {
                0
            } else {
                (((t - self.first_tick).div_ceil(self.step_ticks)) as usize).min(self.values.len())
            }
        };
        (idx(a), idx(b))
    }

    /// The envelope over ticks `t0..t1` in `n` columns.
    pub fn envelope(&self, t0: u64, t1: u64, n: usize) -> Envelope {
        let mut env = Envelope { min: vec![f64::NAN; n], max: vec![f64::NAN; n] };
        if t1 <= t0 {
            return env;
        }
        for i in 0..n {
            let (a, b) = self.index_range(column_start(t0, t1, n, i), column_start(t0, t1, n, i + 1));
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &v in self.values.range(a..b) {
                // NaN (a tick not got) fails both
                if v < lo {
                    lo = v;
                }
                if v > hi {
                    hi = v;
                }
            }
            if lo <= hi {
                (env.min[i], env.max[i]) = (lo, hi);
            }
        }
        env
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_one_tick_spike_is_in_its_column_at_any_width() {
        let mut s = Series::new(1, 100_000);
        for k in 0..60_000u64 {
            s.push(k, if k == 31_337 { 99.0 } else { (k as f64 * 1e-3).sin() });
        }
        for n in [7, 300, 1000, 60_000] {
            let e = s.envelope(0, 60_000, n);
            let col = (0..n).find(|&i| column_start(0, 60_000, n, i + 1) > 31_337).unwrap();
            assert_eq!(e.max[col], 99.0, "{n} columns");
            assert_eq!(e.max.iter().filter(|&&v| v == 99.0).count(), 1);
            assert!(e.min.iter().all(|v| *v >= -1.0));
        }
    }

    #[test]
    fn gaps_hold_nothing_and_the_oldest_values_go() {
        let mut s = Series::new(1, 10);
        for k in [0, 1, 2, 5, 6] {
            s.push(k, k as f64);
        }
        assert_eq!(s.at(3), None);
        assert_eq!(s.at(5), Some(5.0));
        let e = s.envelope(0, 7, 7);
        assert!(e.min[3].is_nan() && e.min[4].is_nan());
        assert_eq!((e.min[6], e.max[6]), (6.0, 6.0));
        for k in 7..20 {
            s.push(k, k as f64);
        }
        assert_eq!((s.first_tick(), s.end_tick(), s.last()), (10, 20, Some((19, 19.0))));
        s.push(5, 0.0);
        assert_eq!(s.last(), Some((19, 19.0)));
    }

    #[test]
    fn a_raster_holds_each_row_until_the_next() {
        let mut s = Series::new(10, 100);
        for k in (0..100).step_by(10) {
            s.push(k, k as f64);
        }
        assert_eq!(s.at(25), Some(20.0));
        let e = s.envelope(0, 100, 5);
        assert_eq!((e.min[1], e.max[1]), (20.0, 30.0));
    }
}
