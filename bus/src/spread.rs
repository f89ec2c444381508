//! The distribution of a set of durations (or any non-negative integers),
//! the one quantile implementation of the project: the real-time account's
//! lateness and response times, and the latency benchmark's percentiles.

/// The distribution of a run's durations (ns), kept in a fixed number of
/// log-linear buckets (256 per octave: within 0.4 %), so that a run of any
/// length holds it in the same memory (about 117 KiB); the maximum and the
/// latest value exactly.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Spread {
    counts: Vec<u64>,
    n: u64,
    max: u64,
    last: u64,
}

const SUB_BITS: u32 = 8;
const SUB: u64 = 1 << SUB_BITS;

impl Spread {
    fn bucket(v: u64) -> usize {
        if v < SUB {
            return v as usize;
        }
        let e = 63 - v.leading_zeros();
        let sub = (v >> (e - SUB_BITS)) & (SUB - 1);
        (SUB + (e - SUB_BITS) as u64 * SUB + sub) as usize
    }

    /// The largest value of bucket `i`.
    fn upper(i: usize) -> u64 {
        let i = i as u64;
        if i < SUB {
            return i;
        }
        let (e, sub) = ((i - SUB) / SUB + SUB_BITS as u64, (i - SUB) % SUB);
        let edge = ((SUB + sub + 1) as u128) << (e - SUB_BITS as u64);
        u64::try_from(edge - 1).unwrap_or(u64::MAX)
    }

    /// The distribution of `values`.
    pub fn of(values: impl IntoIterator<Item = u64>) -> Spread {
        let mut s = Spread::default();
        values.into_iter().for_each(|v| s.record(v));
        s
    }

    pub fn record(&mut self, v: u64) {
        if self.counts.is_empty() {
            self.counts = vec![0; Spread::bucket(u64::MAX) + 1];
        }
        self.counts[Spread::bucket(v)] += 1;
        self.n += 1;
        self.max = self.max.max(v);
        self.last = v;
    }

    /// How many values.
    pub fn len(&self) -> u64 {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The latest value (0 before any).
    pub fn last(&self) -> Option<u64> {
        (self.n > 0).then_some(self.last)
    }

    /// The exact maximum (0 for none).
    pub fn max(&self) -> u64 {
        self.max
    }

    /// `n` more values `v`.
    pub fn record_n(&mut self, v: u64, n: u64) {
        if n == 0 {
            return;
        }
        self.record(v);
        self.counts[Spread::bucket(v)] += n - 1;
        self.n += n - 1;
    }

    /// Adds every value of `other` (exactly: the same buckets).
    pub fn merge(&mut self, other: &Spread) {
        if other.n == 0 {
            return;
        }
        if self.counts.is_empty() {
            self.counts = vec![0; other.counts.len()];
        }
        self.counts.iter_mut().zip(&other.counts).for_each(|(a, b)| *a += b);
        (self.n, self.max, self.last) = (self.n + other.n, self.max.max(other.max), other.last);
    }

    /// Every bucket that holds a value: (its upper edge, never above the
    /// maximum; its count), in order.
    pub fn buckets(&self) -> impl Iterator<Item = (u64, u64)> + '_ {
        let max = self.max;
        self.counts.iter().enumerate().filter(|(_, c)| **c > 0).map(move |(i, c)| (Spread::upper(i).min(max), *c))
    }

    /// The share of values above `v` (0 for none).
    pub fn share_above(&self, v: u64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let at_most: u64 = self.counts.iter().take(Spread::bucket(v) + 1).sum();
        (self.n - at_most) as f64 / self.n as f64
    }

    /// The `q` quantile (0..1): its bucket's upper edge, never above the
    /// maximum; 0 for no values.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Spread::upper(i).min(self.max);
            }
        }
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_data() {
        let q = Spread::of(1..=1000u64);
        assert_eq!(q.len(), 1000);
        assert!((499..=501).contains(&q.quantile(0.5)), "{}", q.quantile(0.5));
        assert!((989..=994).contains(&q.quantile(0.99)), "{}", q.quantile(0.99));
        assert_eq!((q.quantile(1.0), q.max()), (1000, 1000));
        let one = Spread::of([10_460_059u64]);
        assert_eq!((one.quantile(0.5), one.quantile(0.999), one.max()), (10_460_059, 10_460_059, 10_460_059));
        let e = Spread::of(std::iter::empty());
        assert_eq!((e.len(), e.quantile(0.5), e.max()), (0, 0, 0));
        assert_eq!(Spread::of([0u64, 0]).len(), 2, "zeros count");
    }
}
