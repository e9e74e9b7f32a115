//! Statistics of recorded outputs, accumulated step by step while a case runs.

use super::spec::{Output, Stat};

/// Running sums of one output over its window.
#[derive(Debug, Clone)]
pub struct Accumulator {
    window: Option<[f64; 2]>,
    count: u64,
    min: f64,
    max: f64,
    sum: f64,
    sum_sq: f64,
    last: f64,
}

impl Accumulator {
    /// An empty accumulator over `window` (both ends included; None: every sample).
    pub fn new(window: Option<[f64; 2]>) -> Self {
        Accumulator {
            window,
            count: 0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            sum: 0.0,
            sum_sq: 0.0,
            last: f64::NAN,
        }
    }

    /// Adds the sample `v` at time `t` if `t` is in the window.
    pub fn push(&mut self, t: f64, v: f64) {
        if let Some([a, b]) = self.window
            && !(a <= t && t <= b)
        {
            return;
        }
        self.count += 1;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        self.sum += v;
        self.sum_sq += v * v;
        self.last = v;
    }

    /// Samples taken.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The statistic, None if no sample fell in the window.
    pub fn get(&self, s: Stat) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let n = self.count as f64;
        Some(match s {
            Stat::Min => self.min,
            Stat::Max => self.max,
            Stat::Mean => self.sum / n,
            Stat::Rms => (self.sum_sq / n).sqrt(),
            Stat::End => self.last,
        })
    }
}

/// The grid.csv column names of `outputs`' statistics, `<variable>.<stat>`.
pub fn columns(outputs: &[Output]) -> Vec<String> {
    outputs
        .iter()
        .flat_map(|o| {
            o.statistics
                .iter()
                .map(move |s| format!("{}.{}", o.variable, s.name()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_a_known_series_and_window() {
        let mut all = Accumulator::new(None);
        let mut win = Accumulator::new(Some([1.0, 2.0]));
        for (t, v) in [(0.0, 3.0), (1.0, -1.0), (2.0, 1.0), (3.0, 5.0)] {
            all.push(t, v);
            win.push(t, v);
        }
        assert_eq!(all.get(Stat::Min), Some(-1.0));
        assert_eq!(all.get(Stat::Max), Some(5.0));
        assert_eq!(all.get(Stat::Mean), Some(2.0));
        assert_eq!(all.get(Stat::Rms), Some(9f64.sqrt()));
        assert_eq!(all.get(Stat::End), Some(5.0));
        assert_eq!(win.count(), 2);
        assert_eq!(win.get(Stat::Mean), Some(0.0));
        assert_eq!(win.get(Stat::Rms), Some(1.0));
        assert_eq!(win.get(Stat::End), Some(1.0));
        assert_eq!(Accumulator::new(Some([4.0, 5.0])).get(Stat::Max), None);
    }
}
