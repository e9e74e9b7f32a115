//! `crosswind report` end to end, checked in a real browser: a small finished sweep folder is
//! written by the library's own writers (case files, sidecars, grid.csv, critical.csv, the SVG
//! plots, sweep.json; no coupled run, so the FMUs are not needed), two run CSVs with sidecars
//! beside it, and the page of both is rendered by headless Chromium. The DOM must hold the
//! tables with the values of the CSV files and every plot; the screenshot must be a PNG of the
//! window's size that is not blank. Chromium is installed from Debian's packages when
//! /usr/bin/chromium is missing (root, or sudo without a password); the test is skipped, with a
//! message, only where that is impossible.

use safety::critical::{Critical, Status};
use safety::indices::{Evaluation, IndexValue};
use safety::sweep::{CaseResult, CriticalResult, Stopped, Sweep, case_id};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const CHROMIUM: &str = "/usr/bin/chromium";

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Chromium, installed if missing; Err(why) where that is impossible.
fn ensure_chromium() -> Result<(), String> {
    if Path::new(CHROMIUM).exists() {
        return Ok(());
    }
    let uid = Command::new("id")
        .arg("-u")
        .output()
        .map_err(|e| e.to_string())?;
    let root = String::from_utf8_lossy(&uid.stdout).trim() == "0";
    let sudo = !root
        && Command::new("sudo")
            .args(["-n", "true"])
            .status()
            .is_ok_and(|s| s.success());
    if !root && !sudo {
        return Err("Chromium is not installed and installing it needs root or sudo".into());
    }
    eprintln!("report test: installing chromium with apt-get");
    let apt = |args: &[&str]| {
        let mut c = if sudo {
            let mut c = Command::new("sudo");
            c.args(["-n", "env", "DEBIAN_FRONTEND=noninteractive", "apt-get"]);
            c
        } else {
            let mut c = Command::new("apt-get");
            c.env("DEBIAN_FRONTEND", "noninteractive");
            c
        };
        c.args(args).output().map_err(|e| format!("apt-get: {e}"))
    };
    let o = apt(&["install", "-y", "chromium"])?;
    if !o.status.success() {
        // The package lists may be missing or stale in a fresh container.
        let _ = apt(&["update"]);
        let o = apt(&["install", "-y", "chromium"])?;
        if !o.status.success() {
            return Err(format!("apt-get install failed: {}", text(&o)));
        }
    }
    Ok(())
}

fn index(key: &str, name: &str, value: f64, limit: f64, unit: &str) -> IndexValue {
    IndexValue {
        key: key.into(),
        name: name.into(),
        value,
        limit: Some(limit),
        unit: unit.into(),
    }
}

/// A sidecar as `cosim run` writes it (the fields the report reads).
fn sidecar(csv: &Path, stop: f64, error: Option<&str>) {
    let v = serde_json::json!({
        "system_file": "examples/high_pier_8ms_80kmh.json",
        "system": {},
        "settings": {"algorithm": "iterative", "start": 0.0, "stop": stop, "step": 0.0005},
        "connections": [],
        "initial_inputs": [],
        "versions": {"cosim": "0.1.0", "fmus": [
            ["vehicle", "target/fmus/vehicle.fmu", "fmi2 (Rust) 0.1.0", "{0123-vehicle-guid}"],
            ["wind", "target/fmus/wind.fmu", null, "{4567-wind-guid}"]
        ]},
        "statistics": {},
        "warnings": [],
        "error": error,
        "rows": (stop * 1000.0).round() as u64 + 1
    });
    std::fs::write(
        cosim::output::sidecar_path(csv),
        serde_json::to_string_pretty(&v).unwrap(),
    )
    .unwrap();
}

const OVERTURNED: &str = "vehicle: fmi2DoStep returned fmi2Error at t = 0.8035 s: fmi2DoStep: \
    at t = 0.8035: wheelset 2 displaced by z 1.0 m: the car has left the track or the run is \
    unstable (wheelset 1 lost both wheel loads at t = 0.7950 s); no result beyond is meaningful";

