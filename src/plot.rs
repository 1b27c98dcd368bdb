//! PNG plots of what a person would rather look at than read (plotters, with an embedded font so
//! no system font library is needed).

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

#[derive(Debug, thiserror::Error)]
#[error("{file}: cannot draw the plot: {message}")]
pub struct PlotError {
    pub file: String,
    pub message: String,
}

fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font shipped by the `dejavu` crate.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// One named polyline of (x, y) points in metres.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: &'a [(f64, f64)],
    pub color: RGBColor,
    /// Dashed reference lines are drawn thinner.
    pub width: u32,
}

/// The colours used for successive estimates, after black for ground truth.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draws trajectories seen from above (x right, y up, equal scale), with start markers and a legend.
pub fn plot_top_view(file: &Path, title: &str, series: &[Series<'_>]) -> Result<(), PlotError> {
    register_fonts();
    let err = |e: String| PlotError {
        file: file.display().to_string(),
        message: e,
    };
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (w_px, h_px) = (1000u32, 800u32);
    let Some((xs, ys, span)) = equal_scale_window(pts, (w_px, h_px), 0.0, 1.1) else {
        return Err(err("no finite points to plot".into()));
    };
    let root = BitMapBackend::new(file, (w_px, h_px)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(xs.clone(), ys.clone())
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for s in series {
        let color = s.color;
        let line = thin_out(s.points, span);
        let quads = thick_segments(&line, 0.5 * span * s.width.max(1) as f64, color);
        chart
            .draw_series(quads)
            .map_err(|e| err(e.to_string()))?
            .label(s.name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
        if let Some(&start) = line.first() {
            chart
                .draw_series(std::iter::once(Circle::new(start, 5, color.filled())))
                .map_err(|e| err(e.to_string()))?;
        }
        if let Some(&end) = line.last() {
            chart
                .draw_series(std::iter::once(Cross::new(end, 6, color.stroke_width(2))))
                .map_err(|e| err(e.to_string()))?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// A labelled marker (a collision, a landmark) drawn over a map.
pub struct Marker {
    pub x: f64,
    pub y: f64,
    pub color: RGBColor,
}

/// Draws occupied cells (squares of side `cell_m` centred on the given points), trajectories and
/// markers seen from above, at equal scale.
pub fn plot_map(
    file: &Path,
    title: &str,
    occupied: &[(f64, f64)],
    cell_m: f64,
    series: &[Series<'_>],
    markers: &[Marker],
) -> Result<(), PlotError> {
    let layers = [CellLayer {
        cells: occupied,
        color: RGBColor(90, 90, 90),
    }];
    plot_layers(
        file,
        &MapLayers {
            title,
            cell_m,
            cells: &layers,
            outlines: &[],
            series,
            dots: &[],
            markers,
            background: None,
        },
    )
}

/// Square cells of one colour.
pub struct CellLayer<'a> {
    pub cells: &'a [(f64, f64)],
    pub color: RGBColor,
}

/// A closed or open outline drawn as a thin line (a view region, a footprint).
pub struct Outline<'a> {
    pub points: &'a [(f64, f64)],
    pub color: RGBColor,
}

/// A filled dot of a radius in pixels (a camera, a sub-arc point).
pub struct Dot {
    pub x: f64,
    pub y: f64,
    pub color: RGBColor,
    pub radius_px: u32,
}

/// Everything a map picture holds, drawn in this order: cells, outlines, series, dots, markers.
pub struct MapLayers<'a> {
    pub title: &'a str,
    pub cell_m: f64,
    pub cells: &'a [CellLayer<'a>],
    pub outlines: &'a [Outline<'a>],
    pub series: &'a [Series<'a>],
    pub dots: &'a [Dot],
    pub markers: &'a [Marker],
    /// Fill of the plotting area (for example the colour of never-seen space).
    pub background: Option<RGBColor>,
}

/// Draws a map picture seen from above, at equal scale.
pub fn plot_layers(file: &Path, map: &MapLayers<'_>) -> Result<(), PlotError> {
    plot_layers_side_by_side(file, std::slice::from_ref(map), (1100, 800))
}

/// Draws several map pictures in one row, each `panel_px` (width, height) pixels, each at its
/// own equal scale (for comparing maps of one walk).
pub fn plot_layers_side_by_side(
    file: &Path,
    maps: &[MapLayers<'_>],
    panel_px: (u32, u32),
) -> Result<(), PlotError> {
    register_fonts();
    let err = |e: String| PlotError {
        file: file.display().to_string(),
        message: e,
    };
    if maps.is_empty() {
        return Err(err("nothing to plot".into()));
    }
    let size = (panel_px.0 * maps.len() as u32, panel_px.1);
    let root = BitMapBackend::new(file, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    for (area, map) in root.split_evenly((1, maps.len())).iter().zip(maps) {
        draw_layers(area, map, panel_px).map_err(err)?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// One map picture on `root` (`(w_px, h_px)` pixels).
fn draw_layers<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    map: &MapLayers<'_>,
    (w_px, h_px): (u32, u32),
) -> Result<(), String> {
    let dots: Vec<(f64, f64)> = map.dots.iter().map(|d| (d.x, d.y)).collect();
    let all = map
        .cells
        .iter()
        .flat_map(|l| l.cells.iter())
        .chain(map.series.iter().flat_map(|s| s.points.iter()))
        .chain(map.outlines.iter().flat_map(|o| o.points.iter()))
        .chain(dots.iter());
    let Some((xs, ys, span)) = equal_scale_window(all, (w_px, h_px), map.cell_m, 1.05) else {
        return Err("nothing to plot".into());
    };
    let mut chart = ChartBuilder::on(root)
        .caption(map.title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(xs.clone(), ys.clone())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", 15))
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| e.to_string())?;
    if let Some(c) = map.background {
        chart.plotting_area().fill(&c).map_err(|e| e.to_string())?;
    }
    let h = 0.5 * map.cell_m;
    for layer in map.cells {
        chart
            .draw_series(layer.cells.iter().map(|&(x, y)| {
                Rectangle::new([(x - h, y - h), (x + h, y + h)], layer.color.filled())
            }))
            .map_err(|e| e.to_string())?;
    }
    for o in map.outlines {
        chart
            .draw_series(std::iter::once(PathElement::new(
                o.points.to_vec(),
                o.color.stroke_width(2),
            )))
            .map_err(|e| e.to_string())?;
    }
    for s in map.series {
        let color = s.color;
        let line = thin_out(s.points, span);
        let quads = thick_segments(&line, 0.5 * span * s.width.max(1) as f64, color);
        let drawn = chart.draw_series(quads).map_err(|e| e.to_string())?;
        // Unnamed series (individual trials under their mean) stay out of the legend.
        if !s.name.is_empty() {
            drawn.label(s.name).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
        }
    }
    chart
        .draw_series(
            map.dots
                .iter()
                .map(|d| Circle::new((d.x, d.y), d.radius_px, d.color.filled())),
        )
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(
            map.markers
                .iter()
                .map(|m| Cross::new((m.x, m.y), 7, m.color.stroke_width(3))),
        )
        .map_err(|e| e.to_string())?;
    if map.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn equal_scale_window<'a>(
    points: impl Iterator<Item = &'a (f64, f64)>,
    (w_px, h_px): (u32, u32),
    pad_m: f64,
    slack: f64,
) -> Option<(std::ops::Range<f64>, std::ops::Range<f64>, f64)> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in points.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return None;
    }
    // The area left for the plot inside the axis labels and margins.
    let (plot_w, plot_h) = (w_px as f64 - 110.0, h_px as f64 - 110.0);
    let span = ((x1 - x0 + pad_m) / plot_w)
        .max((y1 - y0 + pad_m) / plot_h)
        .max(1e-3)
        * slack;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hx, hy) = (span * plot_w / 2.0, span * plot_h / 2.0);
    Some(((cx - hx)..(cx + hx), (cy - hy)..(cy + hy), span))
}

/// A polyline as filled quads `half` wide on each side: plotters' wide strokes thin out on steep
/// segments, quads do not.
fn thick_segments(
    line: &[(f64, f64)],
    half: f64,
    color: RGBColor,
) -> impl Iterator<Item = Polygon<(f64, f64)>> + '_ {
    line.windows(2).filter_map(move |w| {
        let (dx, dy) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
        let n = dx.hypot(dy);
        (n > 0.0).then(|| {
            let (ox, oy) = (-dy / n * half, dx / n * half);
            Polygon::new(
                vec![
                    (w[0].0 + ox, w[0].1 + oy),
                    (w[1].0 + ox, w[1].1 + oy),
                    (w[1].0 - ox, w[1].1 - oy),
                    (w[0].0 - ox, w[0].1 - oy),
                ],
                color.filled(),
            )
        })
    })
}

