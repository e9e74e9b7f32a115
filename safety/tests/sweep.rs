//! A sweep over the two-mass oscillator system (no train ports, so no indices): cases are
//! enumerated, run in parallel, written as they finish, and skipped when the sweep restarts.

use safety::sweep::{Sweep, case_id};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

#[test]
fn grid_runs_writes_and_resumes() {
    let fmu = root().join("target/fmus/oscillator.fmu");
    assert!(
        fmu.exists(),
        "{} missing: run `cargo xtask package`",
        fmu.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let base = root().join("examples/two_mass/jacobi.json");
    let spec = serde_json::json!({
        "system": base,
        "output": dir.path().join("out"),
        "grid": [
            {"label": "k of A", "targets": ["A.k"], "values": [10.0, 20.0]},
            {"label": "mass of B", "targets": ["B.m"], "range": [2.0, 3.0, 2]}
        ],
        "stop": 0.05,
        "jobs": 2
    });
    let file = dir.path().join("sweep.json");
    std::fs::write(&file, spec.to_string()).unwrap();
    let sw = Sweep::load(&file).unwrap();
    assert_eq!(sw.grid_cases().unwrap().len(), 4);
    let first: Vec<_> = sw
        .run_grid(false)
        .unwrap()
        .into_iter()
        .map(Result::unwrap)
        .collect();
    assert_eq!(first.len(), 4);
    for r in &first {
        let csv = std::fs::read_to_string(&r.csv).unwrap();
        assert_eq!(
            csv.lines().count(),
            1 + 51,
            "header and 51 rows at h = 1 ms to 0.05 s"
        );
    }
    // Different parameters give different trajectories.
    let last_x = |i: usize| {
        std::fs::read_to_string(&first[i].csv)
            .unwrap()
            .lines()
            .last()
            .unwrap()
            .to_string()
    };
    assert_ne!(last_x(0), last_x(3));
    // Restart: every case is read back, none rerun (the recorded wall time is unchanged).
    let again: Vec<_> = Sweep::load(&file)
        .unwrap()
        .run_grid(false)
        .unwrap()
        .into_iter()
        .map(Result::unwrap)
        .collect();
    for (a, b) in first.iter().zip(&again) {
        assert_eq!(a.id, b.id);
        assert_eq!(a.seconds, b.seconds);
    }
    // Anything the cases were computed with changing (here the stop time; equally the base
    // system or an FMU's bytes) makes them run again instead of being read back.
    let mut changed = spec.clone();
    changed["stop"] = serde_json::json!(0.04);
    std::fs::write(&file, changed.to_string()).unwrap();
    let rerun = Sweep::load(&file).unwrap().run_grid(false).unwrap();
    for r in rerun.into_iter().map(Result::unwrap) {
        let csv = std::fs::read_to_string(&r.csv).unwrap();
        assert_eq!(csv.lines().count(), 1 + 41, "case {} was not rerun", r.id);
    }
    assert_ne!(Sweep::load(&file).unwrap().fingerprint, sw.fingerprint);
    assert!(case_id(&first[0].parameters).contains("A-k=10.000000"));
    let grid = sw.write_grid_csv(&first).unwrap();
    assert_eq!(std::fs::read_to_string(grid).unwrap().lines().count(), 5);
}

#[test]
fn bad_sweep_files_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let base = root().join("examples/two_mass/jacobi.json");
    let file = dir.path().join("s.json");
    std::fs::write(&file, serde_json::json!({"system": base, "output": "o", "grid": [{"label": "x", "targets": ["nobody.k"], "values": [1.0]}]}).to_string()).unwrap();
    let e = Sweep::load(&file).err().unwrap().to_string();
    assert!(e.contains("no instance `nobody`"), "{e}");
    std::fs::write(
        &file,
        serde_json::json!({"system": base, "output": "o", "gird": []}).to_string(),
    )
    .unwrap();
    let e = format!("{:#}", Sweep::load(&file).err().unwrap());
    assert!(e.contains("gird"), "{e}");
}

/// `until_x`: every case runs until the car body reaches the same x, whatever its speed —
/// (until_x − x0) / speed with x0 from the base system and the speed of the case.
#[test]
fn until_x_sets_each_case_s_stop_from_its_speed() {
    let dir = tempfile::tempdir().unwrap();
    let spec = serde_json::json!({
        "system": root().join("examples/high_pier_8ms_80kmh.json"),
        "output": dir.path().join("out"),
        "grid": [{"label": "train speed", "targets": ["vehicle.speed", "track.speed"], "values": [16.666667, 27.777778]}],
        "until_x": 102.0
    });
    let file = dir.path().join("sweep.json");
    std::fs::write(&file, spec.to_string()).unwrap();
    let sw = Sweep::load(&file).unwrap();
    for case in sw.grid_cases().unwrap() {
        let v = case["vehicle.speed"];
        let stop = sw.stop_for(&case, 102.0).unwrap();
        // base system: x0 = −20 m
        assert!((stop - 122.0 / v).abs() < 1e-12, "{stop} at {v} m/s");
    }
    let mut no_speed = safety::sweep::Case::new();
    no_speed.insert("vehicle.x0".into(), 200.0);
    assert!(
        sw.stop_for(&no_speed, 102.0).is_err(),
        "x_end behind x0 must be an error"
    );
}
