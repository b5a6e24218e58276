//! Drawing a [`Figure`] with plotters: SVG into a string, PNG into an RGB
//! buffer encoded with the `png` crate.

use std::sync::OnceLock;

use plotters::backend::RGBPixel;
use plotters::coord::Shift;
use plotters::coord::combinators::{IntoLogRange, LogCoord};
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::model::{Figure, Legend, Panel, PanelKind, Rgb, Style};
use crate::error::{Error, Result};

/// DejaVu Sans (Bitstream Vera licence), for text in PNGs.
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

fn plot_err(fig: &Figure, message: impl std::fmt::Display) -> Error {
    Error::Plot {
        figure: fig.name.clone(),
        message: message.to_string(),
    }
}

fn register_font() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok())
}

/// Renders a figure as SVG text.
pub fn render_svg(fig: &Figure) -> Result<String> {
    if !register_font() {
        return Err(plot_err(fig, "the embedded font could not be read"));
    }
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, fig.size).into_drawing_area();
        draw_figure(&root, fig).map_err(|m| plot_err(fig, m))?;
        root.present().map_err(|e| plot_err(fig, e))?;
    }
    Ok(s)
}

/// Renders a figure as PNG bytes (8-bit RGB).
pub fn render_png(fig: &Figure) -> Result<Vec<u8>> {
    if !register_font() {
        return Err(plot_err(fig, "the embedded font could not be read"));
    }
    let (w, h) = fig.size;
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let backend = BitMapBackend::<RGBPixel>::with_buffer_and_format(&mut buf, (w, h))
            .map_err(|e| plot_err(fig, e))?;
        let root = backend.into_drawing_area();
        draw_figure(&root, fig).map_err(|m| plot_err(fig, m))?;
        root.present().map_err(|e| plot_err(fig, e))?;
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| plot_err(fig, e))?;
        wr.write_image_data(&buf).map_err(|e| plot_err(fig, e))?;
        wr.finish().map_err(|e| plot_err(fig, e))?;
    }
    Ok(out)
}

type Res<T = ()> = std::result::Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

fn draw_figure<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> Res {
    root.fill(&WHITE).map_err(s)?;
    let title_h = if fig.title.is_empty() { 4 } else { 34 };
    if !fig.title.is_empty() {
        root.draw_text(
            &fig.title,
            &TextStyle::from((FAMILY, 21).into_font()).color(&BLACK),
            (12, 8),
        )
        .map_err(s)?;
    }
    let body = root.clone().margin(title_h, 4, 4, 4);
    let (bw, bh) = body.dim_in_pixel();
    for p in &fig.panels {
        let [x0, y0, x1, y1] = p.area;
        let px = |f: f64, n: u32| (f.clamp(0.0, 1.0) * n as f64).round() as u32;
        let (l, t) = (px(x0, bw), px(y0, bh));
        let (w, h) = (
            px(x1, bw).saturating_sub(l).max(1),
            px(y1, bh).saturating_sub(t).max(1),
        );
        let sub = body.clone().shrink((l, t), (w, h));
        sub.fill(&WHITE).map_err(s)?;
        match p.kind {
            PanelKind::Cartesian => draw_cartesian(&sub, p)?,
            PanelKind::Polar => draw_polar(&sub, p)?,
            PanelKind::Network => draw_network(&sub, p)?,
        }
    }
    Ok(())
}

/// Tick labels: short decimals, or scientific notation outside [1e-3, 1e4).
fn fmt_tick(v: &f64) -> String {
    let v = *v;
    // Ticks are multiples of a round step; |v| this small is rounding noise.
    if v.abs() < 1e-12 || !v.is_finite() {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e4).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let t = format!("{v:.digits$}");
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    } else {
        let t = format!("{v:.0e}");
        let (mant, exp) = t.split_once('e').unwrap_or((t.as_str(), "0"));
        let sup: String = exp
            .chars()
            .map(|c| match c {
                '-' => '⁻',
                '0' => '⁰',
                '1' => '¹',
                '2' => '²',
                '3' => '³',
                '4' => '⁴',
                '5' => '⁵',
                '6' => '⁶',
                '7' => '⁷',
                '8' => '⁸',
                '9' => '⁹',
                c => c,
            })
            .collect();
        if mant == "1" {
            format!("10{sup}")
        } else {
            format!("{mant}×10{sup}")
        }
    }
}