/// A sweep over 60 and 80 km/h × 10 and 20 m/s with 2 seeds, finished: every case's result
/// and sidecar as `Sweep::run_case` leaves them (one case overturned, one failed without a
/// result), then grid.csv, the plots, critical.csv and the safety zone.
fn finished_sweep(dir: &Path) -> Sweep {
    // The report never opens the FMUs; the fingerprint of Sweep::load only reads their bytes.
    std::fs::write(dir.join("dummy.fmu"), b"not an FMU").unwrap();
    let system = serde_json::json!({
        "fmus": {
            "vehicle": {"path": "dummy.fmu", "parameters": {"speed": 22.222222}},
            "wind": {"path": "dummy.fmu", "parameters": {"U_ref": 10.0, "seed": 1}}
        },
        "connections": [],
        "master": {"algorithm": "iterative", "step": 0.0005, "stop": 4.0},
        "output": {"path": "run.csv"}
    });
    std::fs::write(dir.join("system.json"), system.to_string()).unwrap();
    let spec = serde_json::json!({
        "system": "system.json",
        "output": "out",
        "grid": [
            {"label": "train speed", "targets": ["vehicle.speed"], "values": [16.666667, 22.222222],
             "scale": 3.6, "unit": "km/h"},
            {"label": "wind speed", "targets": ["wind.U_ref"], "values": [10.0, 20.0], "unit": "m/s"}
        ],
        "critical": {"axis": {"label": "wind speed", "targets": ["wind.U_ref"], "unit": "m/s"},
                     "lo": 0.0, "hi": 40.0, "tolerance": 0.5, "indices": ["overturning"]},
        "seeds": {"count": 2, "targets": ["wind.seed"]},
        "reference": [{"label": "paper <Fig. 18> & co", "points": [[60.0, 22.0], [80.0, 18.0]]}]
    });
    let file = dir.join("sweep_small.json");
    std::fs::write(&file, spec.to_string()).unwrap();
    let sw = Sweep::load(&file).unwrap();
    safety::html::write_record(&sw).unwrap();
    let cases = sw.out.join("cases");
    std::fs::create_dir_all(&cases).unwrap();
    let mut done = Vec::new();
    for p in sw.grid_cases().unwrap() {
        let kmh = (p["vehicle.speed"] * 3.6).round();
        let u = p["wind.U_ref"];
        for (k, c) in sw.samples_of(&p) {
            let k = k.unwrap() as f64;
            let id = case_id(&c);
            let csv = cases.join(format!("{id}.csv"));
            if kmh == 60.0 && u == 20.0 && k == 1.0 {
                // Failed without a usable history: only its sidecar says why.
                sidecar(
                    &csv,
                    4.0,
                    Some("vehicle: fmi2DoStep returned fmi2Error at t = 0.0005 s"),
                );
                continue;
            }
            let stopped = (kmh == 80.0 && u == 20.0 && k == 2.0).then(|| Stopped {
                at: 0.8035,
                evaluated_until: 0.7535,
                error: OVERTURNED.into(),
            });
            sidecar(&csv, 4.0, stopped.as_ref().map(|s| s.error.as_str()));
            let r = CaseResult {
                id: id.clone(),
                parameters: c.clone(),
                evaluation: Evaluation {
                    indices: vec![
                        index(
                            "q",
                            "Lateral wheel-rail force Q",
                            20e3 + 1e3 * (u - 10.0) + 100.0 * k,
                            50e3,
                            "N",
                        ),
                        index(
                            "overturning",
                            "Overturning factor D",
                            0.4 + 0.05 * (u - 10.0) + 0.002 * (kmh - 60.0) + 0.01 * k,
                            0.8,
                            "1",
                        ),
                        index(
                            "pier_uy",
                            "Lateral displacement of pier top",
                            2e-3 + 2e-4 * u,
                            8.5e-3,
                            "m",
                        ),
                    ],
                },
                // As a sweep run from another working folder records it: the report must
                // find the sidecars in the folder it reads, not here.
                csv: format!("elsewhere/{id}.csv"),
                seconds: 1.0,
                stopped,
                fingerprint: sw.fingerprint.clone(),
            };
            std::fs::write(
                cases.join(format!("{id}.json")),
                serde_json::to_string_pretty(&r).unwrap(),
            )
            .unwrap();
            done.push(r);
        }
    }
    safety::report::write_grid(&sw, &done).unwrap();
    safety::report::plot_grid(&sw, &done).unwrap();
    let mut crit = Vec::new();
    for (kmh, speeds) in [(60.0, [18.0, 20.0]), (80.0, [16.0, 17.0])] {
        let point = sw
            .grid_cases()
            .unwrap()
            .into_iter()
            .find(|p| (p["vehicle.speed"] * 3.6).round() == kmh)
            .map(|mut p| {
                p.remove("wind.U_ref");
                p
            })
            .unwrap();
        for (i, s) in speeds.iter().enumerate() {
            crit.push(CriticalResult {
                point: point.clone(),
                key: "overturning".into(),
                sample: Some(i as u64 + 1),
                seeds: vec![],
                critical: Critical {
                    speed: Some(*s),
                    index: Some("overturning".into()),
                    bracket: (s - 0.25, s + 0.25),
                    evaluations: 7,
                    status: Status::Found,
                },
            });
        }
    }
    safety::report::write_critical(&sw, &crit).unwrap();
    sw
}

