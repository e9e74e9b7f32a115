//! The observers of a run over the packaged oscillator FMU (`cargo xtask package`; env FMU_DIR
//! overrides): the in-memory series and the last values hold exactly what the CSV file holds.

use std::path::Path;

use cosim::observe::{LastValues, Series};
use cosim::output::CsvFile;
use cosim::system::{Overrides, System};
use cosim::testing::{TwoMass, oscillator_fmu};

/// The two-mass system, Gauss–Seidel, h = 1 ms to 0.1005 s (rounded up to 101 steps, the run
/// ends at 0.101 s), every 3rd step recorded, so that the last row is off the `every` grid.
fn system(dir: &Path) -> System {
    let csv = dir.join("r.csv");
    let file = dir.join("sys.json");
    let text = TwoMass::default().system_json(
        &oscillator_fmu(),
        r#"{"algorithm": "gauss-seidel", "step": 1e-3, "stop": 0.1005, "inputs": "constant", "threads": 1}"#,
        Some(&format!(
            r#"{{"path": "{}", "variables": ["A.x", "B.x", "A.v"], "every": 3}}"#,
            csv.display()
        )),
    );
    std::fs::write(&file, text).unwrap();
    System::load(&file, &Overrides::default()).unwrap()
}

/// The CSV's header and rows, every number parsed back (they are written round-trip exact).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn the_series_in_memory_and_the_last_values_are_the_csv_files_rows() {
    let dir = tempfile::tempdir().unwrap();
    let sys = system(dir.path());
    let mut csv = CsvFile::new(&sys).unwrap();
    let (mut series, mut last) = (Series::new(), LastValues::new());
    let report =
        cosim::run::run_observed(&sys, false, &mut [&mut csv, &mut series, &mut last]).unwrap();
    drop(csv);
    let (header, rows) = read_csv(&sys.output);
    assert_eq!(header, ["time", "A.x", "B.x", "A.v"]);
    assert_eq!(series.names, header[1..]);
    // Steps 0, 3, …, 99 and the last one, 101.
    let steps: Vec<u64> = (0..=99).step_by(3).chain([101]).collect();
    assert_eq!(series.steps, steps);
    assert_eq!((rows.len(), report.rows), (steps.len(), steps.len() as u64));
    for (i, row) in rows.iter().enumerate() {
        let mut mem = vec![series.time[i]];
        mem.extend(series.row(i).unwrap());
        // Bit for bit (to_bits also tells −0.0 from 0.0).
        let bits = |r: &[f64]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&mem), bits(row), "row {i}");
    }
    let end = rows.last().unwrap();
    assert_eq!(last.step, Some(101));
    assert_eq!(last.time.to_bits(), end[0].to_bits());
    assert_eq!(last.values, end[1..]);
    assert_eq!(last.get("B.x"), Some(end[2]));
    assert!((last.time - 0.101).abs() < 1e-12, "{}", last.time);
    // The run ended well, and the series says so.
    assert_eq!(series.error, None);
    assert_eq!(series.statistics.as_ref().map(|s| s.steps), Some(101));
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.csv.json")).unwrap())
            .unwrap();
    assert_eq!(side["rows"], steps.len());
}

#[test]
fn observers_alone_write_no_file_and_match_the_plain_run() {
    let dir = tempfile::tempdir().unwrap();
    let sys = system(dir.path());
    let mut series = Series::new();
    cosim::run::run_observed(&sys, false, &mut [&mut series]).unwrap();
    let files: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(files, ["sys.json"], "only the system file");
    // `run` (the CSV observer) then writes the same numbers.
    cosim::run::run(&sys, false).unwrap();
    let (_, rows) = read_csv(&sys.output);
    assert_eq!(rows.len(), series.len());
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row[0], series.time[i]);
        assert_eq!(row[1..], series.row(i).unwrap()[..], "row {i}");
    }
}