/// The data extent of a panel along one coordinate (`k` = 0 for x, 1 for
/// y), including error bars and bands, positive values only for log axes.
fn extent(p: &Panel, k: usize, log: bool) -> [f64; 2] {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let mut take = |v: f64| {
        if v.is_finite() && (!log || v > 0.0) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    };
    for ser in &p.series {
        let spread = k == 1 && matches!(ser.style, Style::ErrorBars { .. } | Style::Band);
        for (i, pt) in ser.points.iter().enumerate() {
            take(pt[k]);
            if let (true, Some(e)) = (spread, ser.sizes.get(i)) {
                if ser.style == Style::Band || !log {
                    take(pt[k] + e);
                }
                if !log {
                    take(pt[k] - e);
                }
            }
        }
    }
    if !lo.is_finite() {
        return if log { [0.1, 1.0] } else { [0.0, 1.0] };
    }
    if log {
        let (l, h) = (lo.log10(), hi.log10());
        let pad = ((h - l) * 0.05).max(0.05);
        [10f64.powf(l - pad), 10f64.powf(h + pad)]
    } else {
        let pad = if hi > lo {
            (hi - lo) * 0.05
        } else {
            lo.abs().max(1.0) * 0.05
        };
        [lo - pad, hi + pad]
    }
}

/// A range plotters can draw: finite, increasing, and for a log axis
/// positive and at most 200 decades wide (plotters' tick search counts the
/// decades, hi/lo, into an integer: an infinite ratio, e.g. from subnormal
/// data or a range reaching 0, makes it loop forever).
fn drawable(r: [f64; 2], log: bool) -> [f64; 2] {
    let [lo, hi] = r;
    if log {
        let hi = hi.min(1e300);
        let lo = lo.max(hi * 1e-200);
        if lo.is_finite() && hi.is_finite() && hi > lo && lo > 0.0 {
            [lo, hi]
        } else {
            [0.1, 1.0]
        }
    } else if lo.is_finite() && hi.is_finite() && hi > lo {
        r
    } else if lo.is_finite() {
        [lo - 0.5, lo + 0.5]
    } else {
        [0.0, 1.0]
    }
}

fn draw_cartesian<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Res {
    let xr = drawable(p.x.range.unwrap_or_else(|| extent(p, 0, p.x.log)), p.x.log);
    let yr = drawable(p.y.range.unwrap_or_else(|| extent(p, 1, p.y.log)), p.y.log);
    let lin = |r: [f64; 2]| RangedCoordf64::from(r[0]..r[1]);
    let log = |r: [f64; 2]| LogCoord::from((r[0]..r[1]).log_scale());
    match (p.x.log, p.y.log) {
        (false, false) => chart(area, p, lin(xr), lin(yr), xr, yr),
        (false, true) => chart(area, p, lin(xr), log(yr), xr, yr),
        (true, false) => chart(area, p, log(xr), lin(yr), xr, yr),
        (true, true) => chart(area, p, log(xr), log(yr), xr, yr),
    }
}

fn inside(r: [f64; 2], v: f64) -> bool {
    let (lo, hi) = if r[0] <= r[1] {
        (r[0], r[1])
    } else {
        (r[1], r[0])
    };
    v.is_finite() && v >= lo && v <= hi
}

