//! SVG figures drawn with plotters' SVG backend: stacked time-series panels in the style of the
//! paper's Figures 3-7 (the demo: SMC dashed, AFSMC solid), and the single line and scatter plots
//! of the identification report.

use plotters::prelude::*;
/// Colours for callers, so that they need not depend on plotters themselves.
pub use plotters::style::{RGBColor, BLACK, BLUE, RED};

/// An SVG document drawn here, for a page to show inline ([`crate::Doc::figure`]). Only this
/// module makes one, so what a page inlines unescaped is always a plot, never text from a
/// record or a user.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Svg(String);

impl Svg {
    pub fn as_str(&self) -> &str {
        &self.0
    }
    /// Nothing was drawn (no finite point).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// The SVG document, to write as a file of its own.
    pub fn into_string(self) -> String {
        self.0
    }
}

/// Largest number of points kept per plotted series.
pub const MAX_POINTS: usize = 2000;

const WIDTH: u32 = 900;
const PANEL_HEIGHT: u32 = 260;
const TITLE_HEIGHT: u32 = 40;

/// One line of a panel.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub dashed: bool,
    /// (t, value), already decimated.
    pub points: Vec<(f64, f64)>,
}

/// One panel: a y axis with its label (with unit) and the lines drawn on it.
pub struct Panel {
    pub y_label: String,
    pub series: Vec<Series>,
}

pub const SMC_COLOR: RGBColor = RGBColor(200, 30, 30);
pub const AFSMC_COLOR: RGBColor = RGBColor(20, 60, 200);
/// Colours of the four paper cases in the Psi_hat figure.
pub const CASE_COLORS: [RGBColor; 6] = [
    RGBColor(20, 60, 200),
    RGBColor(200, 30, 30),
    RGBColor(20, 140, 40),
    RGBColor(150, 60, 170),
    RGBColor(220, 130, 0),
    RGBColor(60, 60, 60),
];

/// Reduce `(t, v)` to at most about `max_points` points keeping, in each of `max_points / 2`
/// consecutive buckets, the minimum and the maximum (in time order), so that peaks and chatter
/// survive. The first and last points are always kept; non-finite values are skipped.
pub fn decimate(t: &[f64], v: &[f64], max_points: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(v.len());
    let finite = |i: usize| t[i].is_finite() && v[i].is_finite();
    if n <= max_points {
        return (0..n).filter(|&i| finite(i)).map(|i| (t[i], v[i])).collect();
    }
    let buckets = (max_points / 2).max(1);
    let mut keep: Vec<usize> = Vec::with_capacity(max_points + 2);
    for b in 0..buckets {
        let (lo, hi) = (b * n / buckets, ((b + 1) * n / buckets).min(n));
        let mut extrema: Option<(usize, usize)> = None;
        for i in (lo..hi).filter(|&i| finite(i)) {
            extrema = Some(match extrema {
                None => (i, i),
                Some((imin, imax)) => (if v[i] < v[imin] { i } else { imin }, if v[i] > v[imax] { i } else { imax }),
            });
        }
        if let Some((imin, imax)) = extrema {
            keep.push(imin.min(imax));
            if imin != imax {
                keep.push(imin.max(imax));
            }
        }
    }
    for end in [0, n - 1] {
        if finite(end) && !keep.contains(&end) {
            keep.push(end);
        }
    }
    keep.sort_unstable();
    keep.into_iter().map(|i| (t[i], v[i])).collect()
}

/// Split a series into dashes along time: "on" during the first `duty` of every `period`.
/// Dashes are defined in time rather than along the drawn path so that a chattering signal costs
/// a bounded number of SVG elements.
fn dashes(points: &[(f64, f64)], period: f64, duty: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for &p in points {
        let on = (p.0 / period).rem_euclid(1.0) < duty;
        if on {
            cur.push(p);
        } else if !cur.is_empty() {
            if cur.len() == 1 {
                cur.push(p);
            }
            out.push(std::mem::take(&mut cur));
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

fn y_range(series: &[Series]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &(_, v) in &s.points {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 1e-12 { 0.06 * span } else { 0.5 * lo.abs().max(1e-3) };
    (lo - pad, hi + pad)
}

/// A figure plotters could not draw.
#[derive(Debug, thiserror::Error)]
#[error("drawing {figure}: {message}")]
pub struct PlotError {
    pub figure: String,
    pub message: String,
}

fn err<E: std::fmt::Display>(figure: &str) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError { figure: figure.to_string(), message: e.to_string() }
}

/// Render stacked panels sharing the time axis [0, t_end] into an SVG document.
pub fn panels_svg(title: &str, t_end: f64, panels: &[Panel]) -> Result<String, PlotError> {
    let height = TITLE_HEIGHT + PANEL_HEIGHT * panels.len() as u32;
    let mut buf = String::new();
    {
        let e = err(title);
        let root = SVGBackend::with_string(&mut buf, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(&e)?;
        let areas = root.split_evenly((panels.len(), 1));
        let period = t_end / 200.0;
        for (area, panel) in areas.iter().zip(panels) {
            let (y0, y1) = y_range(&panel.series);
            let mut chart = ChartBuilder::on(area)
                .margin_left(10)
                .margin_right(20)
                .margin_top(6)
                .margin_bottom(4)
                .x_label_area_size(34)
                .y_label_area_size(64)
                .build_cartesian_2d(0.0..t_end, y0..y1)
                .map_err(&e)?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(panel.y_label.as_str())
                // 2, not 2.0: ticks by the reports' number rules
                .x_label_formatter(&|v| crate::format::short(*v, 4))
                .y_label_formatter(&|v| crate::format::short(*v, 4))
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 14))
                .max_light_lines(2)
                .light_line_style(RGBColor(238, 238, 238))
                .bold_line_style(RGBColor(205, 205, 205))
                .draw()
                .map_err(&e)?;
            for s in &panel.series {
                let style = ShapeStyle { color: s.color.to_rgba(), filled: false, stroke_width: 1 };
                let legend_style = ShapeStyle { stroke_width: 2, ..style };
                if s.dashed {
                    let pieces = dashes(&s.points, period, 0.6);
                    chart
                        .draw_series(pieces.into_iter().map(|d| PathElement::new(d, style)))
                        .map_err(&e)?
                        .label(s.label.as_str())
                        .legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (7, 0)], legend_style)
                                + PathElement::new(vec![(12, 0), (19, 0)], legend_style)
                        });
                } else {
                    chart
                        .draw_series(LineSeries::new(s.points.iter().copied(), style))
                        .map_err(&e)?
                        .label(s.label.as_str())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 19, y)], legend_style));
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(120, 120, 120))
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(&e)?;
        }
        root.present().map_err(&e)?;
    }
    Ok(buf)
}

