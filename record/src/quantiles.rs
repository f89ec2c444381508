//! Percentiles of a set of durations (or any non-negative integers), from
//! an HDR histogram (3 significant digits), with the exact maximum.

use hdrhistogram::Histogram;

/// The distribution of a set of values.
#[derive(Debug, Clone)]
pub struct Quantiles {
    h: Option<Histogram<u64>>,
    max: u64,
}

impl Quantiles {
    pub fn of(values: impl IntoIterator<Item = u64>) -> Quantiles {
        // 3 significant digits, growing as needed (only an invalid precision fails)
        let mut h = Histogram::<u64>::new(3).ok();
        let mut max = 0;
        for v in values {
            if let Some(h) = h.as_mut() {
                // record() grows the histogram; saturating_record() would clamp
                if h.record(v.max(1)).is_err() {
                    h.saturating_record(v.max(1));
                }
            }
            max = max.max(v);
        }
        Quantiles { h, max }
    }

    /// How many values.
    pub fn len(&self) -> u64 {
        self.h.as_ref().map_or(0, |h| h.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `q` quantile (0..1): its bucket's upper edge, never above the
    /// exact maximum; 0 for no values.
    pub fn at(&self, q: f64) -> u64 {
        match &self.h {
            Some(h) if !h.is_empty() => h.value_at_quantile(q.clamp(0.0, 1.0)).min(self.max),
            _ => 0,
        }
    }

    /// The exact maximum.
    pub fn max(&self) -> u64 {
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_data() {
        let q = Quantiles::of(1..=1000u64);
        assert_eq!(q.len(), 1000);
        assert!((499..=501).contains(&q.at(0.5)), "{}", q.at(0.5));
        assert!((989..=991).contains(&q.at(0.99)), "{}", q.at(0.99));
        assert_eq!((q.at(1.0), q.max()), (1000, 1000));
        let one = Quantiles::of([10_460_059u64]);
        assert_eq!((one.at(0.5), one.at(0.999), one.max()), (10_460_059, 10_460_059, 10_460_059));
        let e = Quantiles::of(std::iter::empty());
        assert_eq!((e.len(), e.at(0.5), e.max()), (0, 0, 0));
        assert_eq!(Quantiles::of([0u64, 0]).len(), 2, "zeros count (as the smallest bucket)");
    }
}
