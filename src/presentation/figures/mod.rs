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
mod model;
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
pub use model::{Axis, Figure, Legend, Panel, PanelKind, Rgb, Series, Style};
pub use render::{render_png, render_svg};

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