/// A run CSV of one wheelset leaning over linearly (ΔP/P̄ reaches 0.5 t), a constant lateral
/// force `q` and a 2 Hz floor acceleration, 1 s at 1 ms, with its sidecar.
fn run_csv(path: &Path, q: f64, error: Option<&str>) {
    let mut s = String::from(
        "time,vehicle.contact[1].L.P,vehicle.contact[1].R.P,vehicle.contact[1].L.Q,\
         vehicle.contact[1].R.Q,vehicle.floor[1].ay\n",
    );
    for i in 0..=1000 {
        let t = i as f64 * 1e-3;
        let ay = 0.5 * (2.0 * std::f64::consts::PI * 2.0 * t).sin();
        s += &format!(
            "{t},{},{},{q},{q},{ay}\n",
            60e3 * (1.0 - 0.5 * t),
            60e3 * (1.0 + 0.5 * t)
        );
    }
    std::fs::write(path, s).unwrap();
    sidecar(path, 1.0, error);
}

/// Width, height and whether more than one colour is in the decoded pixels of a PNG
/// (8-bit RGB or RGBA, as Chromium writes its screenshots).
fn png_summary(bytes: &[u8]) -> (u32, u32, usize) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let mut pos = 8;
    let (mut w, mut h, mut channels) = (0u32, 0u32, 0usize);
    let mut idat = Vec::new();
    while pos + 8 <= bytes.len() {
        let len = u32::from_be_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
        let kind = &bytes[pos + 4..pos + 8];
        let data = &bytes[pos + 8..pos + 8 + len];
        match kind {
            b"IHDR" => {
                w = u32::from_be_bytes(data[0..4].try_into().unwrap());
                h = u32::from_be_bytes(data[4..8].try_into().unwrap());
                assert_eq!(data[8], 8, "bit depth");
                channels = match data[9] {
                    2 => 3,
                    6 => 4,
                    t => panic!("colour type {t}"),
                };
                assert_eq!(data[12], 0, "interlaced");
            }
            b"IDAT" => idat.extend_from_slice(data),
            _ => {}
        }
        pos += 12 + len;
    }
    let mut raw = Vec::new();
    flate2::read::ZlibDecoder::new(&idat[..])
        .read_to_end(&mut raw)
        .unwrap();
    let stride = w as usize * channels;
    assert_eq!(raw.len(), h as usize * (stride + 1), "decoded size");
    // Undo the per-row filters (PNG spec §9) to get the pixels.
    let mut prev = vec![0u8; stride];
    let mut colours = std::collections::HashSet::new();
    for row in raw.chunks(stride + 1) {
        let (f, line) = (row[0], &row[1..]);
        let mut cur = vec![0u8; stride];
        for i in 0..stride {
            let a = if i >= channels { cur[i - channels] } else { 0 };
            let b = prev[i];
            let c = if i >= channels { prev[i - channels] } else { 0 };
            let x = line[i];
            cur[i] = match f {
                0 => x,
                1 => x.wrapping_add(a),
                2 => x.wrapping_add(b),
                3 => x.wrapping_add(((a as u16 + b as u16) / 2) as u8),
                4 => {
                    let p = a as i16 + b as i16 - c as i16;
                    let (pa, pb, pc) = (
                        (p - a as i16).abs(),
                        (p - b as i16).abs(),
                        (p - c as i16).abs(),
                    );
                    let pred = if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        b
                    } else {
                        c
                    };
                    x.wrapping_add(pred)
                }
                f => panic!("filter {f}"),
            };
        }
        for px in cur.chunks(channels) {
            if colours.len() < 1000 {
                colours.insert(px[..3].to_vec());
            }
        }
        prev = cur;
    }
    (w, h, colours.len())
}

