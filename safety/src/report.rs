//! What a sweep writes: grid.csv (and samples.csv with seeds), critical.csv (and
//! critical_seeds.csv with seeds), the index-against-axis plots and the safety zone. The CSV
//! files are written with the `csv` crate (fields with commas are quoted), each to a
//! temporary file renamed into place, so a reader never sees half a table.

use crate::critical::Status;
use crate::plot::{Band, Chart, Markers, Series};
use crate::stats::{Summary, summarize};
use crate::sweep::{Axis, Case, CaseResult, CriticalResult, Sweep, SweepSpec};
use anyhow::{Result, anyhow};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Value in the unit of the paper's tables (kN, mm, g for the car-body acceleration), and
/// that unit.
pub fn shown(key: &str, v: f64, unit: &str) -> (f64, String) {
    match (key, unit) {
        ("body_lateral_accel", _) => (v / crate::indices::G, "g".into()),
        (_, "N") => (v / 1e3, "kN".into()),
        (_, "m") => (v * 1e3, "mm".into()),
        // modelDescription's ASCII spelling, for a person.
        (_, "m/s2") => (v, "m/s²".into()),
        (_, u) => (v, u.to_string()),
    }
}

/// Writes rows to `path` through a temporary file in the same folder, renamed into place
/// (cosim's sweep engine: the temporary file is named after this process, so a sweep killed
/// mid-write leaves nothing a later one takes for a table, and the next one removes it).
fn write_csv(path: &Path, header: &[String], rows: &[Vec<String>]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for r in rows {
        w.write_record(r)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| anyhow!("cannot write {}: {e}", path.display()))?;
    cosim::sweep::engine::write_atomic(path, &bytes)
}

fn num(v: f64) -> String {
    format!("{v}")
}

/// A grid point named in the axes' display units, e.g. "train speed 80 km/h, wind speed
/// 10 m/s" (the critical axis, when given, is left out).
pub fn point_label(sw: &SweepSpec, point: &Case, skip: Option<&Axis>) -> String {
    let mut parts = Vec::new();
    for axis in &sw.grid {
        if skip.is_some_and(|s| s.targets == axis.targets) {
            continue;
        }
        if let Some(v) = sw.shown(axis, point) {
            // A dimensionless axis ("1", as in modelDescription units) reads better bare.
            let unit = axis.unit.clone().filter(|u| u != "1").unwrap_or_default();
            parts.push(
                format!("{} {} {unit}", axis.label, round_shown(v))
                    .trim()
                    .to_string(),
            );
        }
    }
    if parts.is_empty() {
        "base".into()
    } else {
        parts.join(", ")
    }
}

/// A case named for a person: its grid point in display units and, with seeds, its sample,
/// e.g. "train speed 80 km/h, wind speed 20 m/s, sample 2".
pub fn case_label(sw: &SweepSpec, case: &Case) -> String {
    let mut label = point_label(sw, &sw.point_of(case), None);
    if let Some(spec) = sw.seed_spec() {
        let sample = spec.samples().into_iter().find(|(_, seeds)| {
            seeds
                .iter()
                .all(|(t, v)| case.get(t) == Some(&f64::from(*v)))
        });
        if let Some((k, _)) = sample {
            label += &format!(", sample {k}");
        }
    }
    label
}

/// Why a run stopped, as one line: a car that left the track says so, with the wheelset that
/// lost its loads first; other reasons keep the FMU's own message.
pub fn readable_stop(at: f64, reason: &str) -> String {
    if reason.contains("the car has left the track") {
        let lost = reason
            .split("(wheelset ")
            .nth(1)
            .and_then(|r| r.split_once(" lost both wheel loads at t = "))
            .map(|(k, t)| {
                let t = t.trim_end_matches(|c: char| !c.is_ascii_digit());
                format!(" (wheelset {k} lost both wheel loads at t = {t} s)")
            })
            .or_else(|| {
                // Without the contact history the FMU names the wheelset that moved too far.
                let k = reason
                    .split("wheelset ")
                    .nth(1)?
                    .split_once(" displaced")?
                    .0;
                Some(format!(" (wheelset {k} left its running position)"))
            })
            .unwrap_or_default();
        return format!("car overturned or derailed at t = {at:.2} s{lost}");
    }
    // "instance: fmi2DoStep returned fmi2Error at t = …: <FMU message>": keep the message.
    let msg = reason
        .split_once(": ")
        .map(|(who, rest)| {
            let rest = rest.split_once(": ").map_or(rest, |(_, m)| m);
            format!("{who}: {rest}")
        })
        .unwrap_or_else(|| reason.to_string());
    format!("run stopped at t = {at:.2} s: {msg}")
}