/// Maximal runs of consecutive points inside the ranges (lines are broken
/// where they leave the panel).
fn runs(pts: &[[f64; 2]], xr: [f64; 2], yr: [f64; 2]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for p in pts {
        if inside(xr, p[0]) && inside(yr, p[1]) {
            cur.push((p[0], p[1]));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn chart<DB, X, Y>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    xc: X,
    yc: Y,
    xr: [f64; 2],
    yr: [f64; 2],
) -> Res
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut ch = ChartBuilder::on(area)
        .caption(&p.title, (FAMILY, 16))
        .margin(8)
        .margin_right(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(xc, yc)
        .map_err(s)?;
    ch.configure_mesh()
        .x_desc(p.x.label.as_str())
        .y_desc(p.y.label.as_str())
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 16))
        .bold_line_style(RGBColor(220, 220, 220))
        .light_line_style(RGBColor(242, 242, 242))
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&fmt_tick)
        .y_label_formatter(&fmt_tick)
        .draw()
        .map_err(s)?;
    let mut labelled = false;
    for ser in &p.series {
        let c = rgb(ser.color);
        let line = ShapeStyle {
            color: c.to_rgba(),
            filled: false,
            stroke_width: 2,
        };
        let legend_line =
            move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 22, y)], line);
        let mut first = !ser.label.is_empty();
        labelled |= first;
        match ser.style {
            Style::Line | Style::Dashed | Style::Dotted => {
                let (dash, gap) = match ser.style {
                    Style::Dashed => (9, 5),
                    _ => (2, 4),
                };
                for run in runs(&ser.points, xr, yr) {
                    let anno = if ser.style == Style::Line {
                        ch.draw_series(LineSeries::new(run, line)).map_err(s)?
                    } else {
                        ch.draw_series(DashedLineSeries::new(run, dash, gap, line))
                            .map_err(s)?
                    };
                    if first {
                        first = false;
                        if ser.style == Style::Line {
                            anno.label(ser.label.as_str()).legend(legend_line);
                        } else {
                            anno.label(ser.label.as_str()).legend(move |(x, y)| {
                                let seg = |k: i32| {
                                    let a = (k * (dash + gap)).min(22);
                                    let b = (a + dash).min(22);
                                    PathElement::new(vec![(a, 0), (b, 0)], line)
                                };
                                EmptyElement::at((x, y)) + seg(0) + seg(1) + seg(2) + seg(3)
                            });
                        }
                    }
                }
            }
            Style::Markers { filled } | Style::ErrorBars { filled } => {
                if let Style::ErrorBars { .. } = ser.style {
                    let bars = ser.points.iter().zip(&ser.sizes).filter_map(|(pt, e)| {
                        if !inside(xr, pt[0]) || !inside(yr, pt[1]) {
                            return None;
                        }
                        let lo = pt[1] - e;
                        let lo = if inside(yr, lo) { lo } else { yr[0].min(yr[1]) };
                        let hi = pt[1] + e;
                        let hi = if inside(yr, hi) { hi } else { yr[0].max(yr[1]) };
                        Some(PathElement::new(
                            vec![(pt[0], lo), (pt[0], hi)],
                            c.stroke_width(1),
                        ))
                    });
                    ch.draw_series(bars).map_err(s)?;
                }
                let style = if filled {
                    c.filled()
                } else {
                    c.stroke_width(2)
                };
                let pts = ser
                    .points
                    .iter()
                    .filter(|pt| inside(xr, pt[0]) && inside(yr, pt[1]))
                    .map(move |pt| Circle::new((pt[0], pt[1]), 4, style));
                let anno = ch.draw_series(pts).map_err(s)?;
                if first {
                    anno.label(ser.label.as_str())
                        .legend(move |(x, y)| Circle::new((x + 11, y), 4, style));
                }
            }
            Style::Highlight => {
                let pts = ser
                    .points
                    .iter()
                    .filter(|pt| inside(xr, pt[0]) && inside(yr, pt[1]))
                    .map(move |pt| {
                        EmptyElement::at((pt[0], pt[1]))
                            + Circle::new((0, 0), 7, c.filled())
                            + Circle::new((0, 0), 7, BLACK.stroke_width(1))
                    });
                let anno = ch.draw_series(pts).map_err(s)?;
                if first {
                    anno.label(ser.label.as_str())
                        .legend(move |(x, y)| Circle::new((x + 11, y), 6, c.filled()));
                }
            }
            Style::Band => {
                let clamp = |v: f64| {
                    let (lo, hi) = (yr[0].min(yr[1]), yr[0].max(yr[1]));
                    if v.is_finite() { v.clamp(lo, hi) } else { lo }
                };
                let mut poly: Vec<(f64, f64)> = Vec::new();
                let pts: Vec<_> = ser
                    .points
                    .iter()
                    .zip(&ser.sizes)
                    .filter(|(pt, _)| inside(xr, pt[0]))
                    .collect();
                for (pt, e) in &pts {
                    poly.push((pt[0], clamp(pt[1] + **e)));
                }
                for (pt, e) in pts.iter().rev() {
                    poly.push((pt[0], clamp(pt[1] - **e)));
                }
                let fill = c.mix(0.28).filled();
                let anno = ch
                    .draw_series(std::iter::once(Polygon::new(poly, fill)))
                    .map_err(s)?;
                if first {
                    anno.label(ser.label.as_str())
                        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 22, y + 5)], fill));
                }
            }
            Style::Disks | Style::Bonds => {
                return Err("disks and bonds belong on a network panel".into());
            }
        }
    }
    if labelled && p.legend != Legend::None {
        let pos = match p.legend {
            Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
            Legend::LowerRight => SeriesLabelPosition::LowerRight,
            _ => SeriesLabelPosition::UpperRight,
        };
        ch.configure_series_labels()
            .position(pos)
            .background_style(WHITE.mix(0.88))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FAMILY, 13))
            .draw()
            .map_err(s)?;
    }
    Ok(())
}

