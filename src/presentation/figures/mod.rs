//! Figures of an analysed run: one per figure of the paper plus a picture of
//! the force network, as SVG and PNG in `<run>/figures/`.
//!
//! A figure is built in two steps. The builders in this module turn a
//! [`RunAnalysis`] (and, for the force network, one stored snapshot) into a
//! plain description, [`Figure`]: panels placed on a canvas, each with axes
//! and a list of [`Series`] (points and a drawing style). The renderer then
//! draws that description with plotters, once into an SVG string and once
//! into an RGB buffer encoded as PNG, and both files are written atomically.
//! Keeping the data apart from the drawing lets tests check what a figure
//! shows without parsing images.
//!
//! The model and the renderer are public (feature `figures`), so a program
//! of its own draws its figures as the report does: build a [`Figure`] of
//! [`Panel`]s with [`Axis`], [`Series`] and [`Style`], then
//! [`render_svg`], [`render_png`] or [`write_figures`]
//! (`benches/scaling.rs` draws its log-log figure so).
//!
//! Orientations are those of the analysis: α′ measured from the compression
//! axis (y) under pure shear, from each state's major principal stress axis
//! under simple shear, so α′ = 0 is the compression direction and α′ = 90°
//! the extension direction.
//!
//! PNG text is rendered with DejaVu Sans, embedded from `assets/fonts/`
//! (Bitstream Vera licence, see `assets/fonts/LICENSE-DejaVu.txt`), so no
//! system font or font library is needed.

mod build;
mod render;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use crate::analysis::pipeline::RunAnalysis;
use crate::error::{Error, Result};
use crate::store::{remove_temporaries_in, write_atomic};

pub(crate) use build::{C, panel};
pub use build::{
    fig1_stress, fig2_pfn, fig3_conditional, fig4_params_vs_alpha, fig5_params_vs_gamma, fig6_an,
    fig7_ft, force_network,
};
pub use render::{render_png, render_svg};

/// A colour, RGB.
pub type Rgb = [u8; 3];

/// How a [`Series`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A solid line through the points.
    Line,
    /// A dashed line.
    Dashed,
    /// A dotted line.
    Dotted,
    /// Markers, filled or open.
    Markers {
        /// Filled (true) or open circles.
        filled: bool,
    },
    /// Markers with vertical error bars ±`sizes[k]`.
    ErrorBars {
        /// Filled (true) or open circles.
        filled: bool,
    },
    /// A shaded band `y ± sizes[k]`.
    Band,
    /// Large filled circles marking selected points.
    Highlight,
    /// Disk outlines of radius `sizes[k]` (data units) centred on the points.
    Disks,
    /// Contact bonds: points in pairs (start, end), widths `sizes[k]` in data units.
    Bonds,
}

/// One data series of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text; empty for no legend entry.
    pub label: String,
    /// Drawing style.
    pub style: Style,
    /// Colour.
    pub color: Rgb,
    /// Points (x, y); for a polar panel (α′ in radians, r).
    pub points: Vec<[f64; 2]>,
    /// Per-point sizes: error bars, band half-widths, disk radii or bond
    /// widths (one per bond, i.e. per pair of points); empty otherwise.
    pub sizes: Vec<f64>,
}

impl Series {
    /// A series without sizes.
    pub fn new(label: impl Into<String>, style: Style, color: Rgb, points: Vec<[f64; 2]>) -> Self {
        Series {
            label: label.into(),
            style,
            color,
            points,
            sizes: Vec::new(),
        }
    }

    /// The series with per-point sizes.
    pub fn with_sizes(mut self, sizes: Vec<f64>) -> Self {
        self.sizes = sizes;
        self
    }

    /// Whether every coordinate and size is finite.
    #[cfg(test)]
    pub fn is_finite(&self) -> bool {
        self.points
            .iter()
            .all(|p| p[0].is_finite() && p[1].is_finite())
            && self.sizes.iter().all(|s| s.is_finite())
    }
}

