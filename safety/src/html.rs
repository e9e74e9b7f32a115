//! One self-contained HTML page per study (`crosswind report`): what was run, the indices
//! against the limits of the paper's Table 2, the critical speeds, the runs that stopped and
//! the plots. The page needs nothing beside it: the SVG plots are inlined, the style is in the
//! page, there are no scripts, fonts or links to fetch, so it opens from `file://` and can be
//! mailed as one file. Every text that comes from a file (labels, paths, FMU names, error
//! messages) is escaped.

use crate::commands::Reference;
use crate::indices::Evaluation;
use crate::report::{case_label, grid_summaries, point_label, readable_stop, shown};
use crate::sweep::{Case, CaseResult, SweepSpec, case_id, stop_reason};
use anyhow::{Context, Result, anyhow};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `s` with the five characters that HTML gives a meaning (`& < > " '`) written as entities,
/// so that a name from a file is shown as it is, in text and in attribute values alike.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A time as "2026-12-18 09:41 UTC" (seconds since 1970; the civil-from-days algorithm of
/// H. Hinnant's date library, proleptic Gregorian calendar).
pub fn utc(secs: i64) -> String {
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60
    )
}

/// When `path` was last written, as [`utc`]; None if the file system does not say.
fn modified(path: &Path) -> Option<String> {
    let t = std::fs::metadata(path).ok()?.modified().ok()?;
    let secs = t.duration_since(std::time::UNIX_EPOCH).ok()?.as_secs();
    Some(utc(secs as i64))
}

/// One FMU of a run, as its sidecar records it.
#[derive(Clone, Debug, PartialEq)]
pub struct FmuInfo {
    /// Instance name in the system.
    pub instance: String,
    /// FMU file.
    pub path: String,
    /// `generationTool` of its modelDescription.xml, when it has one.
    pub tool: Option<String>,
    /// Its GUID.
    pub guid: String,
}

/// What a run was, from the sidecar JSON `cosim run` writes beside its CSV (`<csv>.json`).
#[derive(Clone, Debug, PartialEq)]
pub struct RunInfo {
    /// The system description file.
    pub system_file: String,
    /// Version of the master that ran it.
    pub cosim: String,
    /// The FMUs.
    pub fmus: Vec<FmuInfo>,
    /// Coupling scheme.
    pub algorithm: String,
    /// Start time, s.
    pub start: f64,
    /// Stop time, s.
    pub stop: f64,
    /// Macro step, s.
    pub step: f64,
    /// CSV rows written.
    pub rows: u64,
    /// The error that stopped the run, if any.
    pub error: Option<String>,
    /// When the sidecar was written.
    pub written: Option<String>,
}

impl RunInfo {
    /// Reads the sidecar of `csv`; None when there is none (a CSV written by another tool).
    pub fn of_csv(csv: &Path) -> Result<Option<RunInfo>> {
        let path = cosim::output::sidecar_path(csv);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(anyhow!("cannot read {}: {e}", path.display())),
        };
        let v: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a sidecar JSON", path.display()))?;
        let mut info = RunInfo::from_json(&v).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        info.written = modified(&path);
        Ok(Some(info))
    }

    /// The fields of a sidecar's JSON; Err names the first one missing.
    pub fn from_json(v: &serde_json::Value) -> Result<RunInfo, String> {
        let text = |ptr: &str| -> Result<String, String> {
            match v.pointer(ptr) {
                Some(serde_json::Value::String(s)) => Ok(s.clone()),
                Some(other) => Ok(other.to_string()),
                None => Err(format!("no `{}`", &ptr[1..].replace('/', "."))),
            }
        };
        let number = |ptr: &str| -> Result<f64, String> {
            v.pointer(ptr)
                .and_then(serde_json::Value::as_f64)
                .ok_or_else(|| format!("no number `{}`", &ptr[1..].replace('/', ".")))
        };
        let fmus = v
            .pointer("/versions/fmus")
            .and_then(serde_json::Value::as_array)
            .ok_or("no `versions.fmus`")?
            .iter()
            .map(|f| {
                let s = |i: usize| f.get(i).and_then(serde_json::Value::as_str);
                Ok(FmuInfo {
                    instance: s(0).ok_or("versions.fmus: no instance name")?.into(),
                    path: s(1).unwrap_or_default().into(),
                    tool: s(2).map(String::from),
                    guid: s(3).unwrap_or_default().into(),
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(RunInfo {
            system_file: text("/system_file")?,
            cosim: text("/versions/cosim")?,
            fmus,
            algorithm: text("/settings/algorithm")?,
            start: number("/settings/start")?,
            stop: number("/settings/stop")?,
            step: number("/settings/step")?,
            rows: v
                .get("rows")
                .and_then(serde_json::Value::as_u64)
                .unwrap_or(0),
            error: v.get("error").and_then(|e| e.as_str()).map(String::from),
            written: None,
        })
    }
}

/// One value of the comparison table, in the unit of its row.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// The value (with seeds: the mean over the samples).
    pub value: f64,
    /// With seeds: the sample standard deviation.
    pub spread: Option<f64>,
    /// Over the limit of its row.
    pub over: bool,
}

/// One index of the comparison table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Index key (`q_over_p`, …).
    pub key: String,
    /// Its name.
    pub name: String,
    /// Unit of the row's values and limit (kN, mm, g, …).
    pub unit: String,
    /// Limit of the paper's Table 2, in `unit`.
    pub limit: Option<f64>,
    /// One cell per column (None: not evaluated there).
    pub cells: Vec<Option<Cell>>,
}

/// The indices of several runs or grid points side by side, with the limits of Table 2.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// Column headings: one per run or grid point, then the reference columns.
    pub columns: Vec<String>,
    /// One row per index.
    pub rows: Vec<Row>,
    /// What the cells are (printed under the table).
    pub note: String,
}