/// The text between `<tr data-key="KEY">` and its `</tr>` in `dom`, in the table after `from`.
fn row_of<'a>(dom: &'a str, from: usize, key: &str) -> &'a str {
    let tag = format!("<tr data-key=\"{key}\">");
    let a = dom[from..]
        .find(&tag)
        .unwrap_or_else(|| panic!("no row {key}"))
        + from;
    let b = dom[a..].find("</tr>").unwrap() + a;
    &dom[a..b]
}

#[test]
fn the_report_of_a_sweep_and_two_runs_renders_in_chromium() {
    if let Err(why) = ensure_chromium() {
        eprintln!("report test skipped: {why}");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let sw = finished_sweep(dir);
    let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
    run_csv(&a, 12e3, None);
    run_csv(&b, 55e3, Some(OVERTURNED));
    let html = dir.join("page/report.html");
    let o = Command::new(env!("CARGO_BIN_EXE_crosswind"))
        .arg("report")
        .arg(&sw.out)
        .arg("--runs")
        .arg(format!("high <pier> & wind={}", a.display()))
        .arg(format!("run b={}", b.display()))
        .arg("-o")
        .arg(&html)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        format!("crosswind: wrote {}\n", html.display())
    );
    let page = std::fs::read_to_string(&html).unwrap();
    // Self-contained: nothing to load from anywhere.
    for bad in ["<script", "<link", "src=", "href=", "@import", "url("] {
        assert!(!page.contains(bad), "{bad} in the page");
    }

    let url = format!("file://{}", html.display());
    let profile = dir.join("chromium-profile");
    let chromium = |extra: &[&str]| {
        let o = Command::new(CHROMIUM)
            .args([
                "--headless",
                "--disable-gpu",
                "--no-sandbox",
                "--hide-scrollbars",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .args(extra)
            .arg(&url)
            .output()
            .unwrap();
        assert!(o.status.success(), "chromium: {}", text(&o));
        o
    };
    let dom = String::from_utf8(chromium(&["--dump-dom"]).stdout).unwrap();
    assert!(
        dom.contains("<h1>Sweep sweep_small</h1>"),
        "{}",
        &dom[..dom.len().min(2000)]
    );
    // What was run.
    for fact in [
        "<th>Monte-Carlo samples</th><td>2 per point (wind.seed drawn independently, stream 0)</td>",
        "<th>grid</th><td>train speed: 60, 80 km/h; wind speed: 10, 20 m/s</td>",
        "<th>grid cases</th><td>8: 7 finished, 1 failed, 0 not run</td>",
        "<th>coupling</th><td>iterative, macro step 0.5 ms, start 0 s, stop 4 s</td>",
        "<td>vehicle</td><td><code>target/fmus/vehicle.fmu</code></td><td>fmi2 (Rust) 0.1.0</td><td><code>{0123-vehicle-guid}</code></td>",
        "<td>wind</td><td><code>target/fmus/wind.fmu</code></td><td>–</td><td><code>{4567-wind-guid}</code></td>",
        "<th>run “high &lt;pier&gt; &amp; wind”</th>",
    ] {
        assert!(dom.contains(fact), "no {fact}");
    }
    // The grid points' indices are grid.csv's means and deviations in engineering units, in
    // its row order, a mean over the limit marked.
    let grid = std::fs::read_to_string(sw.out.join("grid.csv")).unwrap();
    let mut r = csv::Reader::from_reader(grid.as_bytes());
    let head: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 4);
    let sweep_table = dom.find("<table class=\"indices\">").unwrap();
    for (key, scale, limit) in [
        ("q", 1e-3, 50.0),
        ("overturning", 1.0, 0.8),
        ("pier_uy", 1e3, 8.5),
    ] {
        let mut want = String::new();
        for rec in &rows {
            let v = |s: &str| rec[col(&format!("{key}_{s}"))].parse::<f64>().unwrap() * scale;
            let cell = format!("{:.3} ± {:.3}", v("mean"), v("std"));
            want += &if v("mean") > limit {
                format!("<td class=\"over\">{cell} *</td>")
            } else {
                format!("<td>{cell}</td>")
            };
        }
        want += &format!("<td class=\"limit\">{limit:.3}</td>");
        let row = row_of(&dom, sweep_table, key);
        assert!(row.ends_with(&want), "{key}: {row}\nwanted …{want}");
    }
    let heading = |i: usize| format!("{} (", &rows[i][col("point")]);
    assert!(dom.contains(&format!("<th>{}2 samples)</th>", heading(0))));
    assert!(dom.contains(&format!("<th>{}1 sample)</th>", heading(1))));
    // 80 km/h and 20 m/s: D = 0.4 + 0.5 + 0.04 + 0.01 k, over 0.8 in both samples.
    assert!(
        row_of(&dom, sweep_table, "overturning")
            .contains("<td class=\"over\">0.955 ± 0.007 *</td>")
    );
    // The critical speeds: median and 5–95 % of the two samples (type-7 quantiles).
    for line in [
        "<tr><td>train speed 60 km/h</td><td>Overturning factor D</td><td class=\"value\">19.00 m/s</td><td>18.10–19.90 m/s</td><td>2 of 2 found</td></tr>",
        "<tr><td>train speed 80 km/h</td><td>Overturning factor D</td><td class=\"value\">16.50 m/s</td><td>16.05–16.95 m/s</td><td>2 of 2 found</td></tr>",
    ] {
        assert!(dom.contains(line), "no {line}");
    }
    // The stopped and failed cases and runs, one readable line each.
    for line in [
        "<li>train speed 80 km/h, wind speed 20 m/s, sample 2: car overturned or derailed at t = 0.80 s (wheelset 1 lost both wheel loads at t = 0.7950 s)</li>",
        "<li>train speed 60 km/h, wind speed 20 m/s, sample 1: failed without a usable history: vehicle: fmi2DoStep returned fmi2Error at t = 0.0005 s</li>",
        "<li>run b: car overturned or derailed at t = 1.00 s (wheelset 1 lost both wheel loads at t = 0.7950 s)</li>",
    ] {
        assert!(dom.contains(line), "no {line}");
    }
    // The runs' table: Q is the constant lateral force in kN, over 50 kN for run b; the other
    // indices are those `crosswind evaluate` computes from the same CSV.
    let runs_table = dom.rfind("<table class=\"indices\">").unwrap();
    assert!(runs_table > sweep_table);
    assert!(dom[runs_table..].starts_with(
        "<table class=\"indices\">\n<thead><tr><th>index</th><th>unit</th><th>high &lt;pier&gt; &amp; wind</th><th>run b</th>"
    ));
    assert!(row_of(&dom, runs_table, "q").ends_with(
        "<td>kN</td><td>12.000</td><td class=\"over\">55.000 *</td><td class=\"limit\">50.000</td>"
    ));
    let e = safety::commands::evaluation_of(&a, "vehicle", "bridge", 0.0).unwrap();
    let d = e.get("offload").unwrap().value;
    assert!((d - 0.5).abs() < 2e-3, "{d}");
    assert!(row_of(&dom, runs_table, "offload").contains(&format!("<td>{d:.3}</td>")));
    // Every plot inlined: the folder's SVGs (safety zone first) and the runs' three histories.
    let svgs: Vec<PathBuf> = std::fs::read_dir(&sw.out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    assert_eq!(
        svgs.len(),
        1 + 2 * 3,
        "safety zone and 3 indices against 2 axes"
    );
    assert_eq!(dom.matches("<svg").count(), svgs.len() + 3);
    let first_plot = dom.find("<figure>").unwrap();
    assert!(dom[first_plot..].contains("Safety zone: critical wind speed"));
    assert!(
        dom[first_plot..].find("safety_zone.svg") < dom[first_plot..].find("q_vs_train_speed.svg")
    );
    assert!(
        dom.contains("paper &lt;Fig. 18&gt; &amp; co"),
        "the reference markers' legend"
    );
    assert!(dom.contains(
        "<figcaption>Wheel load P, wheelset 1 left (vehicle.contact[1].L.P)</figcaption>"
    ));

    let png = dir.join("report.png");
    chromium(&[
        &format!("--screenshot={}", png.display()),
        "--window-size=1280,2000",
    ]);
    let (w, h, colours) = png_summary(&std::fs::read(&png).unwrap());
    assert_eq!((w, h), (1280, 2000));
    assert!(colours > 20, "a blank page: {colours} colours");
    // Kept for a person to look at when REPORT_PNG names a file.
    if let Ok(keep) = std::env::var("REPORT_PNG") {
        std::fs::copy(&png, keep).unwrap();
        std::fs::copy(
            &html,
            Path::new(&std::env::var("REPORT_PNG").unwrap()).with_extension("html"),
        )
        .unwrap();
    }
}