/// A display value without the noise of a unit conversion (22.222222 m/s × 3.6 = 79.9999992
/// km/h is shown as 80).
fn round_shown(v: f64) -> String {
    let r = (v * 1e4).round() / 1e4;
    format!("{r}")
}

/// The index keys of the results, in the order of the first evaluation that has them.
fn index_keys(results: &[CaseResult]) -> Vec<String> {
    let mut keys: Vec<String> = Vec::new();
    for r in results {
        for i in &r.evaluation.indices {
            if !keys.contains(&i.key) {
                keys.push(i.key.clone());
            }
        }
    }
    keys
}

/// One row per case: parameters, index values (SI), and for a stopped run where it stopped
/// and how much of it was evaluated.
fn case_rows(results: &[CaseResult]) -> (Vec<String>, Vec<Vec<String>>) {
    let keys = index_keys(results);
    let params: Vec<String> = results
        .first()
        .map(|r| r.parameters.keys().cloned().collect())
        .unwrap_or_default();
    let header = params
        .iter()
        .chain(&keys)
        .cloned()
        .chain(["stopped_at".to_string(), "evaluated_until".to_string()])
        .collect();
    let rows = results
        .iter()
        .map(|r| {
            let mut row: Vec<String> = params
                .iter()
                .map(|p| r.parameters.get(p).map(|v| num(*v)).unwrap_or_default())
                .collect();
            row.extend(keys.iter().map(|k| {
                r.evaluation
                    .get(k)
                    .map(|i| num(i.value))
                    .unwrap_or_default()
            }));
            // A stopped run's indices are of its reliable part only (lower bounds).
            let (at, until) = r
                .stopped
                .as_ref()
                .map(|s| (num(s.at), num(s.evaluated_until)))
                .unwrap_or_default();
            row.extend([at, until]);
            row
        })
        .collect();
    (header, rows)
}

/// Per grid point, the summary of each index over the point's samples.
pub fn grid_summaries(
    sw: &SweepSpec,
    results: &[CaseResult],
) -> Vec<(Case, usize, usize, BTreeMap<String, Summary>)> {
    let mut groups: BTreeMap<String, (Case, Vec<&CaseResult>)> = BTreeMap::new();
    for r in results {
        let p = sw.point_of(&r.parameters);
        groups
            .entry(crate::sweep::case_id(&p))
            .or_insert_with(|| (p, Vec::new()))
            .1
            .push(r);
    }
    let keys = index_keys(results);
    groups
        .into_values()
        .map(|(p, rs)| {
            let stopped = rs.iter().filter(|r| r.stopped.is_some()).count();
            let stats = keys
                .iter()
                .filter_map(|k| {
                    let v: Vec<f64> = rs
                        .iter()
                        .filter_map(|r| r.evaluation.get(k).map(|i| i.value))
                        .collect();
                    summarize(&v).map(|s| (k.clone(), s))
                })
                .collect();
            (p, rs.len(), stopped, stats)
        })
        .collect()
}

/// Writes `grid.csv`: one row per case, or with seeds one row per grid point with each index's
/// mean, standard deviation and 5/50/95 % values over the samples (and `samples.csv`, one row
/// per case). Returns the path of grid.csv.
pub fn write_grid(sw: &Sweep, results: &[CaseResult]) -> Result<PathBuf> {
    std::fs::create_dir_all(&sw.out)?;
    let path = sw.out.join("grid.csv");
    let (header, rows) = case_rows(results);
    if sw.seed_spec().is_none() {
        write_csv(&path, &header, &rows)?;
        return Ok(path);
    }
    write_csv(&sw.out.join("samples.csv"), &header, &rows)?;
    let keys = index_keys(results);
    let summaries = grid_summaries(&sw.spec, results);
    let params: Vec<String> = summaries
        .first()
        .map(|s| s.0.keys().cloned().collect())
        .unwrap_or_default();
    let mut header: Vec<String> = params.clone();
    header.push("point".into());
    header.push("samples".into());
    header.push("stopped".into());
    for k in &keys {
        for s in ["mean", "std", "p05", "p50", "p95"] {
            header.push(format!("{k}_{s}"));
        }
    }
    let rows: Vec<Vec<String>> = summaries
        .iter()
        .map(|(p, n, stopped, stats)| {
            let mut row: Vec<String> = params
                .iter()
                .map(|k| p.get(k).map(|v| num(*v)).unwrap_or_default())
                .collect();
            row.push(point_label(&sw.spec, p, None));
            row.push(n.to_string());
            row.push(stopped.to_string());
            for k in &keys {
                match stats.get(k) {
                    Some(s) => row.extend([s.mean, s.std, s.p05, s.p50, s.p95].map(num)),
                    None => row.extend(std::iter::repeat_n(String::new(), 5)),
                }
            }
            row
        })
        .collect();
    write_csv(&path, &header, &rows)?;
    Ok(path)
}

