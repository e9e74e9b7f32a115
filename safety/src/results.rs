//! Reading a run's CSV (`time,<instance>.<variable>,…`, as `cosim run` writes it) or taking its
//! rows from memory, and picking the signals of the indices by their docs/ports.md port names.

use crate::indices::Signals;
use std::collections::HashMap;
use std::path::Path;

/// A CSV of time series: the time column and every other column by its header name.
#[derive(Clone, Debug, Default)]
pub struct Table {
    /// The time column, s.
    pub time: Vec<f64>,
    /// Every other column by its header name.
    pub columns: HashMap<String, Vec<f64>>,
}

impl Table {
    /// Reads a results CSV; every value must parse as a number.
    pub fn read(path: &Path) -> Result<Table, String> {
        let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        let mut r = csv::Reader::from_path(path).map_err(|e| err(&e))?;
        let headers: Vec<String> = r
            .headers()
            .map_err(|e| err(&e))?
            .iter()
            .map(str::to_string)
            .collect();
        if headers.first().map(String::as_str) != Some("time") {
            return Err(err(&"the first column must be `time`"));
        }
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
        for (line, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| err(&e))?;
            for (i, field) in rec.iter().enumerate() {
                let v: f64 = field
                    .trim()
                    .parse()
                    .map_err(|_| err(&format!("row {}: `{field}` is not a number", line + 2)))?;
                cols[i].push(v);
            }
        }
        let time = cols.remove(0);
        Ok(Table {
            time,
            columns: headers.into_iter().skip(1).zip(cols).collect(),
        })
    }

    /// The table of a run's rows kept in memory ([`cosim::observe::Series`]): the same numbers
    /// as [`Table::read`] of its CSV, which has them round-trip exact.
    pub fn from_series(series: &cosim::observe::Series) -> Table {
        Table {
            time: series.time.clone(),
            columns: series
                .names
                .iter()
                .cloned()
                .zip(series.columns.iter().cloned())
                .collect(),
        }
    }

    /// Drops the rows after time `t` (s).
    pub fn truncate_after(&mut self, t: f64) {
        let n = self.time.iter().take_while(|&&x| x <= t).count();
        self.time.truncate(n);
        for c in self.columns.values_mut() {
            c.truncate(n);
        }
    }

    /// Sample spacing, s, checked to be uniform within 1e-6 relative.
    pub fn dt(&self) -> Result<f64, String> {
        uniform_spacing(&self.time)
    }

    /// The column `name`, if present.
    pub fn col(&self, name: &str) -> Option<&Vec<f64>> {
        self.columns.get(name)
    }

    /// Columns `prefix[1]suffix`, `prefix[2]suffix`, … while they exist.
    pub fn indexed(&self, prefix: &str, suffix: &str) -> Vec<Vec<f64>> {
        self.indexed_rows(prefix, suffix, self.time.len())
    }

    /// [`Table::indexed`], the first `n` rows of each.
    fn indexed_rows(&self, prefix: &str, suffix: &str, n: usize) -> Vec<Vec<f64>> {
        (1..)
            .map_while(|i| self.col(&format!("{prefix}[{i}]{suffix}")))
            .map(|c| c[..n].to_vec())
            .collect()
    }

    /// The signals of the indices, from the vehicle instance `vehicle` and the bridge instance
    /// `bridge` (docs/ports.md names: `contact[k].L.P`, `floor[b].ay`, `span[s].mid.uy`, …).
    /// Signals whose columns are absent are left empty, and their indices are not evaluated.
    pub fn signals(&self, vehicle: &str, bridge: &str) -> Result<Signals, String> {
        // cosim writes the last step even when it is not on the `every` grid (a stop the step
        // does not divide, or an odd number of steps with every = 2): that one shorter last
        // interval is left out, the signals are on one uniform grid.
        let mut n = self.time.len();
        if n >= 3 {
            let first = self.time[1] - self.time[0];
            let last = self.time[n - 1] - self.time[n - 2];
            if last < first * (1.0 - 1e-6) {
                n -= 1;
            }
        }
        let v = |s: &str| format!("{vehicle}.{s}");
        let b = |s: &str| format!("{bridge}.{s}");
        let cols = |prefix: &str, suffix: &str| self.indexed_rows(prefix, suffix, n);
        let pl = cols(&v("contact"), ".L.P");
        let pr = cols(&v("contact"), ".R.P");
        let ql = cols(&v("contact"), ".L.Q");
        let qr = cols(&v("contact"), ".R.Q");
        if pl.len() != pr.len() || ql.len() != qr.len() {
            return Err("left and right contact columns do not match".into());
        }
        Ok(Signals {
            dt: uniform_spacing(&self.time[..n])?,
            p: pl.into_iter().zip(pr).map(|(l, r)| [l, r]).collect(),
            q: ql.into_iter().zip(qr).map(|(l, r)| [l, r]).collect(),
            p_static: None,
            floor_ay: cols(&v("floor"), ".ay"),
            floor_az: cols(&v("floor"), ".az"),
            span_uy: cols(&b("span"), ".mid.uy"),
            span_ay: cols(&b("span"), ".mid.ay"),
            pier_uy: cols(&b("pier"), ".top.uy"),
            pier_ay: cols(&b("pier"), ".top.ay"),
        })
    }
}

/// Spacing of the samples `time`, s, checked to be uniform within 1e-6 relative.
fn uniform_spacing(time: &[f64]) -> Result<f64, String> {
    if time.len() < 2 {
        return Err("fewer than two samples".into());
    }
    let dt = (time[time.len() - 1] - time[0]) / (time.len() - 1) as f64;
    for w in time.windows(2) {
        if ((w[1] - w[0]) - dt).abs() > 1e-6 * dt {
            return Err(format!("non-uniform sampling near t = {}", w[0]));
        }
    }
    Ok(dt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_a_cosim_csv_and_maps_ports() {
        let dir = std::env::temp_dir().join(format!("safety-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("r.csv");
        let mut text = String::from(
            "time,vehicle.contact[1].L.P,vehicle.contact[1].R.P,bridge.span[1].mid.uy,bridge.span[2].mid.uy\n",
        );
        for i in 0..5 {
            text += &format!(
                "{},{},{},{},{}\n",
                i as f64 * 0.01,
                6e4,
                6e4,
                1e-3 * i as f64,
                -2e-3
            );
        }
        std::fs::write(&p, text).unwrap();
        let t = Table::read(&p).unwrap();
        assert!((t.dt().unwrap() - 0.01).abs() < 1e-15);
        let s = t.signals("vehicle", "bridge").unwrap();
        assert_eq!(s.p.len(), 1);
        assert_eq!(s.span_uy.len(), 2);
        assert!(s.floor_ay.is_empty());
        // A last row off the every-n grid (cosim writes the final step whatever `every` is)
        // is left out of the signals; a gap elsewhere is still an error.
        let mut off = t.clone();
        off.time.push(0.045);
        for c in off.columns.values_mut() {
            c.push(0.0);
        }
        let s = off.signals("vehicle", "bridge").unwrap();
        assert_eq!((s.p[0][0].len(), s.dt), (5, t.dt().unwrap()));
        off.time[2] += 0.003;
        assert!(off.signals("vehicle", "bridge").is_err());
        std::fs::write(&p, "time,x\n0,abc\n").unwrap();
        assert!(Table::read(&p).unwrap_err().contains("row 2"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