/// The largest square (or `aspect` = h/w rectangle) centred in `area`.
fn centred<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    aspect: f64,
    reserve: (u32, u32),
) -> DrawingArea<DB, Shift> {
    let (w, h) = area.dim_in_pixel();
    let (aw, ah) = (
        w.saturating_sub(reserve.0) as f64,
        h.saturating_sub(reserve.1) as f64,
    );
    let (tw, th) = if ah / aw > aspect {
        (aw, aw * aspect)
    } else {
        (ah / aspect, ah)
    };
    let tw = tw as u32 + reserve.0;
    let th = th as u32 + reserve.1;
    area.clone().shrink(
        ((w - tw.min(w)) / 2, (h - th.min(h)) / 2),
        (tw.min(w), th.min(h)),
    )
}

fn draw_polar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Res {
    let rmax = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q[1].abs()))
        .filter(|v| v.is_finite())
        .fold(1.0, f64::max)
        * 1.12;
    let sq = centred(area, 1.0, (0, 26));
    let mut ch = ChartBuilder::on(&sq)
        .caption(&p.title, (FAMILY, 15))
        .margin(4)
        .build_cartesian_2d(-rmax..rmax, -rmax..rmax)
        .map_err(s)?;
    let grey = RGBColor(150, 150, 150);
    // Axes: compression (y) vertical, extension (x) horizontal.
    ch.draw_series([
        PathElement::new(vec![(0.0, -rmax), (0.0, rmax)], grey.stroke_width(1)),
        PathElement::new(vec![(-rmax, 0.0), (rmax, 0.0)], grey.stroke_width(1)),
    ])
    .map_err(s)?;
    let circle: Vec<(f64, f64)> = (0..=120)
        .map(|k| {
            let t = k as f64 / 120.0 * std::f64::consts::TAU;
            (t.cos(), t.sin())
        })
        .collect();
    ch.draw_series(DashedLineSeries::new(circle, 3, 4, grey.stroke_width(1)))
        .map_err(s)?;
    ch.draw_series(std::iter::once(Text::new(
        "compression ↕",
        (-0.98 * rmax, 0.98 * rmax),
        (FAMILY, 11).into_font().color(&grey),
    )))
    .map_err(s)?;
    for ser in &p.series {
        let c = rgb(ser.color);
        let mut pts: Vec<[f64; 2]> = ser.points.clone();
        pts.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let n = pts.len();
        let xy = |q: &[f64; 2], shift: f64| {
            let a = q[0] + shift;
            (-q[1] * a.sin(), q[1] * a.cos())
        };
        let mut curve: Vec<(f64, f64)> = pts.iter().map(|q| xy(q, 0.0)).collect();
        curve.extend(pts.iter().map(|q| xy(q, std::f64::consts::PI)));
        if n > 0 {
            curve.push(curve[0]);
        }
        ch.draw_series(LineSeries::new(curve.clone(), c.stroke_width(2)))
            .map_err(s)?;
        ch.draw_series(
            curve
                .into_iter()
                .take(2 * n)
                .map(move |q| Circle::new(q, 3, c.filled())),
        )
        .map_err(s)?;
    }
    Ok(())
}

