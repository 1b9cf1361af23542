//! Nanosecond latency histograms (HdrHistogram, 3 significant digits) and
//! their percentile tables.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// A histogram of nanosecond values that never refuses a value (it grows).
#[derive(Debug, Clone)]
pub struct NsHistogram {
    h: Histogram<u64>,
}

impl Default for NsHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl NsHistogram {
    /// An empty histogram (1 ns .. auto-resized, 3 significant digits).
    pub fn new() -> Self {
        let h = Histogram::new(3).expect("3 significant digits is a valid precision");
        NsHistogram { h }
    }

    /// Record one value (0 is recorded as 0).
    #[inline]
    pub fn record(&mut self, ns: u64) {
        // Auto-resizing histograms accept every u64 below 2^63; clamp above.
        let _ = self.h.record(ns.min(i64::MAX as u64));
    }

    /// The underlying histogram.
    pub fn inner(&self) -> &Histogram<u64> {
        &self.h
    }

    /// Number of values.
    pub fn len(&self) -> u64 {
        self.h.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.h.is_empty()
    }

    /// Add all of `other`.
    pub fn add(&mut self, other: &NsHistogram) {
        let _ = self.h.add(&other.h);
    }

    /// The percentile table.
    pub fn percentiles(&self) -> Percentiles {
        let h = &self.h;
        let q = |p: f64| {
            if h.is_empty() {
                0
            } else {
                h.value_at_quantile(p)
            }
        };
        Percentiles {
            count: h.len(),
            min: if h.is_empty() { 0 } else { h.min() },
            p50: q(0.5),
            p90: q(0.9),
            p99: q(0.99),
            p999: q(0.999),
            p9999: q(0.9999),
            max: if h.is_empty() { 0 } else { h.max() },
            mean: if h.is_empty() { 0.0 } else { h.mean() },
        }
    }
}

/// Percentiles of a nanosecond histogram (values at HdrHistogram's
/// 3-significant-digit resolution).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Number of values.
    pub count: u64,
    /// Smallest.
    pub min: u64,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// 99.99th percentile.
    pub p9999: u64,
    /// Largest.
    pub max: u64,
    /// Mean.
    pub mean: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_values() {
        let mut h = NsHistogram::new();
        for v in 1..=1000u64 {
            h.record(v * 1000);
        }
        let p = h.percentiles();
        assert_eq!(p.count, 1000);
        assert!((499_000..=501_000).contains(&p.p50), "{}", p.p50);
        assert!((989_000..=991_000).contains(&p.p99), "{}", p.p99);
        assert!(p.max >= 999_000 && p.max <= 1_001_000);
        assert_eq!(NsHistogram::new().percentiles().count, 0);
    }
}
