//! The plotting model: a [`Figure`] is panels on a canvas, each with its
//! axes and [`Series`] (points and a drawing style); plain data that the
//! builders make and the renderer draws.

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