fn draw_network<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Res {
    let xr = p.x.range.unwrap_or_else(|| extent(p, 0, false));
    let yr = p.y.range.unwrap_or_else(|| extent(p, 1, false));
    let aspect = (yr[1] - yr[0]) / (xr[1] - xr[0]);
    let (lx, ly) = (64u32, 52u32);
    let sub = centred(area, aspect, (lx + 16, ly + 40));
    let mut ch = ChartBuilder::on(&sub)
        .caption(&p.title, (FAMILY, 16))
        .margin(8)
        .x_label_area_size(ly)
        .y_label_area_size(lx)
        .build_cartesian_2d(xr[0]..xr[1], yr[0]..yr[1])
        .map_err(s)?;
    ch.configure_mesh()
        .disable_mesh()
        .x_desc(p.x.label.as_str())
        .y_desc(p.y.label.as_str())
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 16))
        .x_label_formatter(&fmt_tick)
        .y_label_formatter(&fmt_tick)
        .draw()
        .map_err(s)?;
    let (pw, _) = ch.plotting_area().dim_in_pixel();
    let scale = pw as f64 / (xr[1] - xr[0]);
    for ser in &p.series {
        let c = rgb(ser.color);
        match ser.style {
            Style::Disks => {
                let disks = ser
                    .points
                    .iter()
                    .zip(&ser.sizes)
                    .map(move |(q, r)| Circle::new((q[0], q[1]), r * scale, c.stroke_width(1)));
                ch.draw_series(disks).map_err(s)?;
            }
            Style::Bonds => {
                let bonds =
                    ser.points
                        .chunks_exact(2)
                        .zip(&ser.sizes)
                        .filter_map(move |(pq, w)| {
                            let (a, b) = (pq[0], pq[1]);
                            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                            let len = dx.hypot(dy);
                            if len <= 0.0 {
                                return None;
                            }
                            let (nx, ny) = (-dy / len * w / 2.0, dx / len * w / 2.0);
                            Some(Polygon::new(
                                vec![
                                    (a[0] + nx, a[1] + ny),
                                    (b[0] + nx, b[1] + ny),
                                    (b[0] - nx, b[1] - ny),
                                    (a[0] - nx, a[1] - ny),
                                ],
                                c.filled(),
                            ))
                        });
                ch.draw_series(bonds).map_err(s)?;
            }
            _ => {
                let pts = ser
                    .points
                    .iter()
                    .map(move |q| Circle::new((q[0], q[1]), 2, c.filled()));
                ch.draw_series(pts).map_err(s)?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presentation::figures::{Axis, Figure, Legend, Panel, PanelKind, Series, Style};

    fn log_figure(points: Vec<[f64; 2]>, range: Option<[f64; 2]>) -> Figure {
        let mut y = Axis::log("P");
        y.range = range;
        Figure {
            name: "t".into(),
            title: String::new(),
            caption: String::new(),
            size: (300, 200),
            panels: vec![Panel {
                area: [0.0, 0.0, 1.0, 1.0],
                title: String::new(),
                kind: PanelKind::Cartesian,
                x: Axis::linear("x"),
                y,
                series: vec![Series::new("", Style::Line, [0, 0, 0], points)],
                legend: Legend::None,
            }],
        }
    }

    #[test]
    fn log_axes_of_subnormal_or_unbounded_data_render() {
        // 5e-324 padded by a decade underflows to 0: plotters looped forever.
        let f = log_figure(vec![[0.0, 5e-324], [1.0, 1e-3]], None);
        assert!(render_svg(&f).unwrap().contains("<svg"));
        let f = log_figure(vec![[0.0, 1.0]], Some([0.0, f64::INFINITY]));
        assert!(render_svg(&f).unwrap().contains("<svg"));
        assert_eq!(drawable([0.0, 1.0], true), [1e-200, 1.0]);
        assert_eq!(drawable([2.0, 2.0], false), [1.5, 2.5]);
    }
}