/// An axis of a Cartesian panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Label, with symbol and unit.
    pub label: String,
    /// Logarithmic scale.
    pub log: bool,
    /// Fixed range; `None` fits the data.
    pub range: Option<[f64; 2]>,
}

impl Axis {
    /// A linear axis fitted to the data.
    pub fn linear(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            log: false,
            range: None,
        }
    }

    /// A logarithmic axis fitted to the data.
    pub fn log(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            log: true,
            range: None,
        }
    }

    /// The axis with a fixed range.
    pub fn range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some([lo, hi]);
        self
    }
}

/// What kind of plot a panel is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PanelKind {
    /// x–y axes.
    Cartesian,
    /// Polar plot of r(α′), drawn with the compression axis vertical and a
    /// reference circle r = 1; points are mirrored to α′ + π.
    Polar,
    /// Equal-aspect picture in data units (the force network).
    Network,
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Legend {
    /// No legend.
    None,
    /// Upper left corner.
    UpperLeft,
    /// Upper right corner.
    UpperRight,
    /// Lower left corner.
    LowerLeft,
    /// Lower right corner.
    LowerRight,
}

/// One panel of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Placement on the canvas as fractions `[x0, y0, x1, y1]`, y from the top.
    pub area: [f64; 4],
    /// Caption above the panel.
    pub title: String,
    /// Kind of plot.
    pub kind: PanelKind,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// The data.
    pub series: Vec<Series>,
    /// Legend position.
    pub legend: Legend,
}

/// A figure: named panels on a canvas.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem (`fig1_stress` → `fig1_stress.svg`, `fig1_stress.png`).
    pub name: String,
    /// Title drawn at the top.
    pub title: String,
    /// One-line description for the report.
    pub caption: String,
    /// Canvas size in pixels.
    pub size: (u32, u32),
    /// Panels, drawn in order (later panels on top).
    pub panels: Vec<Panel>,
}

impl Figure {
    /// Every series of every panel.
    #[cfg(test)]
    pub fn series(&self) -> impl Iterator<Item = &Series> {
        self.panels.iter().flat_map(|p| p.series.iter())
    }
}

/// The figures written for a run, with their files.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureFiles {
    /// File stem of the figure.
    pub name: String,
    /// Caption.
    pub caption: String,
    /// The SVG.
    pub svg: PathBuf,
    /// The PNG.
    pub png: PathBuf,
}

/// Builds every figure of an analysed run stored in `run_dir` (the force
/// network reads the saturated state's snapshot from there; it is left out
/// when `run_dir` holds no stored states, as for `softshear analyse`).
pub fn build_all(run_dir: &Path, a: &RunAnalysis) -> Result<Vec<Figure>> {
    if a.states.is_empty() {
        return Err(Error::Plot {
            figure: "all".into(),
            message: "the analysis holds no states".into(),
        });
    }
    let sel = a.selected();
    let net_step = a.states[sel.saturated].step;
    let store = crate::store::RunDir::new(run_dir);
    let mut figures = vec![
        fig1_stress(a),
        fig2_pfn(a),
        fig3_conditional(a),
        fig4_params_vs_alpha(a),
        fig5_params_vs_gamma(a),
        fig6_an(a),
        fig7_ft(a),
    ];
    if store.state_path(net_step).exists() {
        figures.push(force_network(&store.load_state(net_step)?)?);
    }
    Ok(figures)
}

/// Renders `figures` into `dir` as `<name>.svg` and `<name>.png`, after
/// removing the temporaries interrupted writes left there.
pub fn write_figures(figures: &[Figure], dir: &Path) -> Result<Vec<FigureFiles>> {
    remove_temporaries_in(dir)?;
    let mut out = Vec::with_capacity(figures.len());
    for fig in figures {
        let svg = dir.join(format!("{}.svg", fig.name));
        let png = dir.join(format!("{}.png", fig.name));
        write_atomic(&svg, render_svg(fig)?.as_bytes())?;
        write_atomic(&png, &render_png(fig)?)?;
        out.push(FigureFiles {
            name: fig.name.clone(),
            caption: fig.caption.clone(),
            svg,
            png,
        });
    }
    Ok(out)
}