/// The index rows of `evals` in the order they first appear, with their display unit and
/// limit.
fn index_rows(evals: &[&Evaluation]) -> Vec<Row> {
    let mut rows: Vec<Row> = Vec::new();
    for e in evals {
        for i in &e.indices {
            if rows.iter().all(|r| r.key != i.key) {
                let unit = shown(&i.key, 0.0, &i.unit).1;
                rows.push(Row {
                    key: i.key.clone(),
                    name: i.name.clone(),
                    // A ratio reads better with a dash than with modelDescription's "1".
                    unit: if unit == "1" { "–".into() } else { unit },
                    limit: i.limit.map(|l| shown(&i.key, l, &i.unit).0),
                    cells: Vec::new(),
                });
            }
        }
    }
    rows
}

impl Comparison {
    /// Runs side by side (`crosswind compare`), then the reference columns (values already in
    /// the rows' units, never marked).
    pub fn of_runs(labels: &[String], evals: &[Evaluation], reference: &Reference) -> Comparison {
        let mut rows = index_rows(&evals.iter().collect::<Vec<_>>());
        for r in &mut rows {
            for e in evals {
                r.cells.push(e.get(&r.key).map(|i| Cell {
                    value: shown(&i.key, i.value, &i.unit).0,
                    spread: None,
                    over: i.utilisation().is_some_and(|u| u > 1.0),
                }));
            }
            for (_, col) in reference {
                r.cells.push(col.get(&r.key).map(|v| Cell {
                    value: *v,
                    spread: None,
                    over: false,
                }));
            }
        }
        Comparison {
            columns: labels
                .iter()
                .cloned()
                .chain(reference.iter().map(|r| r.0.clone()))
                .collect(),
            rows,
            note: "Values marked * exceed the limit of the paper's Table 2.".into(),
        }
    }

    /// The grid points of a sweep, each as the mean ± standard deviation over its samples
    /// (one value without seeds); a point is marked when its mean exceeds the limit.
    pub fn of_sweep(spec: &SweepSpec, done: &[CaseResult]) -> Comparison {
        let summaries = grid_summaries(spec, done);
        let seeded = spec.seed_spec().is_some();
        let mut rows = index_rows(&done.iter().map(|r| &r.evaluation).collect::<Vec<_>>());
        // The SI unit of each key, to convert the summaries as the rows were.
        let si: BTreeMap<&str, &str> = done
            .iter()
            .flat_map(|r| &r.evaluation.indices)
            .map(|i| (i.key.as_str(), i.unit.as_str()))
            .collect();
        for r in &mut rows {
            let unit = si.get(r.key.as_str()).copied().unwrap_or("");
            for (_, _, _, stats) in &summaries {
                r.cells.push(stats.get(&r.key).map(|s| {
                    let mean = shown(&r.key, s.mean, unit).0;
                    Cell {
                        value: mean,
                        spread: seeded.then(|| shown(&r.key, s.std, unit).0),
                        over: r.limit.is_some_and(|l| mean > l),
                    }
                }));
            }
        }
        let columns = summaries
            .iter()
            .map(|(p, n, stopped, _)| {
                let l = point_label(spec, p, None);
                let samples = if *n == 1 { "sample" } else { "samples" };
                match (seeded, *stopped) {
                    (true, 0) => format!("{l} ({n} {samples})"),
                    (true, s) => format!("{l} ({n} {samples}, {s} stopped)"),
                    (false, 0) => l,
                    (false, _) => format!("{l} (stopped)"),
                }
            })
            .collect();
        let note = if seeded {
            "Mean ± sample standard deviation over the seeds of each point; a value marked * \
             has its mean over the limit of the paper's Table 2. A stopped run's indices are of \
             its history before the stop (lower bounds)."
        } else {
            "Values marked * exceed the limit of the paper's Table 2. A stopped run's indices are \
             of its history before the stop (lower bounds)."
        };
        Comparison {
            columns,
            rows,
            note: note.into(),
        }
    }

    /// The table as HTML: one row per index, the limit in the last column.
    pub fn to_html(&self) -> String {
        let mut h = String::new();
        h.push_str("<div class=\"scroll\"><table class=\"indices\">\n<thead><tr><th>index</th><th>unit</th>");
        for c in &self.columns {
            let _ = write!(h, "<th>{}</th>", escape(c));
        }
        h.push_str("<th>limit (Table 2)</th></tr></thead>\n<tbody>\n");
        for r in &self.rows {
            let _ = write!(
                h,
                "<tr data-key=\"{}\"><th>{}</th><td>{}</td>",
                escape(&r.key),
                escape(&r.name),
                escape(&r.unit)
            );
            for c in &r.cells {
                match c {
                    None => h.push_str("<td class=\"none\">–</td>"),
                    Some(c) => {
                        let text = match c.spread {
                            Some(s) => format!("{:.3} ± {s:.3}", c.value),
                            None => format!("{:.3}", c.value),
                        };
                        if c.over {
                            let _ = write!(h, "<td class=\"over\">{text} *</td>");
                        } else {
                            let _ = write!(h, "<td>{text}</td>");
                        }
                    }
                }
            }
            match r.limit {
                Some(l) => {
                    let _ = write!(h, "<td class=\"limit\">{l:.3}</td>");
                }
                None => h.push_str("<td class=\"limit none\">–</td>"),
            }
            h.push_str("</tr>\n");
        }
        let _ = write!(
            h,
            "</tbody>\n</table></div>\n<p class=\"note\">{}</p>\n",
            escape(&self.note)
        );
        h
    }
}

/// One row of the critical-speed table.
#[derive(Clone, Debug, PartialEq)]
pub struct CriticalRow {
    /// The grid point, in the axes' display units.
    pub point: String,
    /// The index searched (its name where known).
    pub index: String,
    /// The critical value: the median with seeds, else the bracketed value or the bound.
    pub value: String,
    /// With seeds the 5–95 % range of the samples, else the final bracket.
    pub range: String,
    /// How the searches ended.
    pub searches: String,
}

