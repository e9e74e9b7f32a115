//! Observers of a run: what [`crate::run::run_observed`] hands the recorded rows to.
//!
//! A run calls [`Observer::start`] once with the recorded variables' names, [`Observer::row`]
//! for every recorded row (step 0 at the start time, then every `output.every` steps and the
//! last step) and [`Observer::finish`] once when it ends, failed or not. Every observer of a
//! run sees the same rows, so a result kept in memory is the CSV file's content, number for
//! number. Provided: the CSV file with its sidecar ([`crate::output::CsvFile`]), the whole time
//! series in memory ([`Series`]) and the last row only ([`LastValues`]).

use anyhow::Result;

use crate::master::Statistics;

/// How a run ended, as its observers are told.
#[derive(Debug)]
pub struct Finish<'a> {
    /// Statistics of the run.
    pub statistics: &'a Statistics,
    /// Warnings of the system and the master.
    pub warnings: &'a [String],
    /// Rows handed to the observers.
    pub rows: u64,
    /// Time the master reached, s.
    pub time: f64,
    /// The resolved initial coupling (empty if initialization failed).
    pub initial_inputs: &'a [f64],
    /// The error that stopped the run, if any.
    pub error: Option<&'a anyhow::Error>,
}

/// Receives a run's recorded rows. An error from any method stops the run (from `finish`: it
/// becomes the run's error if the run itself succeeded).
pub trait Observer {
    /// Called once before the first row with the names of the recorded variables
    /// (`<instance>.<variable>`), in the order of the values of every row. An error here ends
    /// the run before it starts; no observer is then finished.
    fn start(&mut self, names: &[String]) -> Result<()>;
    /// A recorded row: macro step `step` (0 at the start time), time `t` (s), the values.
    fn row(&mut self, step: u64, t: f64, values: &[f64]) -> Result<()>;
    /// Called once when the run ends, failed or not, after the units were terminated.
    fn finish(&mut self, end: &Finish<'_>) -> Result<()>;
}

/// The whole recorded time series in memory, column by column.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Names of the recorded variables.
    pub names: Vec<String>,
    /// Macro step of each row.
    pub steps: Vec<u64>,
    /// Time of each row, s.
    pub time: Vec<f64>,
    /// One column per name, a value per row.
    pub columns: Vec<Vec<f64>>,
    /// Statistics of the run, once it ended.
    pub statistics: Option<Statistics>,
    /// The error that stopped the run (`{:#}` of it, as the sidecar has it).
    pub error: Option<String>,
}

impl Series {
    /// An empty series.
    pub fn new() -> Series {
        Series::default()
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether no row was recorded.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// The column of `name`, if recorded.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(&self.columns[i])
    }

    /// Row `i`'s values, in the order of `names`.
    pub fn row(&self, i: usize) -> Option<Vec<f64>> {
        (i < self.len()).then(|| self.columns.iter().map(|c| c[i]).collect())
    }
}

impl Observer for Series {
    fn start(&mut self, names: &[String]) -> Result<()> {
        self.names = names.to_vec();
        self.columns = vec![Vec::new(); names.len()];
        Ok(())
    }

    fn row(&mut self, step: u64, t: f64, values: &[f64]) -> Result<()> {
        self.steps.push(step);
        self.time.push(t);
        for (c, v) in self.columns.iter_mut().zip(values) {
            c.push(*v);
        }
        Ok(())
    }

    fn finish(&mut self, end: &Finish<'_>) -> Result<()> {
        self.statistics = Some(end.statistics.clone());
        self.error = end.error.map(|e| format!("{e:#}"));
        Ok(())
    }
}

/// The last recorded row only: the final state of a run without keeping its history.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LastValues {
    /// Names of the recorded variables.
    pub names: Vec<String>,
    /// Macro step of the last row (None before the first).
    pub step: Option<u64>,
    /// Time of the last row, s.
    pub time: f64,
    /// Values of the last row, in the order of `names`.
    pub values: Vec<f64>,
}

impl LastValues {
    /// No row yet.
    pub fn new() -> LastValues {
        LastValues::default()
    }

    /// The last value of `name`, if recorded and a row was seen.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.step?;
        let i = self.names.iter().position(|n| n == name)?;
        self.values.get(i).copied()
    }
}

impl Observer for LastValues {
    fn start(&mut self, names: &[String]) -> Result<()> {
        self.names = names.to_vec();
        Ok(())
    }

    fn row(&mut self, step: u64, t: f64, values: &[f64]) -> Result<()> {
        self.step = Some(step);
        self.time = t;
        self.values.clear();
        self.values.extend_from_slice(values);
        Ok(())
    }

    fn finish(&mut self, _end: &Finish<'_>) -> Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_and_last_values_keep_what_they_are_given() {
        let names = vec!["a.x".to_string(), "b.y".to_string()];
        let (mut s, mut l) = (Series::new(), LastValues::new());
        assert_eq!(l.get("a.x"), None, "no row yet");
        for o in [&mut s as &mut dyn Observer, &mut l] {
            o.start(&names).unwrap();
            o.row(0, 0.0, &[1.0, -2.0]).unwrap();
            o.row(2, 0.25, &[f64::MIN_POSITIVE, 3.5]).unwrap();
        }
        assert_eq!(s.len(), 2);
        assert_eq!(s.steps, vec![0, 2]);
        assert_eq!(s.column("b.y"), Some(&[-2.0, 3.5][..]));
        assert_eq!(s.row(1), Some(vec![f64::MIN_POSITIVE, 3.5]));
        assert_eq!(s.row(2), None);
        assert_eq!((l.step, l.time), (Some(2), 0.25));
        assert_eq!(l.values, s.row(1).unwrap());
        assert_eq!(l.get("a.x"), Some(f64::MIN_POSITIVE));
        assert_eq!(l.get("c.z"), None);
    }
}
