//! Wall-time statistics of controller ticks for `summary.json` (`osc_tick`: count, p50, p99,
//! max in µs), kept in constant memory so that a tick never allocates.
//!
//! The times go into a histogram of log-spaced bins, each 0.5 % wide, from 0.1 µs to 10 s (about
//! 3700 bins). A quantile is the centre of the bin holding its rank, so it is within 0.25 % of
//! the exact order statistic; the maximum is exact.

/// Lower edge of the first bin (µs).
const LOW_US: f64 = 0.1;
/// Ratio of consecutive bin edges.
const RATIO: f64 = 1.005;
/// Bins up to 10 s.
const BINS: usize = 3700;

/// A histogram of tick wall times.
#[derive(Debug, Clone)]
pub struct TickTimes {
    bins: Vec<u32>,
    count: u64,
    max_us: f64,
}

impl Default for TickTimes {
    fn default() -> Self {
        Self::new()
    }
}

impl TickTimes {
    /// An empty histogram (allocates its bins once).
    pub fn new() -> Self {
        Self {
            bins: vec![0; BINS],
            count: 0,
            max_us: 0.0,
        }
    }

    /// Records one tick of `seconds` (non-finite or negative times count as 0).
    pub fn record(&mut self, seconds: f64) {
        let us = if seconds.is_finite() {
            seconds.max(0.0) * 1e6
        } else {
            0.0
        };
        let k = if us <= LOW_US {
            0
        } else {
            ((us / LOW_US).ln() / RATIO.ln()).floor() as usize
        };
        let k = k.min(BINS - 1);
        self.bins[k] = self.bins[k].saturating_add(1);
        self.count += 1;
        self.max_us = self.max_us.max(us);
    }

    /// Number of ticks recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `p` quantile (0..=1) in µs: the tick of rank `round((n - 1) p)` in sorted order, to
    /// the bin's resolution (0 when empty).
    pub fn quantile_us(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((self.count - 1) as f64 * p.clamp(0.0, 1.0)).round() as u64;
        let mut seen = 0u64;
        for (k, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen > rank {
                if k == BINS - 1 {
                    return self.max_us; // the open-ended last bin
                }
                let centre = LOW_US * RATIO.powf(k as f64 + 0.5);
                return centre.min(self.max_us);
            }
        }
        self.max_us
    }

    /// `{ "ticks", "p50_us", "p99_us", "max_us" }` for `summary.json`.
    pub fn stats(&self) -> serde_json::Value {
        serde_json::json!({
            "ticks": self.count,
            "p50_us": self.quantile_us(0.5),
            "p99_us": self.quantile_us(0.99),
            "max_us": self.max_us,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Quantiles agree with the exact order statistics of a spread of times to the bin width.
    #[test]
    fn quantiles_match_sorted_times_within_the_bin_width() {
        let mut h = TickTimes::new();
        let mut exact = Vec::new();
        let mut x = 0.37_f64;
        for _ in 0..10_000 {
            // A skewed spread: most ticks 20-80 µs, a tail to 5 ms.
            x = (x * 9301.0 + 0.49297).fract();
            let t = if x < 0.97 {
                20e-6 + 60e-6 * x
            } else {
                1e-4 + 5e-3 * (x - 0.97) / 0.03
            };
            h.record(t);
            exact.push(t * 1e6);
        }
        exact.sort_by(f64::total_cmp);
        for p in [0.0, 0.1, 0.5, 0.9, 0.99, 1.0] {
            let want = exact[((exact.len() - 1) as f64 * p).round() as usize];
            let got = h.quantile_us(p);
            assert!((got - want).abs() <= 0.0026 * want, "p{p}: {got} vs {want}");
        }
        assert_eq!(h.count(), 10_000);
        assert_eq!(h.stats()["max_us"].as_f64(), Some(*exact.last().unwrap()));
    }

    #[test]
    fn empty_and_degenerate_inputs() {
        let mut h = TickTimes::new();
        assert_eq!(h.quantile_us(0.5), 0.0);
        h.record(f64::NAN);
        h.record(-1.0);
        h.record(100.0); // beyond the last bin
        assert_eq!(h.count(), 3);
        assert_eq!(h.quantile_us(0.0), LOW_US * RATIO.powf(0.5));
        assert_eq!(h.quantile_us(1.0), 100.0e6);
    }
}
