//! SVG line charts for the study's figures (safety zone, indices against train or wind speed,
//! time histories). Pure SVG: no system fonts needed.

use plotters::prelude::*;
use std::path::Path;

/// One named curve of (x, y) points.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points (x, y) in plot units.
    pub points: Vec<(f64, f64)>,
}

/// A shaded band between a lower and an upper curve: (x, lower, upper) points.
#[derive(Clone, Debug)]
pub struct Band {
    /// Legend entry.
    pub name: String,
    /// Points (x, lower, upper) in plot units.
    pub points: Vec<(f64, f64, f64)>,
}

/// Reference points drawn as markers (e.g. a paper's published values).
#[derive(Clone, Debug)]
pub struct Markers {
    /// Legend entry.
    pub name: String,
    /// Points (x, y) in plot units.
    pub points: Vec<(f64, f64)>,
}

/// A chart: title, axis labels, curves, shaded bands (drawn in the colour of the curve with
/// the same position), reference markers, an optional region shaded above a boundary, and
/// optional horizontal limit lines (label, value).
#[derive(Clone, Debug, Default)]
pub struct Chart {
    /// Caption above the chart.
    pub title: String,
    /// Horizontal axis label with its unit.
    pub x_label: String,
    /// Vertical axis label with its unit.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
    /// Shaded bands.
    pub bands: Vec<Band>,
    /// Horizontal limit lines (label, value).
    pub limits: Vec<(String, f64)>,
    /// Reference markers.
    pub markers: Vec<Markers>,
    /// A boundary whose upper side is shaded as a region (legend name, points).
    pub shade_above: Option<Series>,
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    // One value, or values that differ only by a unit conversion's rounding (22.222222 m/s ×
    // 3.6 beside a reference point at 80 km/h): a unit-wide range around them, not ticks that
    // all read the same.
    if hi - lo <= 1e-6 * hi.abs().max(lo.abs()).max(1.0) {
        let mid = 0.5 * (lo + hi);
        return (mid - 0.5, mid + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

impl Chart {
    /// Writes the chart as an SVG file of 800 × 500 px.
    pub fn write_svg(&self, path: &Path) -> Result<(), String> {
        // Drawn in memory and renamed into place, so that a reader (or a sweep killed now)
        // never sees half a plot.
        let text = self.svg_string(&path.display().to_string())?;
        cosim::sweep::engine::write_atomic(path, text.as_bytes())
            .map_err(|e| format!("{}: {e:#}", path.display()))
    }

    /// The chart as SVG text of 800 × 500 px (for a page that inlines it); errors name `what`.
    pub fn svg_string(&self, what: &str) -> Result<String, String> {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (800, 500)).into_drawing_area();
            self.draw(root, what)?;
        }
        Ok(text)
    }

    fn draw(
        &self,
        root: DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
        what: &str,
    ) -> Result<(), String> {
        let err = |e: &dyn std::fmt::Display| format!("{what}: {e}");
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (x0, x1) = range(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0))
                .chain(self.bands.iter().flat_map(|b| b.points.iter().map(|p| p.0)))
                .chain(
                    self.markers
                        .iter()
                        .flat_map(|m| m.points.iter().map(|p| p.0)),
                ),
        );
        let (y0, y1) = range(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .chain(
                    self.bands
                        .iter()
                        .flat_map(|b| b.points.iter().flat_map(|p| [p.1, p.2])),
                )
                .chain(self.limits.iter().map(|l| l.1))
                .chain(
                    self.markers
                        .iter()
                        .flat_map(|m| m.points.iter().map(|p| p.1)),
                ),
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .draw()
            .map_err(|e| err(&e))?;
        if let Some(edge) = &self.shade_above
            && let (Some(first), Some(last)) = (edge.points.first(), edge.points.last())
        {
            let red = RGBColor(214, 39, 40);
            let mut outline = edge.points.clone();
            outline.push((last.0, y1));
            outline.push((first.0, y1));
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    red.mix(0.12).filled(),
                )))
                .map_err(|e| err(&e))?
                .label(&edge.name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], red.mix(0.12).filled())
                });
        }
        for (i, b) in self.bands.iter().enumerate() {
            let c = COLORS[i % COLORS.len()];
            if let [p] = b.points[..] {
                // A band over one x has no area: drawn as a wide bar from lower to upper.
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(p.0, p.1), (p.0, p.2)],
                        c.mix(0.35).stroke_width(10),
                    )))
                    .map_err(|e| err(&e))?
                    .label(&b.name)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.35).filled())
                    });
                continue;
            }
            let outline: Vec<(f64, f64)> = b
                .points
                .iter()
                .map(|p| (p.0, p.1))
                .chain(b.points.iter().rev().map(|p| (p.0, p.2)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(outline, c.mix(0.2).filled())))
                .map_err(|e| err(&e))?
                .label(&b.name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.2).filled())
                });
        }
        for (i, s) in self.series.iter().enumerate() {
            let c = COLORS[i % COLORS.len()];
            if let [p] = s.points[..] {
                // A curve of one point would draw nothing: a dot in its colour.
                chart
                    .draw_series(std::iter::once(Circle::new(p, 4, c.filled())))
                    .map_err(|e| err(&e))?
                    .label(&s.name)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
                continue;
            }
            chart
                .draw_series(LineSeries::new(s.points.iter().cloned(), c.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(&s.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        for m in &self.markers {
            chart
                .draw_series(
                    m.points
                        .iter()
                        .map(|p| Circle::new(*p, 5, BLACK.stroke_width(2))),
                )
                .map_err(|e| err(&e))?
                .label(&m.name)
                .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.stroke_width(2)));
        }
        for (name, v) in &self.limits {
            chart
                .draw_series(LineSeries::new(
                    vec![(x0, *v), (x1, *v)],
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| err(&e))?
                .label(format!("limit: {name}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_an_svg_with_the_curves_and_labels() {
        let dir = std::env::temp_dir().join(format!("safety-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.svg");
        Chart {
            title: "Safety zone".into(),
            x_label: "train speed [km/h]".into(),
            y_label: "critical wind speed [m/s]".into(),
            series: vec![Series {
                name: "Sperling".into(),
                points: vec![(60.0, 25.0), (80.0, 19.8), (100.0, 15.0)],
            }],
            bands: vec![Band {
                name: "5–95 %".into(),
                points: vec![(60.0, 23.0, 27.0), (80.0, 18.0, 21.0), (100.0, 14.0, 16.0)],
            }],
            limits: vec![("U = 20".into(), 20.0)],
            markers: vec![Markers {
                name: "paper".into(),
                points: vec![(50.0, 22.0)],
            }],
            shade_above: Some(Series {
                name: "unsafe".into(),
                points: vec![(60.0, 25.0), (80.0, 19.8), (100.0, 15.0)],
            }),
        }
        .write_svg(&path)
        .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(
            svg.contains("Safety zone") && svg.contains("Sperling") && svg.contains("polyline")
        );
        // The band is a filled polygon through both of its curves.
        assert!(svg.contains("<polygon") && svg.contains("5–95 %"), "{svg}");
        assert_eq!(
            svg.matches("<polygon").count(),
            2,
            "the band and the unsafe region"
        );
        assert!(svg.contains("<circle") && svg.contains("unsafe"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn one_point_curves_and_bands_are_drawn_and_rounding_is_no_range() {
        // 22.222222 m/s × 3.6 beside a reference at 80 km/h: one x, centred in a 1 km/h range.
        let (lo, hi) = range([79.9999992, 80.0].into_iter());
        assert!(
            (lo - 79.5).abs() < 1e-6 && (hi - 80.5).abs() < 1e-6,
            "{lo} {hi}"
        );
        // Real spreads keep their 5 % margins.
        assert_eq!(range([0.0, 10.0].into_iter()), (-0.5, 10.5));
        let svg = Chart {
            title: "one point".into(),
            series: vec![Series {
                name: "median".into(),
                points: vec![(80.0, 15.0)],
            }],
            bands: vec![Band {
                name: "5–95 %".into(),
                points: vec![(80.0, 14.0, 16.0)],
            }],
            ..Default::default()
        }
        .svg_string("one point")
        .unwrap();
        // The dot (and its legend entry) and the bar, no empty polygon.
        assert_eq!(svg.matches("<circle").count(), 2, "{svg}");
        assert!(svg.contains("stroke-width=\"10\""), "{svg}");
        assert!(!svg.contains("<polygon"), "{svg}");
    }
}