/// Drops points closer than half a pixel to the last kept one, and non-finite points.
fn thin_out(points: &[(f64, f64)], metres_per_px: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for &p in points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
        match out.last() {
            Some(&q) if (p.0 - q.0).hypot(p.1 - q.1) < 0.5 * metres_per_px => {}
            _ => out.push(p),
        }
    }
    if let (Some(&last), Some(&kept)) = (
        points
            .iter()
            .rev()
            .find(|p| p.0.is_finite() && p.1.is_finite()),
        out.last(),
    ) {
        if last != kept {
            out.push(last);
        }
    }
    out
}

/// One panel of a plot over time: curves of (t [s], value) sharing the panel's y axis. A NaN
/// value breaks its curve (nothing measured then).
pub struct TimePanel<'a> {
    pub y_desc: &'a str,
    pub series: Vec<Series<'a>>,
    /// The y range; from the data when `None`.
    pub y_range: Option<(f64, f64)>,
}

/// A moment marked across every panel of a plot over time (a collision, a fault).
pub struct TimeMark {
    pub t: f64,
    pub color: RGBColor,
}

/// Panels stacked on one time axis (each `panel_h` pixels high), with `marks` drawn as vertical
/// lines through all of them: how a walk went, frame by frame.
pub fn plot_over_time(
    file: &Path,
    title: &str,
    panels: &[TimePanel<'_>],
    marks: &[TimeMark],
) -> Result<(), PlotError> {
    register_fonts();
    let err = |e: String| PlotError {
        file: file.display().to_string(),
        message: e,
    };
    let times = panels
        .iter()
        .flat_map(|p| p.series.iter())
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .filter(|t| t.is_finite());
    let (t0, t1) = times.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
        (a.min(t), b.max(t))
    });
    if panels.is_empty() || t0 > t1 {
        return Err(err("nothing to plot".into()));
    }
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    let panel_h = 220u32;
    let size = (1200, 50 + panel_h * panels.len() as u32);
    let root = BitMapBackend::new(file, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 24))
        .map_err(|e| err(e.to_string()))?;
    for (i, (area, panel)) in root
        .split_evenly((panels.len(), 1))
        .iter()
        .zip(panels)
        .enumerate()
    {
        let last = i + 1 == panels.len();
        draw_time_panel(area, panel, marks, (t0, t1), last).map_err(err)?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

fn draw_time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &TimePanel<'_>,
    marks: &[TimeMark],
    (t0, t1): (f64, f64),
    with_time_label: bool,
) -> Result<(), String> {
    let (lo, hi) = panel.y_range.unwrap_or_else(|| {
        let (lo, hi) = panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if lo > hi {
            (0.0, 1.0)
        } else {
            let pad = 0.05 * (hi - lo).max(1e-3);
            (lo - pad, hi + pad)
        }
    });
    let mut chart = ChartBuilder::on(area)
        .margin_left(15)
        .margin_right(25)
        .margin_top(8)
        .x_label_area_size(if with_time_label { 40 } else { 20 })
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, lo..hi)
        .map_err(|e| e.to_string())?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.y_desc)
        .label_style(("sans-serif", 14))
        .light_line_style(WHITE.mix(0.0));
    if with_time_label {
        mesh.x_desc("t [s]");
    }
    mesh.draw().map_err(|e| e.to_string())?;
    for m in marks {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(m.t, lo), (m.t, hi)],
                m.color.stroke_width(1),
            )))
            .map_err(|e| e.to_string())?;
    }
    for s in &panel.series {
        let color = s.color;
        // A NaN ends a stretch: each stretch of finite values is its own line.
        let mut stretches: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for &(t, v) in s.points {
            if t.is_finite() && v.is_finite() {
                if let Some(l) = stretches.last_mut() {
                    l.push((t, v));
                }
            } else if stretches.last().is_some_and(|l| !l.is_empty()) {
                stretches.push(Vec::new());
            }
        }
        let style = color.stroke_width(s.width.max(1));
        let mut first = true;
        for line in stretches.into_iter().filter(|l| !l.is_empty()) {
            // Segment by segment: a wide polyline's mitred joins spike far past a sharp
            // reversal (a duty 0 -> 1 -> 0 within two frames), out of the panel.
            let segments = line
                .windows(2)
                .map(|w| PathElement::new(vec![w[0], w[1]], style))
                .collect::<Vec<_>>();
            let segments = if segments.is_empty() {
                vec![PathElement::new(line, style)]
            } else {
                segments
            };
            let drawn = chart.draw_series(segments).map_err(|e| e.to_string())?;
            if first && !s.name.is_empty() {
                drawn.label(s.name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            }
            first = false;
        }
    }
    if panel.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_a_png_and_refuses_empty_input() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.png");
        let a: Vec<(f64, f64)> = (0..100)
            .map(|i| ((i as f64 * 0.1).cos(), (i as f64 * 0.1).sin()))
            .collect();
        plot_top_view(
            &f,
            "test",
            &[Series {
                name: "circle",
                points: &a,
                color: BLACK,
                width: 2,
            }],
        )
        .unwrap();
        let bytes = std::fs::read(&f).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let e = plot_top_view(
            &f,
            "test",
            &[Series {
                name: "none",
                points: &[],
                color: BLACK,
                width: 2,
            }],
        );
        assert!(e.is_err());
    }
}
