//! The sweep description (JSON) and its expansion into cases.

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow};
use serde::{Deserialize, Serialize};

/// The whole sweep file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The system description, relative to the sweep file or absolute.
    pub system: String,
    /// The swept quantities; the cases are their product, the last axis varying fastest.
    pub axes: Vec<AxisSpec>,
    /// The recorded outputs whose statistics each case reports.
    pub outputs: Vec<OutputItem>,
    /// Statistics of every output that does not choose its own (default: all five).
    #[serde(default)]
    pub statistics: Option<Vec<Stat>>,
    /// Time window `[from, to]` (s, both ends included) of every output that does not give its
    /// own (default: the whole run).
    #[serde(default)]
    pub window: Option<[f64; 2]>,
    /// Stop time, s (overrides the system's `master.stop`).
    #[serde(default)]
    pub stop: Option<f64>,
    /// Macro step, s (overrides the system's `master.step`).
    #[serde(default)]
    pub step: Option<f64>,
}

/// One axis: a grid of values written into every target, or `seeds` independent integer seeds
/// per target.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// Column name in grid.csv (default: the first target).
    #[serde(default)]
    pub name: Option<String>,
    /// Parameters set by this axis, `<instance>.<variable>`.
    pub targets: Vec<String>,
    /// Explicit values.
    #[serde(default)]
    pub values: Option<Vec<f64>>,
    /// First value of an evenly spaced range.
    #[serde(default)]
    pub from: Option<f64>,
    /// Last value of the range (included).
    #[serde(default)]
    pub to: Option<f64>,
    /// Number of values of the range (`from` and `to` included).
    #[serde(default)]
    pub steps: Option<usize>,
    /// Number of samples: sample k (1-based) gives each target its own integer seed.
    #[serde(default)]
    pub seeds: Option<u64>,
    /// The seed the samples' seeds are drawn from (default 0); recorded with every case.
    #[serde(default)]
    pub master_seed: Option<u64>,
}

/// A statistic of one output over its window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stat {
    /// Smallest value.
    Min,
    /// Largest value.
    Max,
    /// Arithmetic mean of the samples (one per macro step, t₀ included).
    Mean,
    /// Root mean square of the samples.
    Rms,
    /// The last sample.
    End,
}

impl Stat {
    /// All of them, in column order.
    pub const ALL: [Stat; 5] = [Stat::Min, Stat::Max, Stat::Mean, Stat::Rms, Stat::End];

    /// Column suffix.
    pub fn name(self) -> &'static str {
        match self {
            Stat::Min => "min",
            Stat::Max => "max",
            Stat::Mean => "mean",
            Stat::Rms => "rms",
            Stat::End => "end",
        }
    }
}

/// An output: its name alone, or with its own statistics and window.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OutputItem {
    /// `<instance>.<variable>`.
    Name(String),
    /// The full form.
    Full(OutputFull),
}

/// The full form of an output.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputFull {
    /// `<instance>.<variable>`.
    pub variable: String,
    /// Its statistics (default: the sweep's `statistics`).
    #[serde(default)]
    pub statistics: Option<Vec<Stat>>,
    /// Its window (default: the sweep's `window`).
    #[serde(default)]
    pub window: Option<[f64; 2]>,
}

/// An output with its defaults applied.
#[derive(Debug, Clone, Serialize)]
pub struct Output {
    /// `<instance>.<variable>`.
    pub variable: String,
    /// Statistics, in column order.
    pub statistics: Vec<Stat>,
    /// Window, s (both ends included), if any.
    pub window: Option<[f64; 2]>,
}

/// What an axis sets in one case.
#[derive(Debug, Clone)]
pub(crate) struct AxisPoint {
    /// The value shown in grid.csv (the sample number for seeds).
    pub shown: f64,
    /// (target, value).
    pub sets: Vec<(String, f64)>,
}

/// One axis after checking.
#[derive(Debug, Clone)]
pub(crate) struct Axis {
    pub name: String,
    pub targets: Vec<String>,
    pub seeded: bool,
    pub master_seed: u64,
    pub points: Vec<AxisPoint>,
}

/// An error at a field of the sweep file.
pub(crate) fn field_err(file: &Path, field: &str, what: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{}: {field}: {what}", file.display())
}