/// The critical speeds of a sweep, as its critical.csv has them.
#[derive(Clone, Debug, PartialEq)]
pub struct CriticalTable {
    /// Unit of the critical axis.
    pub unit: String,
    /// Whether the rows summarise Monte-Carlo samples.
    pub seeded: bool,
    /// The rows.
    pub rows: Vec<CriticalRow>,
}

/// The unit inside the brackets of a heading such as `median [m/s]`.
fn unit_of(heading: &str) -> Option<String> {
    let a = heading.find('[')?;
    let b = heading[a..].find(']')? + a;
    Some(heading[a + 1..b].to_string())
}

/// A value of critical.csv with two decimals (the file keeps every digit).
fn two(v: &str) -> String {
    v.parse::<f64>()
        .map(|x| format!("{x:.2}"))
        .unwrap_or_else(|_| v.to_string())
}

impl CriticalTable {
    /// Reads a sweep's critical.csv (as `report::write_critical` writes it: with seeds one row
    /// per point and index with the median and 5–95 % range, without one row per search).
    /// `names` maps index keys to names.
    pub fn read(path: &Path, names: &BTreeMap<String, String>) -> Result<CriticalTable> {
        let mut r = csv::Reader::from_path(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let header: Vec<String> = r
            .headers()
            .with_context(|| path.display().to_string())?
            .iter()
            .map(String::from)
            .collect();
        let col = |name: &str| -> Result<usize> {
            header
                .iter()
                .position(|h| h == name || h.starts_with(&format!("{name} [")))
                .ok_or_else(|| anyhow!("{}: no column `{name}`", path.display()))
        };
        let seeded = header.iter().any(|h| h.starts_with("median ["));
        let unit = header
            .iter()
            .find(|h| h.starts_with("median [") || h.starts_with("critical ["))
            .and_then(|h| unit_of(h))
            .unwrap_or_default();
        let u = |v: String| {
            if unit.is_empty() || v.is_empty() || v == "–" {
                v
            } else {
                format!("{v} {unit}")
            }
        };
        let (point, index) = (col("point")?, col("index")?);
        let mut rows = Vec::new();
        for (n, rec) in r.records().enumerate() {
            let rec = rec.with_context(|| format!("{}: row {}", path.display(), n + 2))?;
            let f = |i: usize| rec.get(i).unwrap_or("").to_string();
            let key = f(index);
            let index_name = names.get(&key).cloned().unwrap_or(key);
            let row = if seeded {
                let (median, p05, p95) = (col("median")?, col("p05")?, col("p95")?);
                let count = |name: &str| -> Result<usize> {
                    Ok(f(col(name)?).parse::<usize>().unwrap_or(0))
                };
                let samples = count("samples")?;
                let mut searches = format!("{} of {samples} found", count("found")?);
                for (name, what) in [
                    ("below_range", "below the range"),
                    ("above_range", "above the range"),
                    ("failed", "failed"),
                ] {
                    let k = count(name)?;
                    if k > 0 {
                        let _ = write!(searches, ", {k} {what}");
                    }
                }
                let value = if f(median).is_empty() {
                    "no result".to_string()
                } else {
                    u(two(&f(median)))
                };
                let range = if f(p05).is_empty() {
                    "–".to_string()
                } else {
                    u(format!("{}–{}", two(&f(p05)), two(&f(p95))))
                };
                CriticalRow {
                    point: f(point),
                    index: index_name,
                    value,
                    range,
                    searches,
                }
            } else {
                let status = f(col("status")?);
                let (lo, hi) = (two(&f(col("bracket_lo")?)), two(&f(col("bracket_hi")?)));
                let value = match status.as_str() {
                    "found" => u(two(&f(col("critical")?))),
                    "below range" => u(format!("below {lo}")),
                    "above range" => u(format!("above {hi}")),
                    _ => "failed".to_string(),
                };
                let runs = f(col("runs")?);
                CriticalRow {
                    point: f(point),
                    index: index_name,
                    value,
                    range: u(format!("{lo}–{hi}")),
                    searches: format!("{status} after {runs} runs"),
                }
            };
            rows.push(row);
        }
        Ok(CriticalTable { unit, seeded, rows })
    }

    /// The table as HTML.
    pub fn to_html(&self) -> String {
        let mut h = String::from(
            "<div class=\"scroll\"><table class=\"critical\">\n<thead><tr><th>point</th><th>index</th>",
        );
        if self.seeded {
            h.push_str("<th>median</th><th>5–95 % of the samples</th><th>searches</th>");
        } else {
            h.push_str("<th>critical value</th><th>final bracket</th><th>search</th>");
        }
        h.push_str("</tr></thead>\n<tbody>\n");
        for r in &self.rows {
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td>{}</td><td class=\"value\">{}</td><td>{}</td><td>{}</td></tr>",
                escape(&r.point),
                escape(&r.index),
                escape(&r.value),
                escape(&r.range),
                escape(&r.searches)
            );
        }
        h.push_str("</tbody>\n</table></div>\n");
        if self.seeded {
            h.push_str(
                "<p class=\"note\">A search already over the limit at the low end of the range \
                 counts at that end, one still within it at the high end at that end: the median \
                 and the band are then bounds on that side.</p>\n",
            );
        }
        h
    }
}

/// A plot of the page: a caption and the SVG text inlined.
#[derive(Clone, Debug)]
pub struct Plot {
    /// Caption under the plot.
    pub caption: String,
    /// The SVG document (an `<svg>` element, without XML prolog).
    pub svg: String,
}

impl Plot {
    /// An SVG file as a plot; Err when it is not an SVG or carries scripts (the page runs
    /// none).
    pub fn from_file(path: &Path, caption: &str) -> Result<Plot> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        Plot::from_svg(&text, caption).map_err(|e| anyhow!("{}: {e}", path.display()))
    }

    /// SVG text as a plot (see [`Plot::from_file`]).
    pub fn from_svg(text: &str, caption: &str) -> Result<Plot, String> {
        let start = text
            .find("<svg")
            .ok_or("no <svg> element: not an SVG file")?;
        let svg = &text[start..];
        let lower = svg.to_ascii_lowercase();
        if lower.contains("<script") || lower.contains("<foreignobject") {
            return Err("the SVG holds a script or foreign content; not inlined".into());
        }
        Ok(Plot {
            caption: caption.to_string(),
            svg: svg.trim_end().to_string(),
        })
    }
}

