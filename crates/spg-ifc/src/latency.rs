//! Durations counted in a fixed-size histogram — a robot backend's per-cycle work or latency,
//! a run's step times: 3 significant digits from 1 ns to 1000 s (a value outside is counted at
//! the nearest end), so a run of hours keeps the memory of a run of seconds, and counting
//! allocates nothing (the histogram is built before the loop).

use crate::CycleTiming;

/// The histogram, and the cycles whose duration passed their period.
#[derive(Clone, Debug)]
pub struct Latencies {
    histogram: hdrhistogram::Histogram<u64>,
    overruns: u64,
}

impl Default for Latencies {
    fn default() -> Latencies {
        Latencies::new()
    }
}

impl Latencies {
    /// An empty histogram.
    pub fn new() -> Latencies {
        Latencies {
            histogram: hdrhistogram::Histogram::new_with_bounds(1, 1_000_000_000_000, 3)
                .expect("valid histogram bounds"),
            overruns: 0,
        }
    }

    /// Counts a duration (ns).
    pub fn record_ns(&mut self, ns: u64) {
        self.histogram
            .saturating_record(ns.clamp(1, 1_000_000_000_000));
    }

    /// Counts a duration (s).
    pub fn record(&mut self, seconds: f64) {
        self.record_ns((seconds * 1e9).round().clamp(1.0, 1e12) as u64);
    }

    /// Counts a cycle's duration (ns), an overrun if it passed `period` (s).
    pub fn record_cycle(&mut self, ns: u64, period: f64) {
        self.record_ns(ns);
        self.overruns += u64::from(ns as f64 > period * 1e9);
    }

    /// How many durations were counted.
    pub fn count(&self) -> u64 {
        self.histogram.len()
    }

    /// Cycles counted by [`Latencies::record_cycle`] that passed their period.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// The duration below which the fraction `q` of the counted ones lie (s; 0 for none),
    /// within 0.1 %.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.histogram.is_empty() {
            return 0.0;
        }
        self.histogram.value_at_quantile(q) as f64 * 1e-9
    }

    /// Median, 99th percentile and maximum (s; 0 for none), each within 0.1 %.
    pub fn tail(&self) -> (f64, f64, f64) {
        if self.histogram.is_empty() {
            return (0.0, 0.0, 0.0);
        }
        (
            self.quantile(0.5),
            self.quantile(0.99),
            self.histogram.max() as f64 * 1e-9,
        )
    }

    /// The cycles' timing as a loop reports it: `what` was timed, over cycles of `period` (s).
    pub fn cycle_timing(&self, what: &'static str, period: f64) -> CycleTiming {
        let (p50, p99, max) = self.tail();
        CycleTiming {
            what,
            period,
            p50,
            p99,
            max,
            overruns: self.overruns,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_within_a_thousandth_and_overruns_counted() {
        let mut l = Latencies::new();
        assert_eq!(l.tail(), (0.0, 0.0, 0.0));
        for us in 1..=1000u64 {
            l.record_cycle(us * 1000, 500e-6);
        }
        let (p50, p99, max) = l.tail();
        assert!((p50 - 500e-6).abs() <= 0.5e-6, "{p50}");
        assert!((p99 - 990e-6).abs() <= 1e-6, "{p99}");
        assert!((max - 1e-3).abs() <= 1e-6, "{max}");
        assert_eq!(l.overruns(), 500);
        assert_eq!(l.count(), 1000);
        // Outside the range: counted at its ends.
        l.record(0.0);
        l.record(1e6);
        assert_eq!(l.count(), 1002);
        assert!((l.tail().2 - 1000.0).abs() <= 1.0);
    }
}