/// One (point, index) over its samples: how the searches ended and the spread of the
/// critical speeds, in the critical axis's display units.
#[derive(Clone, Debug)]
pub struct CriticalSummary {
    /// The grid point.
    pub point: Case,
    /// The index.
    pub key: String,
    /// Searches made (samples).
    pub samples: usize,
    /// Searches that bracketed the critical speed.
    pub found: usize,
    /// Searches already over the limit at `lo` (counted at `lo`).
    pub below: usize,
    /// Searches within the limits at `hi` (counted at `hi`).
    pub above: usize,
    /// Searches that failed (left out).
    pub failed: usize,
    /// Summary of the critical speeds (censored searches at their bound), display units.
    pub speeds: Option<Summary>,
}

/// Summaries of the critical speeds per (point, index) across samples. A search that ends
/// below the range counts at `lo` and one above at `hi`: the median and the band are then
/// bounds on that side, and the counts say how many were censored.
pub fn critical_summaries(sw: &Sweep, crit: &[CriticalResult]) -> Vec<CriticalSummary> {
    let Some(spec) = &sw.spec.critical else {
        return vec![];
    };
    let scale = spec.axis.scale.unwrap_or(1.0);
    let mut groups: BTreeMap<(String, String), (Case, Vec<&CriticalResult>)> = BTreeMap::new();
    for c in crit {
        groups
            .entry((crate::sweep::case_id(&c.point), c.key.clone()))
            .or_insert_with(|| (c.point.clone(), Vec::new()))
            .1
            .push(c);
    }
    groups
        .into_iter()
        .map(|((_, key), (point, cs))| {
            let count = |s: Status| cs.iter().filter(|c| c.critical.status == s).count();
            let speeds: Vec<f64> = cs
                .iter()
                .filter_map(|c| match c.critical.status {
                    Status::Found => c.critical.speed,
                    Status::BelowRange => Some(spec.lo),
                    Status::AboveRange => Some(spec.hi),
                    Status::Failed => None,
                })
                .map(|v| v * scale)
                .collect();
            CriticalSummary {
                point,
                key,
                samples: cs.len(),
                found: count(Status::Found),
                below: count(Status::BelowRange),
                above: count(Status::AboveRange),
                failed: count(Status::Failed),
                speeds: summarize(&speeds),
            }
        })
        .collect()
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Found => "found",
        Status::BelowRange => "below range",
        Status::AboveRange => "above range",
        Status::Failed => "failed",
    }
}