/// Parses a sweep file; errors name the file and the JSON path of the field.
pub fn parse(file: &Path, text: &str) -> Result<SweepSpec> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let path = if path == "." {
            "(top level)".to_string()
        } else {
            path
        };
        field_err(file, &path, inner)
    })
}

impl SweepSpec {
    /// The system file, resolved against the sweep file's folder.
    pub fn system_path(&self, file: &Path) -> PathBuf {
        let p = Path::new(&self.system);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            file.parent().unwrap_or(Path::new(".")).join(p)
        }
    }

    /// The outputs with the sweep's defaults applied, checked.
    pub fn resolved_outputs(&self, file: &Path) -> Result<Vec<Output>> {
        if self.outputs.is_empty() {
            return Err(field_err(file, "outputs", "no output to report"));
        }
        check_window(file, "window", self.window)?;
        let default_stats = self
            .statistics
            .clone()
            .unwrap_or_else(|| Stat::ALL.to_vec());
        if default_stats.is_empty() {
            return Err(field_err(file, "statistics", "empty list"));
        }
        let mut out: Vec<Output> = Vec::new();
        for (i, o) in self.outputs.iter().enumerate() {
            let (variable, stats, window) = match o {
                OutputItem::Name(n) => (n.clone(), default_stats.clone(), self.window),
                OutputItem::Full(f) => {
                    check_window(file, &format!("outputs[{i}].window"), f.window)?;
                    let s = f
                        .statistics
                        .clone()
                        .unwrap_or_else(|| default_stats.clone());
                    if s.is_empty() {
                        return Err(field_err(
                            file,
                            &format!("outputs[{i}].statistics"),
                            "empty list",
                        ));
                    }
                    (f.variable.clone(), s, f.window.or(self.window))
                }
            };
            if crate::system::split_name(&variable).is_none() {
                return Err(field_err(
                    file,
                    &format!("outputs[{i}]"),
                    format!("{variable:?} is not <instance>.<variable>"),
                ));
            }
            if out.iter().any(|p| p.variable == variable) {
                return Err(field_err(
                    file,
                    &format!("outputs[{i}]"),
                    format!("{variable} is given twice"),
                ));
            }
            out.push(Output {
                variable,
                statistics: stats,
                window,
            });
        }
        Ok(out)
    }

    /// The axes, checked and expanded (targets are checked against the system elsewhere).
    pub(crate) fn resolved_axes(&self, file: &Path) -> Result<Vec<Axis>> {
        if self.axes.is_empty() {
            return Err(field_err(file, "axes", "no axis to sweep"));
        }
        let mut axes: Vec<Axis> = Vec::new();
        for (i, a) in self.axes.iter().enumerate() {
            let at = |f: &str| format!("axes[{i}].{f}");
            if a.targets.is_empty() {
                return Err(field_err(file, &at("targets"), "no target"));
            }
            for (j, t) in a.targets.iter().enumerate() {
                // A name without a dot is one of the system's own `parameters`.
                if t.contains('.') && crate::system::split_name(t).is_none() {
                    return Err(field_err(
                        file,
                        &format!("axes[{i}].targets[{j}]"),
                        format!("{t:?} is not <instance>.<variable> or a system parameter"),
                    ));
                }
                let earlier = axes.iter().flat_map(|x| &x.targets);
                if a.targets[..j].contains(t) || earlier.clone().any(|x| x == t) {
                    return Err(field_err(
                        file,
                        &format!("axes[{i}].targets[{j}]"),
                        format!("{t} is set by two axes (or twice)"),
                    ));
                }
            }
            let name = a.name.clone().unwrap_or_else(|| a.targets[0].clone());
            if axes.iter().any(|x| x.name == name) {
                return Err(field_err(
                    file,
                    &at("name"),
                    format!("{name:?} names two axes"),
                ));
            }
            let grid =
                a.values.is_some() || a.from.is_some() || a.to.is_some() || a.steps.is_some();
            let (seeded, points) = match (&a.values, a.from, a.to, a.steps, a.seeds) {
                (_, _, _, _, Some(_)) if grid => {
                    return Err(field_err(
                        file,
                        &at("seeds"),
                        "give either `seeds` or grid values (`values`, or `from`/`to`/`steps`), not both",
                    ));
                }
                (None, None, None, None, Some(n)) => {
                    if n == 0 {
                        return Err(field_err(file, &at("seeds"), "must be at least 1"));
                    }
                    let master = a.master_seed.unwrap_or(0);
                    let points = (1..=n)
                        .map(|k| AxisPoint {
                            shown: k as f64,
                            sets: a
                                .targets
                                .iter()
                                .enumerate()
                                .map(|(j, t)| (t.clone(), f64::from(seed(master, k, j))))
                                .collect(),
                        })
                        .collect();
                    (true, points)
                }
                (Some(v), None, None, None, None) => {
                    if v.is_empty() {
                        return Err(field_err(file, &at("values"), "empty list"));
                    }
                    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                        return Err(field_err(file, &at("values"), format!("{x} is not finite")));
                    }
                    (false, grid_points(&a.targets, v))
                }
                (None, Some(from), Some(to), Some(steps), None) => {
                    if !from.is_finite() || !to.is_finite() {
                        return Err(field_err(file, &at("from"), "from and to must be finite"));
                    }
                    let v: Vec<f64> = match steps {
                        0 => return Err(field_err(file, &at("steps"), "must be at least 1")),
                        1 if from != to => {
                            return Err(field_err(
                                file,
                                &at("steps"),
                                "1 step needs from = to (give 2 or more for a range)",
                            ));
                        }
                        1 => vec![from],
                        // The last point is `to` itself, not `from` plus a rounded span.
                        n => (0..n)
                            .map(|k| {
                                if k == n - 1 {
                                    to
                                } else {
                                    from + (to - from) * k as f64 / (n - 1) as f64
                                }
                            })
                            .collect(),
                    };
                    (false, grid_points(&a.targets, &v))
                }
                (None, ..) if a.from.is_some() || a.to.is_some() || a.steps.is_some() => {
                    let missing = [
                        ("from", a.from.is_none()),
                        ("to", a.to.is_none()),
                        ("steps", a.steps.is_none()),
                    ]
                    .iter()
                    .filter(|(_, m)| *m)
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ");
                    return Err(field_err(
                        file,
                        &at(missing.split(", ").next().unwrap_or("from")),
                        format!("a range needs from, to and steps (missing: {missing})"),
                    ));
                }
                (Some(_), ..) => {
                    return Err(field_err(
                        file,
                        &at("values"),
                        "give either `values` or `from`/`to`/`steps`, not both",
                    ));
                }
                _ => {
                    return Err(field_err(
                        file,
                        &format!("axes[{i}]"),
                        "give `values`, `from`/`to`/`steps` or `seeds`",
                    ));
                }
            };
            if a.master_seed.is_some() && !seeded {
                return Err(field_err(file, &at("master_seed"), "only with `seeds`"));
            }
            axes.push(Axis {
                name,
                targets: a.targets.clone(),
                seeded,
                master_seed: a.master_seed.unwrap_or(0),
                points,
            });
        }
        Ok(axes)
    }
}

