//! Percentiles of a sample, on an HdrHistogram.

use std::time::Duration;

use hdrhistogram::Histogram;

/// Significant figures the histogram keeps: values are exact to 0.1 %.
const SIGNIFICANT_FIGURES: u8 = 3;

/// A sample of non-negative integer values (durations in nanoseconds) in an HdrHistogram
/// of 3 significant figures that grows to whatever is recorded.
#[derive(Debug, Clone)]
pub struct Percentiles {
    histogram: Histogram<u64>,
}

/// The quantiles of a sample, in the unit asked for (see [`Percentiles::summary`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub count: u64,
    pub min: f64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub max: f64,
}

impl Default for Percentiles {
    fn default() -> Self {
        Self::new()
    }
}

impl Percentiles {
    pub fn new() -> Self {
        let mut histogram =
            Histogram::new(SIGNIFICANT_FIGURES).expect("3 significant figures is valid");
        histogram.auto(true);
        Self { histogram }
    }

    /// Records one value.
    pub fn record(&mut self, value: u64) {
        self.histogram
            .record(value)
            .expect("an auto-resizing histogram takes any value");
    }

    /// Records a duration, in nanoseconds.
    pub fn record_duration(&mut self, duration: Duration) {
        self.record(u64::try_from(duration.as_nanos()).unwrap_or(u64::MAX));
    }

    /// Records a duration given in milliseconds (negative and NaN count as zero).
    pub fn record_ms(&mut self, ms: f64) {
        self.record((ms * 1e6).round() as u64);
    }

    /// Records a duration given in microseconds (negative and NaN count as zero).
    pub fn record_us(&mut self, us: f64) {
        self.record((us * 1e3).round() as u64);
    }

    /// Times `f` and records its duration.
    pub fn time<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let start = std::time::Instant::now();
        let out = f();
        self.record_duration(start.elapsed());
        out
    }

    /// A sample of durations given in milliseconds.
    pub fn from_ms(ms: impl IntoIterator<Item = f64>) -> Self {
        let mut p = Self::new();
        ms.into_iter().for_each(|v| p.record_ms(v));
        p
    }

    /// A sample of durations given in microseconds.
    pub fn from_us(us: impl IntoIterator<Item = f64>) -> Self {
        let mut p = Self::new();
        us.into_iter().for_each(|v| p.record_us(v));
        p
    }

    pub fn count(&self) -> u64 {
        self.histogram.len()
    }

    pub fn is_empty(&self) -> bool {
        self.count() == 0
    }

    /// The value at quantile `q` (0 to 1), to 3 significant figures; 0 when empty.
    pub fn quantile(&self, q: f64) -> u64 {
        self.histogram.value_at_quantile(q)
    }

    pub fn min(&self) -> u64 {
        self.histogram.min()
    }

    pub fn p50(&self) -> u64 {
        self.quantile(0.5)
    }

    pub fn p90(&self) -> u64 {
        self.quantile(0.9)
    }

    pub fn p99(&self) -> u64 {
        self.quantile(0.99)
    }

    pub fn max(&self) -> u64 {
        self.histogram.max()
    }

    /// The quantiles, each value divided by `unit` (1e6 for nanoseconds to milliseconds);
    /// NaN when empty.
    pub fn summary(&self, unit: f64) -> Summary {
        let scaled = |v: u64| {
            if self.is_empty() {
                f64::NAN
            } else {
                v as f64 / unit
            }
        };
        Summary {
            count: self.count(),
            min: scaled(self.min()),
            p50: scaled(self.p50()),
            p90: scaled(self.p90()),
            p99: scaled(self.p99()),
            max: scaled(self.max()),
        }
    }

    /// The quantiles of durations recorded in nanoseconds, in milliseconds.
    pub fn ms(&self) -> Summary {
        self.summary(1e6)
    }

    /// The quantiles of durations recorded in nanoseconds, in microseconds.
    pub fn us(&self) -> Summary {
        self.summary(1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_one_to_a_thousand() {
        let mut p = Percentiles::new();
        (1..=1000).for_each(|v| p.record(v));
        assert_eq!(p.count(), 1000);
        assert_eq!(
            (p.min(), p.p50(), p.p90(), p.p99(), p.max()),
            (1, 500, 900, 990, 1000)
        );
    }

    #[test]
    fn durations_keep_three_significant_figures() {
        let p = Percentiles::from_ms([1.234_567, 2.0, 40.0]);
        let s = p.ms();
        assert!((s.min - 1.234_567).abs() < 1.3e-3, "{s:?}");
        assert!((s.max - 40.0).abs() < 0.04, "{s:?}");
        assert_eq!(s.count, 3);
    }

    #[test]
    fn an_empty_sample_is_nan() {
        let s = Percentiles::new().ms();
        assert!(s.p50.is_nan() && s.max.is_nan());
        assert_eq!(s.count, 0);
    }
}