/// Writes `critical.csv` (one row per search; with seeds one row per point and index with
/// the median and 5–95 % range, and `critical_seeds.csv` with every search) and the safety
/// zone `safety_zone.svg` (with seeds: the median boundary and the 5–95 % band). Returns the
/// files written.
pub fn write_critical(sw: &Sweep, crit: &[CriticalResult]) -> Result<Vec<PathBuf>> {
    let Some(spec) = &sw.spec.critical else {
        return Ok(vec![]);
    };
    std::fs::create_dir_all(&sw.out)?;
    let scale = spec.axis.scale.unwrap_or(1.0);
    let unit = spec.axis.unit.clone().unwrap_or_default();
    let seed_targets: Vec<String> = sw.seed_spec().map(|s| s.targets()).unwrap_or_default();
    let mut header: Vec<String> = vec!["point".into(), "index".into()];
    if !seed_targets.is_empty() {
        header.push("sample".into());
        header.extend(seed_targets.iter().cloned());
    }
    header.extend([
        format!("critical [{unit}]"),
        "status".into(),
        format!("bracket_lo [{unit}]"),
        format!("bracket_hi [{unit}]"),
        "runs".into(),
        "exceeded_by".into(),
    ]);
    let rows: Vec<Vec<String>> = crit
        .iter()
        .map(|c| {
            let mut row = vec![
                point_label(&sw.spec, &c.point, Some(&spec.axis)),
                c.key.clone(),
            ];
            if !seed_targets.is_empty() {
                row.push(c.sample.map(|k| k.to_string()).unwrap_or_default());
                for t in &seed_targets {
                    row.push(
                        c.seeds
                            .iter()
                            .find(|(n, _)| n == t)
                            .map(|(_, v)| v.to_string())
                            .unwrap_or_default(),
                    );
                }
            }
            row.extend([
                c.critical
                    .speed
                    .map(|u| num(u * scale))
                    .unwrap_or_else(|| "none".into()),
                status_name(c.critical.status).into(),
                num(c.critical.bracket.0 * scale),
                num(c.critical.bracket.1 * scale),
                c.critical.evaluations.to_string(),
                c.critical.index.clone().unwrap_or_default(),
            ]);
            row
        })
        .collect();
    let mut written = Vec::new();
    let per_search = if seed_targets.is_empty() {
        "critical.csv"
    } else {
        "critical_seeds.csv"
    };
    write_csv(&sw.out.join(per_search), &header, &rows)?;
    written.push(sw.out.join(per_search));
    let summaries = critical_summaries(sw, crit);
    if !seed_targets.is_empty() {
        let header: Vec<String> = [
            "point",
            "index",
            "samples",
            "found",
            "below_range",
            "above_range",
            "failed",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain(
            ["median", "p05", "p95", "mean", "std", "min", "max"]
                .iter()
                .map(|s| format!("{s} [{unit}]")),
        )
        .collect();
        let rows: Vec<Vec<String>> = summaries
            .iter()
            .map(|s| {
                let mut row = vec![
                    point_label(&sw.spec, &s.point, Some(&spec.axis)),
                    s.key.clone(),
                    s.samples.to_string(),
                    s.found.to_string(),
                    s.below.to_string(),
                    s.above.to_string(),
                    s.failed.to_string(),
                ];
                match &s.speeds {
                    Some(v) => {
                        row.extend([v.p50, v.p05, v.p95, v.mean, v.std, v.min, v.max].map(num))
                    }
                    None => row.extend(std::iter::repeat_n(String::new(), 7)),
                }
                row
            })
            .collect();
        write_csv(&sw.out.join("critical.csv"), &header, &rows)?;
        written.push(sw.out.join("critical.csv"));
    }
    if let Some(p) = plot_safety_zone(sw, &summaries)? {
        written.push(p);
    }
    Ok(written)
}

/// The safety zone: critical speed against the first other grid axis, one curve per index;
/// with seeds the median, and the 5–95 % band around it.
fn plot_safety_zone(sw: &Sweep, summaries: &[CriticalSummary]) -> Result<Option<PathBuf>> {
    let Some(spec) = &sw.spec.critical else {
        return Ok(None);
    };
    let Some(axis) = sw.spec.grid.iter().find(|a| a.targets != spec.axis.targets) else {
        return Ok(None);
    };
    let seeds = sw.seed_spec().is_some();
    let mut by_index: BTreeMap<String, Vec<(f64, Summary)>> = BTreeMap::new();
    for s in summaries {
        if let (Some(x), Some(v)) = (sw.shown(axis, &s.point), s.speeds) {
            by_index.entry(s.key.clone()).or_default().push((x, v));
        }
    }
    let mut series = Vec::new();
    let mut bands = Vec::new();
    for (k, mut pts) in by_index {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        series.push(Series {
            name: if seeds {
                format!("{k} (median)")
            } else {
                k.clone()
            },
            points: pts.iter().map(|(x, s)| (*x, s.p50)).collect(),
        });
        if seeds {
            bands.push(Band {
                name: format!("{k}: 5–95 % of seeds"),
                points: pts.iter().map(|(x, s)| (*x, s.p05, s.p95)).collect(),
            });
        }
    }
    // The unsafe side: above the lowest boundary at each x (the first index to exceed).
    let mut xs: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let envelope: Vec<(f64, f64)> = xs
        .iter()
        .filter_map(|&x| {
            series
                .iter()
                .filter_map(|s| s.points.iter().find(|p| p.0 == x).map(|p| p.1))
                .reduce(f64::min)
                .map(|y| (x, y))
        })
        .collect();
    let shade_above = (envelope.len() >= 2).then(|| Series {
        name: "unsafe: above the lowest boundary".into(),
        points: envelope,
    });
    let markers = sw
        .spec
        .reference
        .iter()
        .map(|r| Markers {
            name: r.label.clone(),
            points: r.points.clone(),
        })
        .collect();
    let chart = Chart {
        title: "Safety zone: critical wind speed".into(),
        x_label: format!("{} [{}]", axis.label, axis.unit.clone().unwrap_or_default()),
        y_label: format!(
            "critical {} [{}]",
            spec.axis.label,
            spec.axis.unit.clone().unwrap_or_default()
        ),
        series,
        bands,
        markers,
        shade_above,
        ..Default::default()
    };
    let p = sw.out.join("safety_zone.svg");
    chart.write_svg(&p).map_err(|e| anyhow!(e))?;
    Ok(Some(p))
}

/// Indices against each grid axis, one curve per value of the other (the paper's Figs. 16 and
/// 17); with seeds the mean over the samples.
pub fn plot_grid(sw: &Sweep, results: &[CaseResult]) -> Result<Vec<PathBuf>> {
    if sw.spec.grid.len() != 2 || results.is_empty() {
        return Ok(vec![]);
    }
    let summaries = grid_summaries(&sw.spec, results);
    let keys: Vec<(String, String, Option<f64>, String)> = results[0]
        .evaluation
        .indices
        .iter()
        .map(|i| (i.key.clone(), i.name.clone(), i.limit, i.unit.clone()))
        .collect();
    let seeds = sw.seed_spec().is_some();
    let mut written = Vec::new();
    for (xa, ca) in [(0usize, 1usize), (1, 0)] {
        let (x_axis, c_axis) = (&sw.spec.grid[xa], &sw.spec.grid[ca]);
        for (key, name, limit, unit) in &keys {
            let mut series: Vec<Series> = Vec::new();
            let mut bands: Vec<Band> = Vec::new();
            for cv in c_axis.points()? {
                let c_shown = cv * c_axis.scale.unwrap_or(1.0);
                let mut pts: Vec<(f64, Summary)> = summaries
                    .iter()
                    .filter(|s| c_axis.targets.first().and_then(|t| s.0.get(t)) == Some(&cv))
                    .filter_map(|s| Some((sw.shown(x_axis, &s.0)?, *s.3.get(key)?)))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let label = format!(
                    "{} = {} {}",
                    c_axis.label,
                    round_shown(c_shown),
                    c_axis.unit.clone().unwrap_or_default()
                );
                let y = |v: f64| shown(key, v, unit).0;
                series.push(Series {
                    name: if seeds {
                        format!("{label} (mean)")
                    } else {
                        label.clone()
                    },
                    points: pts.iter().map(|(x, s)| (*x, y(s.mean))).collect(),
                });
                if seeds {
                    bands.push(Band {
                        name: format!("{label}: 5–95 %"),
                        points: pts.iter().map(|(x, s)| (*x, y(s.p05), y(s.p95))).collect(),
                    });
                }
            }
            let (_, u) = shown(key, 0.0, unit);
            // A ratio's unit is "1" in modelDescription terms; on an axis a dash reads better.
            let u = if u == "1" { "–".to_string() } else { u };
            let chart = Chart {
                title: name.clone(),
                x_label: format!(
                    "{} [{}]",
                    x_axis.label,
                    x_axis.unit.clone().unwrap_or_default()
                ),
                y_label: format!("{name} [{u}]"),
                series,
                bands,
                limits: limit
                    .map(|l| vec![("Table 2".to_string(), shown(key, l, unit).0)])
                    .unwrap_or_default(),
                ..Default::default()
            };
            let slug: String = x_axis
                .label
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            let p = sw.out.join(format!("{key}_vs_{slug}.svg"));
            chart.write_svg(&p).map_err(|e| anyhow!(e))?;
            written.push(p);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stopped_run_reads_as_one_line() {
        let r = "vehicle: fmi2DoStep returned fmi2Error at t = 0.8035 s: fmi2DoStep: at t = \
                 0.8035: wheelset 2 displaced by z 1.0 m: the car has left the track or the run \
                 is unstable (wheelset 1 lost both wheel loads at t = 0.7950 s); no result beyond \
                 is meaningful";
        assert_eq!(
            readable_stop(0.8035, r),
            "car overturned or derailed at t = 0.80 s (wheelset 1 lost both wheel loads at t = \
             0.7950 s)"
        );
        let r = "vehicle: fmi2DoStep returned fmi2Error at t = 0.9915 s: fmi2DoStep: at t = \
                 0.9915: wheelset 2 displaced by x 0.001 m, y -0.531 m, z 1.507 m, roll 1.734 \
                 rad, yaw 0.205 rad from its running position: the car has left the track or the \
                 run is unstable; no result beyond is meaningful";
        assert_eq!(
            readable_stop(0.9915, r),
            "car overturned or derailed at t = 0.99 s (wheelset 2 left its running position)"
        );
        assert_eq!(
            readable_stop(
                1.5,
                "track: fmi2DoStep returned fmi2Error at t = 1.5 s: wheel 3 off the rail"
            ),
            "run stopped at t = 1.50 s: track: wheel 3 off the rail"
        );
    }
}