/// One line of a [`line_svg`] plot: label, colour, points. A non-finite point breaks the line, so
/// separate stretches (prediction windows) are not joined.
pub type Line<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// A line plot (empty when there is nothing finite to draw).
pub fn line_svg(title: &str, x_label: &str, y_label: &str, lines: &[Line]) -> Svg {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 320)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let pts = lines.iter().flat_map(|s| s.2.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for (x, y) in pts {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(*x);
                x1 = x1.max(*x);
                y0 = y0.min(*y);
                y1 = y1.max(*y);
            }
        }
        if !x0.is_finite() || !y0.is_finite() {
            return Svg::default();
        }
        if !(x0 < x1) {
            x1 = x0 + 1.0;
        }
        let pad = 0.05 * (y1 - y0).max(1e-9);
        // Headroom for the legend (upper right, about 20 px per line of a 240 px plot area),
        // so that it does not cover the data.
        let legend_room = (y1 - y0).max(1e-9) * (0.06 + 0.1 * lines.len() as f64);
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad + legend_room))
        else {
            return Svg::default();
        };
        let _ = chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&|v| crate::format::short(*v, 4))
            .y_label_formatter(&|v| crate::format::short(*v, 4))
            .draw();
        for (name, color, pts) in lines {
            let color = *color;
            let style = color.stroke_width(2);
            let mut labelled = false;
            for stretch in pts.split(|p| !(p.0.is_finite() && p.1.is_finite())).filter(|s| !s.is_empty()) {
                if let Ok(s) = chart.draw_series(LineSeries::new(stretch.iter().copied(), style)) {
                    if !labelled {
                        s.label(*name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                        labelled = true;
                    }
                }
            }
        }
        let _ = chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw();
        let _ = root.present();
    }
    Svg(buf)
}

/// A scatter plot (empty when the points span no area).
pub fn scatter_svg(title: &str, x_label: &str, y_label: &str, pts: &[(f64, f64)]) -> Svg {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (600, 320)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let fin = pts.iter().filter(|(a, b)| a.is_finite() && b.is_finite());
        let (x0, x1) = fin.clone().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let (y0, y1) = fin.clone().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
        if !(x0 < x1 && y0 < y1) {
            return Svg::default();
        }
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
        else {
            return Svg::default();
        };
        let _ = chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&|v| crate::format::short(*v, 4))
            .y_label_formatter(&|v| crate::format::short(*v, 4))
            .draw();
        let _ = chart.draw_series(fin.map(|p| Circle::new(*p, 1, BLUE.mix(0.4).filled())));
        let _ = root.present();
    }
    Svg(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extrema_and_ends() {
        let n = 10_001;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        // Alternating chatter of growing amplitude: every extreme must survive.
        let v: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { i as f64 } else { -(i as f64) }).collect();
        let d = decimate(&t, &v, 2000);
        assert!(d.len() <= 2002, "{}", d.len());
        assert_eq!(d.first().unwrap().0, 0.0);
        assert_eq!(d.last().unwrap().0, t[n - 1]);
        let max = d.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = d.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!(max, 10_000.0);
        assert_eq!(min, -9_999.0);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn dashes_alternate() {
        let p: Vec<(f64, f64)> = (0..=1000).map(|i| (i as f64 * 0.01, 0.0)).collect();
        let d = dashes(&p, 0.1, 0.6);
        assert_eq!(d.len(), 100);
        assert!(d.iter().all(|s| s.len() >= 2));
    }
}