fn check_window(file: &Path, field: &str, w: Option<[f64; 2]>) -> Result<()> {
    match w {
        Some([a, b]) if !(a.is_finite() && b.is_finite() && a <= b) => Err(field_err(
            file,
            field,
            format!("[{a}, {b}] is not a window [from, to] with from <= to"),
        )),
        _ => Ok(()),
    }
}

fn grid_points(targets: &[String], values: &[f64]) -> Vec<AxisPoint> {
    values
        .iter()
        .map(|&v| AxisPoint {
            shown: v,
            sets: targets.iter().map(|t| (t.clone(), v)).collect(),
        })
        .collect()
}

/// The seed of target `target` in sample `sample` (1-based): SplitMix64 of the master seed, the
/// sample and the target's position, mapped to 1..=2³¹ − 1 so that it fits an FMI Integer.
/// Sample k's seeds do not depend on the number of samples, so a study grown from 10 to 20
/// samples reuses its first 10 cases; the targets' seeds are independent draws.
pub fn seed(master: u64, sample: u64, target: usize) -> i32 {
    let mut x = splitmix64(master ^ 0x5EED_0000_0000_0000);
    x = splitmix64(x ^ sample);
    x = splitmix64(x ^ (target as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    1 + (x % (i32::MAX as u64)) as i32
}

/// SplitMix64's finaliser (Steele, Lea and Flood 2014): a bijective mix of 64 bits.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes(json: &str) -> Result<Vec<Axis>> {
        let text = format!(r#"{{"system": "s.json", "axes": {json}, "outputs": ["a.x"]}}"#);
        parse(Path::new("sw.json"), &text)?.resolved_axes(Path::new("sw.json"))
    }

    #[test]
    fn seeds_are_independent_per_target_and_do_not_depend_on_the_count() {
        let three =
            axes(r#"[{"targets": ["w.seed", "t.seed"], "seeds": 3, "master_seed": 7}]"#).unwrap();
        let five =
            axes(r#"[{"targets": ["w.seed", "t.seed"], "seeds": 5, "master_seed": 7}]"#).unwrap();
        let other =
            axes(r#"[{"targets": ["w.seed", "t.seed"], "seeds": 3, "master_seed": 8}]"#).unwrap();
        let a = &three[0];
        assert!(a.seeded);
        assert_eq!(a.master_seed, 7);
        assert_eq!(a.points.len(), 3);
        let mut all = Vec::new();
        for (k, p) in a.points.iter().enumerate() {
            assert_eq!(p.shown, (k + 1) as f64);
            assert_eq!(p.sets.len(), 2);
            assert_eq!(
                (p.sets[0].0.as_str(), p.sets[1].0.as_str()),
                ("w.seed", "t.seed")
            );
            for (_, s) in &p.sets {
                assert!(*s >= 1.0 && *s <= f64::from(i32::MAX) && s.fract() == 0.0);
                all.push(*s);
            }
            // Sample k is the same whether the study has 3 or 5 samples.
            assert_eq!(p.sets, five[0].points[k].sets);
            assert_ne!(p.sets, other[0].points[k].sets);
        }
        all.sort_by(f64::total_cmp);
        all.dedup();
        assert_eq!(all.len(), 6, "six distinct seeds");
        // The default master seed is 0.
        let d = axes(r#"[{"targets": ["w.seed"], "seeds": 1}]"#).unwrap();
        assert_eq!(d[0].points[0].sets[0].1, f64::from(seed(0, 1, 0)));
    }

    #[test]
    fn a_range_includes_both_ends_and_bad_axes_name_their_field() {
        let a = axes(r#"[{"targets": ["a.k"], "from": 0.1, "to": 0.7, "steps": 4}]"#).unwrap();
        let v: Vec<f64> = a[0].points.iter().map(|p| p.shown).collect();
        assert_eq!(v.len(), 4);
        assert_eq!((v[0], v[3]), (0.1, 0.7));
        assert!((v[1] - 0.3).abs() < 1e-15 && (v[2] - 0.5).abs() < 1e-15);
        for (json, field) in [
            (
                r#"[{"targets": ["a.k"], "from": 0, "to": 1, "steps": 0}]"#,
                "axes[0].steps",
            ),
            (
                r#"[{"targets": ["a.k"], "to": 1, "steps": 2}]"#,
                "axes[0].from",
            ),
            (r#"[{"targets": ["a.k"], "values": []}]"#, "axes[0].values"),
            (
                r#"[{"targets": ["a.k"], "values": [1], "from": 0}]"#,
                "axes[0].values",
            ),
            (
                r#"[{"targets": ["a.k"], "values": [1], "master_seed": 3}]"#,
                "axes[0].master_seed",
            ),
            (
                // A name without a dot is a system parameter, checked against the system.
                r#"[{"targets": [".k"], "values": [1]}]"#,
                "axes[0].targets[0]",
            ),
            (
                r#"[{"targets": ["a.k"], "values": [1]}, {"targets": ["a.k"], "values": [2]}]"#,
                "axes[1].targets[0]",
            ),
            (r#"[{"targets": ["a.k"], "seeds": 0}]"#, "axes[0].seeds"),
            (r#"[{"targets": ["a.k"]}]"#, "axes[0]"),
            (r#"[]"#, "axes"),
        ] {
            let e = format!("{:#}", axes(json).unwrap_err());
            assert!(e.starts_with(&format!("sw.json: {field}: ")), "{json}: {e}");
        }
    }
}