/// Everything one page shows.
#[derive(Clone, Debug, Default)]
pub struct Page {
    /// Title (the `<title>` and the heading).
    pub title: String,
    /// What was run: (what, value) pairs, shown as a two-column table.
    pub facts: Vec<(String, String)>,
    /// The FMUs: (instance, file, generation tool, GUID).
    pub fmus: Vec<FmuInfo>,
    /// Comparison tables, each with a heading.
    pub comparisons: Vec<(String, Comparison)>,
    /// The critical speeds.
    pub critical: Option<CriticalTable>,
    /// Runs that stopped or failed, one readable line each.
    pub stopped: Vec<String>,
    /// Plots.
    pub plots: Vec<Plot>,
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1200px;padding:0 1em;\
color:#222;line-height:1.4}h1{font-size:1.6em;border-bottom:2px solid #1f77b4;padding-bottom:.2em}\
h2{font-size:1.25em;margin-top:1.6em}table{border-collapse:collapse;margin:.5em 0}\
th,td{border:1px solid #bbb;padding:.25em .6em;text-align:left;vertical-align:top}\
thead th{background:#eef3f8}table.indices td,table.critical td.value{text-align:right;\
font-variant-numeric:tabular-nums;white-space:nowrap}td.over{background:#fbdada;color:#a00;\
font-weight:bold}td.limit{background:#f4f4f4}td.none{color:#999;text-align:center}\
.scroll{overflow-x:auto}.note{color:#555;font-size:.9em}ul.stopped li{margin:.2em 0}\
figure{margin:1em 0}figure svg{max-width:100%;height:auto;border:1px solid #ddd}\
figcaption{color:#555;font-size:.9em}code{font-size:.95em}";

impl Page {
    /// The page as one HTML document.
    pub fn to_html(&self) -> String {
        let mut h = String::new();
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>{t}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n",
            t = escape(&self.title)
        );
        h.push_str("<h2 id=\"run\">What was run</h2>\n<table class=\"facts\">\n");
        for (k, v) in &self.facts {
            let _ = writeln!(h, "<tr><th>{}</th><td>{}</td></tr>", escape(k), escape(v));
        }
        h.push_str("</table>\n");
        if !self.fmus.is_empty() {
            h.push_str(
                "<table class=\"fmus\">\n<thead><tr><th>instance</th><th>FMU</th>\
                 <th>generation tool</th><th>GUID</th></tr></thead>\n<tbody>\n",
            );
            for f in &self.fmus {
                let _ = writeln!(
                    h,
                    "<tr><td>{}</td><td><code>{}</code></td><td>{}</td><td><code>{}</code></td></tr>",
                    escape(&f.instance),
                    escape(&f.path),
                    escape(f.tool.as_deref().unwrap_or("–")),
                    escape(&f.guid)
                );
            }
            h.push_str("</tbody>\n</table>\n");
        }
        for (i, (heading, c)) in self.comparisons.iter().enumerate() {
            let _ = write!(
                h,
                "<h2 id=\"indices-{}\">{}</h2>\n{}",
                i + 1,
                escape(heading),
                c.to_html()
            );
            // The critical speeds belong to the sweep, whose table comes first.
            if i == 0
                && let Some(c) = &self.critical
            {
                let _ = write!(
                    h,
                    "<h2 id=\"critical\">Critical speeds</h2>\n{}",
                    c.to_html()
                );
            }
        }
        if self.comparisons.is_empty()
            && let Some(c) = &self.critical
        {
            let _ = write!(
                h,
                "<h2 id=\"critical\">Critical speeds</h2>\n{}",
                c.to_html()
            );
        }
        if !self.stopped.is_empty() {
            h.push_str("<h2 id=\"stopped\">Runs that stopped</h2>\n<ul class=\"stopped\">\n");
            for l in &self.stopped {
                let _ = writeln!(h, "<li>{}</li>", escape(l));
            }
            h.push_str("</ul>\n");
        }
        if !self.plots.is_empty() {
            h.push_str("<h2 id=\"plots\">Plots</h2>\n");
            for p in &self.plots {
                let _ = write!(
                    h,
                    "<figure>\n{}\n<figcaption>{}</figcaption>\n</figure>\n",
                    p.svg,
                    escape(&p.caption)
                );
            }
        }
        let _ = write!(
            h,
            "<p class=\"note\">Written by crosswind {} on {}.</p>\n</body>\n</html>\n",
            env!("CARGO_PKG_VERSION"),
            utc(std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs() as i64)
                .unwrap_or(0))
        );
        h
    }
}

/// What `crosswind sweep` leaves in its output folder as `sweep.json`, so that the folder alone
/// says what was swept: the specification file it ran and its content as parsed.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepRecord {
    /// The sweep specification file, as it was given.
    pub specification: String,
    /// Its content.
    pub sweep: SweepSpec,
}

/// Writes `<output>/sweep.json` ([`SweepRecord`]) for `sw`, replacing an older one.
pub fn write_record(sw: &crate::sweep::Sweep) -> Result<PathBuf> {
    std::fs::create_dir_all(&sw.out)
        .with_context(|| format!("cannot create {}", sw.out.display()))?;
    let path = sw.out.join("sweep.json");
    let rec = SweepRecord {
        specification: sw.file.display().to_string(),
        sweep: sw.spec.clone(),
    };
    let tmp = path.with_extension("json.part");
    std::fs::write(&tmp, serde_json::to_string_pretty(&rec)?)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

/// A finished sweep folder read back: the specification, the grid cases that finished and
/// those that did not.
pub struct SweepFolder {
    /// The output folder.
    pub dir: PathBuf,
    /// The sweep specification file.
    pub specification: String,
    /// Its content.
    pub spec: SweepSpec,
    /// Every finished grid case (all samples), in grid order.
    pub done: Vec<CaseResult>,
    /// Grid cases that ran but left no result: (case, why, from its sidecar).
    pub failed: Vec<(Case, String)>,
    /// Grid cases not run (yet).
    pub missing: usize,
}

impl SweepFolder {
    /// Reads a sweep from its output folder (its `sweep.json`) or from its specification file
    /// (the folder it names). The cases are read as the folder holds them, whatever build
    /// computed them (the report shows their fingerprints' count).
    pub fn read(path: &Path) -> Result<SweepFolder> {
        let (dir, specification, spec) = if path.is_dir() {
            let rec = path.join("sweep.json");
            let text = std::fs::read_to_string(&rec).map_err(|e| {
                anyhow!(
                    "cannot read {}: {e} (a folder written by an older `crosswind sweep`; give \
                     the sweep specification instead)",
                    rec.display()
                )
            })?;
            let r: SweepRecord =
                serde_json::from_str(&text).map_err(|e| anyhow!("{}: {e}", rec.display()))?;
            (path.to_path_buf(), r.specification, r.sweep)
        } else {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            let de = &mut serde_json::Deserializer::from_str(&text);
            let spec: SweepSpec = serde_path_to_error::deserialize(de)
                .map_err(|e| anyhow!("{}: {}: {}", path.display(), e.path(), e.inner()))?;
            let dir = path.parent().unwrap_or(Path::new(".")).join(&spec.output);
            (dir, path.display().to_string(), spec)
        };
        let cases = dir.join("cases");
        let mut done = Vec::new();
        let mut failed = Vec::new();
        let mut missing = 0;
        for p in spec.grid_cases()? {
            for (_, c) in spec.samples_of(&p) {
                let id = case_id(&c);
                let json = cases.join(format!("{id}.json"));
                if let Ok(text) = std::fs::read_to_string(&json) {
                    let r: CaseResult = serde_json::from_str(&text)
                        .map_err(|e| anyhow!("{}: {e}", json.display()))?;
                    done.push(r);
                    continue;
                }
                let csv = cases.join(format!("{id}.csv"));
                match RunInfo::of_csv(&csv).ok().flatten().and_then(|i| i.error) {
                    Some(e) => failed.push((c, stop_reason(&e))),
                    None => missing += 1,
                }
            }
        }
        Ok(SweepFolder {
            dir,
            specification,
            spec,
            done,
            failed,
            missing,
        })
    }

    /// The sweep's page: what ran, the grid points' indices, the critical speeds, the stopped
    /// and failed cases, and every SVG of the folder (the safety zone first).
    pub fn page(&self) -> Result<Page> {
        let spec = &self.spec;
        let mut facts = vec![
            (
                "sweep specification".to_string(),
                self.specification.clone(),
            ),
            ("output folder".to_string(), self.dir.display().to_string()),
        ];
        let axes: Vec<String> = spec
            .grid
            .iter()
            .map(|a| {
                let pts = a.points().unwrap_or_default();
                let unit = a.unit.clone().filter(|u| u != "1").unwrap_or_default();
                let shown: Vec<String> = pts
                    .iter()
                    .map(|v| {
                        let s = v * a.scale.unwrap_or(1.0);
                        format!("{}", (s * 1e4).round() / 1e4)
                    })
                    .collect();
                format!("{}: {} {unit}", a.label, shown.join(", "))
                    .trim()
                    .to_string()
            })
            .collect();
        if !axes.is_empty() {
            facts.push(("grid".into(), axes.join("; ")));
        }
        if let Some(c) = &spec.critical {
            let scale = c.axis.scale.unwrap_or(1.0);
            let unit = c.axis.unit.clone().unwrap_or_default();
            facts.push((
                "critical search".into(),
                format!(
                    "{} between {} and {} {unit}, to within {} {unit}",
                    c.axis.label,
                    c.lo * scale,
                    c.hi * scale,
                    c.tolerance * scale
                ),
            ));
        }
        match spec.seed_spec() {
            Some(s) => facts.push((
                "Monte-Carlo samples".into(),
                format!(
                    "{} per point ({} drawn independently, stream {})",
                    s.count,
                    s.targets().join(", "),
                    s.stream
                ),
            )),
            None => facts.push((
                "Monte-Carlo samples".into(),
                "none (the base system's seeds)".into(),
            )),
        }
        let total = self.done.len() + self.failed.len() + self.missing;
        facts.push((
            "grid cases".into(),
            format!(
                "{total}: {} finished, {} failed, {} not run",
                self.done.len(),
                self.failed.len(),
                self.missing
            ),
        ));
        let mut prints: Vec<&str> = self.done.iter().map(|r| r.fingerprint.as_str()).collect();
        prints.sort_unstable();
        prints.dedup();
        if prints.len() > 1 {
            facts.push((
                "builds".into(),
                format!(
                    "the finished cases were computed by {} different builds or settings",
                    prints.len()
                ),
            ));
        }
        // The run settings as the cases' sidecars recorded them (the first one for the FMUs).
        let infos: Vec<RunInfo> = self
            .done
            .iter()
            // The folder's own copy: a case's `csv` is as the sweep's working folder saw it.
            .filter_map(|r| {
                let csv = self.dir.join("cases").join(format!("{}.csv", r.id));
                RunInfo::of_csv(&csv).ok().flatten()
            })
            .collect();
        let mut fmus = Vec::new();
        if let Some(first) = infos.first() {
            facts.push(("base system".into(), first.system_file.clone()));
            let (lo, hi) = infos.iter().fold((f64::INFINITY, 0.0f64), |(a, b), i| {
                (a.min(i.stop), b.max(i.stop))
            });
            let stop = if (hi - lo).abs() < 1e-12 {
                format!("{hi} s")
            } else {
                format!("{lo:.3}–{hi:.3} s (by case)")
            };
            facts.push((
                "coupling".into(),
                format!(
                    "{}, macro step {} ms, start {} s, stop {stop}",
                    first.algorithm,
                    first.step * 1e3,
                    first.start
                ),
            ));
            facts.push(("cosim".into(), first.cosim.clone()));
            fmus = first.fmus.clone();
            let mut dates: Vec<&String> = infos.iter().filter_map(|i| i.written.as_ref()).collect();
            dates.sort();
            if let (Some(a), Some(b)) = (dates.first(), dates.last()) {
                facts.push((
                    "cases written".into(),
                    if a == b {
                        a.to_string()
                    } else {
                        format!("{a} to {b}")
                    },
                ));
            }
        }
        let mut comparisons = Vec::new();
        if !self.done.is_empty() {
            comparisons.push((
                "Indices at the grid points against the limits of Table 2".to_string(),
                Comparison::of_sweep(spec, &self.done),
            ));
        }
        let critical_csv = self.dir.join("critical.csv");
        let critical = if spec.critical.is_some() && critical_csv.exists() {
            let names: BTreeMap<String, String> = self
                .done
                .iter()
                .flat_map(|r| &r.evaluation.indices)
                .map(|i| (i.key.clone(), i.name.clone()))
                .collect();
            Some(CriticalTable::read(&critical_csv, &names)?)
        } else {
            None
        };
        let mut stopped: Vec<String> = self
            .done
            .iter()
            .filter_map(|r| {
                let s = r.stopped.as_ref()?;
                Some(format!(
                    "{}: {}",
                    case_label(spec, &r.parameters),
                    readable_stop(s.at, &s.error)
                ))
            })
            .collect();
        stopped.extend(self.failed.iter().map(|(c, why)| {
            format!(
                "{}: failed without a usable history: {why}",
                case_label(spec, c)
            )
        }));
        let mut svgs: Vec<PathBuf> = std::fs::read_dir(&self.dir)
            .with_context(|| format!("cannot read {}", self.dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "svg"))
            .collect();
        // The safety zone first: it is the study's answer; the others in name order.
        svgs.sort_by_key(|p| {
            (
                p.file_name().is_none_or(|n| n != "safety_zone.svg"),
                p.clone(),
            )
        });
        let plots = svgs
            .iter()
            .map(|p| {
                let name = p.file_name().unwrap_or_default().to_string_lossy();
                Plot::from_file(p, &name)
            })
            .collect::<Result<Vec<_>>>()?;
        let title = Path::new(&self.specification)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.specification.clone());
        Ok(Page {
            title: format!("Sweep {title}"),
            facts,
            fmus,
            comparisons,
            critical,
            stopped,
            plots,
        })
    }
}

/// The time histories a runs page plots when none are asked for: the wheel loads of the
/// leading wheelset and the floor's lateral acceleration above the leading bogie.
pub fn default_plots(vehicle: &str) -> Vec<String> {
    ["contact[1].L.P", "contact[1].R.P", "floor[1].ay"]
        .iter()
        .map(|p| format!("{vehicle}.{p}"))
        .collect()
}

/// A page of runs (`crosswind report --runs`): each run's file and sidecar, their indices side
/// by side with the reference columns, the runs that stopped, and one time-history plot per
/// variable of `plots` (over every run that has it; a variable no run has is an error).
/// `explicit`: the plots were asked for by name (a default one that no run has is left out).
pub fn runs_page(
    runs: &[(String, PathBuf)],
    evaluate: &dyn Fn(&Path) -> Result<Evaluation>,
    reference: &Reference,
    plots: &[String],
    explicit: bool,
) -> Result<Page> {
    let mut facts = Vec::new();
    let mut fmus: Vec<FmuInfo> = Vec::new();
    let mut evals = Vec::new();
    let mut stopped = Vec::new();
    let mut tables = Vec::new();
    for (label, csv) in runs {
        let table = crate::results::Table::read(csv).map_err(|e| anyhow!(e))?;
        let info = RunInfo::of_csv(csv)?;
        let mut what = csv.display().to_string();
        if let Some(i) = &info {
            let _ = write!(
                what,
                " (system {}; {}, macro step {} ms, {}–{} s, {} rows; cosim {}{})",
                i.system_file,
                i.algorithm,
                i.step * 1e3,
                i.start,
                i.stop,
                i.rows,
                i.cosim,
                i.written
                    .as_ref()
                    .map(|w| format!("; written {w}"))
                    .unwrap_or_default()
            );
            for f in &i.fmus {
                if !fmus.contains(f) {
                    fmus.push(f.clone());
                }
            }
            if let Some(e) = &i.error {
                let at = table.time.last().copied().unwrap_or(i.start);
                stopped.push(format!("{label}: {}", readable_stop(at, &stop_reason(e))));
            }
        } else {
            what.push_str(" (no sidecar JSON beside it)");
        }
        facts.push((format!("run “{label}”"), what));
        evals.push(evaluate(csv)?);
        tables.push(table);
    }
    let labels: Vec<String> = runs.iter().map(|r| r.0.clone()).collect();
    let comparison = Comparison::of_runs(&labels, &evals, reference);
    let mut figures = Vec::new();
    for var in plots {
        let d = crate::units::describe(var, None);
        let series: Vec<crate::plot::Series> = runs
            .iter()
            .zip(&tables)
            .filter_map(|((label, _), t)| {
                let y = t.col(var)?;
                Some(crate::plot::Series {
                    name: label.clone(),
                    points: t
                        .time
                        .iter()
                        .copied()
                        .zip(y.iter().map(|v| v * d.scale))
                        .collect(),
                })
            })
            .collect();
        if series.is_empty() {
            if explicit {
                return Err(anyhow!("--plot {var}: no run has a column `{var}`"));
            }
            continue;
        }
        let chart = crate::plot::Chart {
            title: d.title.clone(),
            x_label: "time [s]".into(),
            y_label: format!("{} [{}]", d.title, d.unit),
            series,
            ..Default::default()
        };
        let svg = chart.svg_string(var).map_err(|e| anyhow!(e))?;
        figures
            .push(Plot::from_svg(&svg, &format!("{} ({var})", d.title)).map_err(|e| anyhow!(e))?);
    }
    Ok(Page {
        title: format!("Runs {}", labels.join(", ")),
        facts,
        fmus,
        comparisons: vec![(
            "Indices of the runs against the limits of Table 2".to_string(),
            comparison,
        )],
        critical: None,
        stopped,
        plots: figures,
    })
}

impl Page {
    /// `other`'s sections after this page's (a sweep and some runs on one page).
    pub fn append(&mut self, other: Page) {
        self.facts.extend(other.facts);
        for f in other.fmus {
            if !self.fmus.contains(&f) {
                self.fmus.push(f);
            }
        }
        self.comparisons.extend(other.comparisons);
        if self.critical.is_none() {
            self.critical = other.critical;
        }
        self.stopped.extend(other.stopped);
        self.plots.extend(other.plots);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::indices::IndexValue;

    fn index(key: &str, name: &str, value: f64, limit: Option<f64>, unit: &str) -> IndexValue {
        IndexValue {
            key: key.into(),
            name: name.into(),
            value,
            limit,
            unit: unit.into(),
        }
    }

    #[test]
    fn text_from_files_is_escaped() {
        assert_eq!(
            escape(r#"a<b & "c" 'd'>"#),
            "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;"
        );
        let page = Page {
            title: "<script>alert(1)</script>".into(),
            facts: vec![("system".into(), "a&b<c>.json".into())],
            fmus: vec![FmuInfo {
                instance: "v<1>".into(),
                path: "x&y.fmu".into(),
                tool: None,
                guid: "{g}".into(),
            }],
            stopped: vec!["80 km/h & <b>: stopped".into()],
            ..Default::default()
        };
        let h = page.to_html();
        assert!(!h.contains("<script>"), "{h}");
        assert!(h.contains("<title>&lt;script&gt;alert(1)&lt;/script&gt;</title>"));
        assert!(h.contains("<td>a&amp;b&lt;c&gt;.json</td>"));
        assert!(h.contains("<td>v&lt;1&gt;</td><td><code>x&amp;y.fmu</code></td><td>–</td>"));
        assert!(h.contains("<li>80 km/h &amp; &lt;b&gt;: stopped</li>"));
        // Nothing to fetch: no scripts, links, external images or fonts.
        for bad in ["<script", "<link", "src=", "href=", "@import", "url("] {
            assert!(!h.contains(bad), "{bad} in {h}");
        }
    }

    #[test]
    fn the_comparison_shows_engineering_units_limits_and_marks_exceedances() {
        let run = |q: f64, d: f64| Evaluation {
            indices: vec![
                index("q", "Lateral wheel-rail force Q", q, Some(50e3), "N"),
                index("overturning", "Overturning factor D", d, Some(0.8), "1"),
                index(
                    "body_lateral_accel",
                    "Car-body lateral acceleration",
                    0.25 * crate::indices::G,
                    Some(0.2 * crate::indices::G),
                    "m/s2",
                ),
                index(
                    "pier_uy",
                    "Pier-top lateral displacement",
                    4.99e-3,
                    Some(8.5e-3),
                    "m",
                ),
            ],
        };
        let reference: Reference =
            vec![("paper <Table 4>".into(), [("q".to_string(), 12.5)].into())];
        let c = Comparison::of_runs(
            &["high & pier".into(), "short".into()],
            &[run(28_970.0, 0.735), run(61_000.0, 0.81)],
            &reference,
        );
        assert_eq!(c.columns, ["high & pier", "short", "paper <Table 4>"]);
        assert_eq!(c.rows.len(), 4);
        let q = &c.rows[0];
        assert_eq!((q.unit.as_str(), q.limit), ("kN", Some(50.0)));
        assert_eq!(
            q.cells,
            [
                Some(Cell {
                    value: 28.97,
                    spread: None,
                    over: false
                }),
                Some(Cell {
                    value: 61.0,
                    spread: None,
                    over: true
                }),
                Some(Cell {
                    value: 12.5,
                    spread: None,
                    over: false
                }),
            ]
        );
        assert_eq!(c.rows[2].unit, "g");
        assert_eq!(c.rows[3].unit, "mm");
        let span = Comparison::of_runs(
            &["a".into()],
            &[Evaluation {
                indices: vec![index(
                    "span_ay",
                    "Span acceleration",
                    0.5,
                    Some(1.3),
                    "m/s2",
                )],
            }],
            &Vec::new(),
        );
        assert_eq!(span.rows[0].unit, "m/s²");
        let h = c.to_html();
        assert!(h.contains("<th>high &amp; pier</th><th>short</th><th>paper &lt;Table 4&gt;</th><th>limit (Table 2)</th>"), "{h}");
        assert!(
            h.contains(
                "<tr data-key=\"q\"><th>Lateral wheel-rail force Q</th><td>kN</td>\
                 <td>28.970</td><td class=\"over\">61.000 *</td><td>12.500</td>\
                 <td class=\"limit\">50.000</td></tr>"
            ),
            "{h}"
        );
        assert!(
            h.contains(
                "<tr data-key=\"overturning\"><th>Overturning factor D</th><td>–</td>\
                 <td>0.735</td><td class=\"over\">0.810 *</td><td class=\"none\">–</td>\
                 <td class=\"limit\">0.800</td></tr>"
            ),
            "{h}"
        );
        assert!(h.contains("<td class=\"over\">0.250 *</td>"), "{h}");
        assert!(h.contains("<td>4.990</td>"), "{h}");
    }

    #[test]
    fn critical_tables_read_both_forms_of_critical_csv() {
        let dir = tempfile::tempdir().unwrap();
        let names: BTreeMap<String, String> = [(
            "overturning".to_string(),
            "Overturning factor D".to_string(),
        )]
        .into();
        let seeded = dir.path().join("seeded.csv");
        std::fs::write(
            &seeded,
            "point,index,samples,found,below_range,above_range,failed,median [m/s],p05 [m/s],\
             p95 [m/s],mean [m/s],std [m/s],min [m/s],max [m/s]\n\
             train speed 80 km/h,overturning,5,3,0,1,1,23.0004,20.3,37.6,1,1,1,1\n\
             \"train speed 60 km/h, pier <b>\",first index to exceed,2,0,0,0,2,,,,,,,\n",
        )
        .unwrap();
        let t = CriticalTable::read(&seeded, &names).unwrap();
        assert!(t.seeded);
        assert_eq!(t.unit, "m/s");
        assert_eq!(
            t.rows[0],
            CriticalRow {
                point: "train speed 80 km/h".into(),
                index: "Overturning factor D".into(),
                value: "23.00 m/s".into(),
                range: "20.30–37.60 m/s".into(),
                searches: "3 of 5 found, 1 above the range, 1 failed".into(),
            }
        );
        assert_eq!(t.rows[1].value, "no result");
        assert_eq!(t.rows[1].range, "–");
        let h = t.to_html();
        assert!(
            h.contains("<td>train speed 60 km/h, pier &lt;b&gt;</td>"),
            "{h}"
        );
        assert!(h.contains("<td class=\"value\">23.00 m/s</td><td>20.30–37.60 m/s</td>"));

        let single = dir.path().join("single.csv");
        std::fs::write(
            &single,
            "point,index,critical [m/s],status,bracket_lo [m/s],bracket_hi [m/s],runs,exceeded_by\n\
             train speed 80 km/h,overturning,19.84375,found,19.6875,20,7,overturning\n\
             train speed 100 km/h,overturning,none,below range,0,0,1,overturning\n",
        )
        .unwrap();
        let t = CriticalTable::read(&single, &names).unwrap();
        assert!(!t.seeded);
        assert_eq!(t.rows[0].value, "19.84 m/s");
        assert_eq!(t.rows[0].range, "19.69–20.00 m/s");
        assert_eq!(t.rows[0].searches, "found after 7 runs");
        assert_eq!(t.rows[1].value, "below 0.00 m/s");
    }

    #[test]
    fn sidecars_give_the_run_s_settings_and_fmus() {
        let v = serde_json::json!({
            "system_file": "examples/a.json",
            "settings": {"algorithm": "iterative", "start": 0.0, "stop": 5.5, "step": 0.0005},
            "versions": {"cosim": "0.1.0", "fmus": [["vehicle", "target/fmus/vehicle.fmu", "fmi2 0.1", "{abc}"]]},
            "rows": 5501,
            "error": null
        });
        let i = RunInfo::from_json(&v).unwrap();
        assert_eq!(i.algorithm, "iterative");
        assert_eq!((i.stop, i.step, i.rows), (5.5, 0.0005, 5501));
        assert_eq!(i.fmus[0].guid, "{abc}");
        assert_eq!(i.fmus[0].tool.as_deref(), Some("fmi2 0.1"));
        assert_eq!(i.error, None);
        let e = RunInfo::from_json(&serde_json::json!({"system_file": "a"})).unwrap_err();
        assert_eq!(e, "no `versions.fmus`");
    }

    #[test]
    fn a_sweep_without_seeds_shows_one_value_per_point_and_says_which_stopped() {
        let spec: SweepSpec = serde_json::from_value(serde_json::json!({
            "system": "s.json", "output": "out",
            "grid": [{"label": "train speed", "targets": ["vehicle.speed"],
                      "values": [16.666667, 22.222222], "scale": 3.6, "unit": "km/h"}]
        }))
        .unwrap();
        let case = |v: f64, d: f64, stopped: bool| CaseResult {
            id: String::new(),
            parameters: [("vehicle.speed".to_string(), v)].into(),
            evaluation: Evaluation {
                indices: vec![index(
                    "overturning",
                    "Overturning factor D",
                    d,
                    Some(0.8),
                    "1",
                )],
            },
            csv: String::new(),
            seconds: 0.0,
            stopped: stopped.then(|| crate::sweep::Stopped {
                at: 1.0,
                evaluated_until: 0.95,
                error: "x".into(),
            }),
            fingerprint: String::new(),
        };
        let c = Comparison::of_sweep(
            &spec,
            &[case(16.666667, 0.5, false), case(22.222222, 0.9, true)],
        );
        assert_eq!(
            c.columns,
            ["train speed 60 km/h", "train speed 80 km/h (stopped)"]
        );
        assert_eq!(
            c.rows[0].cells,
            [
                Some(Cell {
                    value: 0.5,
                    spread: None,
                    over: false
                }),
                Some(Cell {
                    value: 0.9,
                    spread: None,
                    over: true
                }),
            ]
        );
        assert!(
            c.to_html()
                .contains("<td>0.500</td><td class=\"over\">0.900 *</td>")
        );
    }

    #[test]
    fn a_folder_without_its_record_names_the_file_and_the_way_out() {
        let dir = tempfile::tempdir().unwrap();
        let e = SweepFolder::read(dir.path()).err().unwrap().to_string();
        assert!(
            e.starts_with(&format!(
                "cannot read {}",
                dir.path().join("sweep.json").display()
            )) && e.ends_with("give the sweep specification instead)"),
            "{e}"
        );
    }

    #[test]
    fn utc_dates_follow_the_calendar() {
        assert_eq!(utc(0), "1970-01-01 00:00 UTC");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00 UTC");
        assert_eq!(utc(1_797_586_500), "2026-12-18 09:35 UTC");
    }

    #[test]
    fn only_plain_svg_is_inlined() {
        let p = Plot::from_svg("<?xml version=\"1.0\"?>\n<svg width=\"10\"></svg>\n", "a").unwrap();
        assert_eq!(p.svg, "<svg width=\"10\"></svg>");
        assert!(Plot::from_svg("<svg><script>x()</script></svg>", "a").is_err());
        assert!(Plot::from_svg("not a plot", "a").is_err());
    }
}
