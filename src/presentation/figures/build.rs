//! The builders: one [`Figure`] per figure of the paper, and the force network.

use forcestat::fourier_fit::HarmonicFit;
use forcestat::tanh_fit::TanhFit;

use super::model::{Axis, Figure, Legend, Panel, PanelKind, Rgb, Series, Style};
use crate::analysis::pipeline::{RunAnalysis, StateAnalysis};
use crate::error::Result;
use crate::store::Snapshot;

/// Colours (the usual ten-colour cycle, minus the greys).
pub(crate) const C: [Rgb; 8] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
    [255, 127, 14],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];
const BLACK: Rgb = [0, 0, 0];
const GREY: Rgb = [120, 120, 120];

/// Side of the force-network window, in mean radii.
const NETWORK_WINDOW: f64 = 50.0;

/// The paper's τ/p fit, m tanh(γ/γ₀).
pub(crate) const PAPER_STRESS_RATIO: (f64, f64) = (0.167, 0.005);
/// The paper's a_b fit, m tanh(nγ).
pub(crate) const PAPER_AB: (f64, f64) = (0.51, 124.5);

/// The direction α′ = 0, in words: the fixed compression axis under pure
/// shear, each state's major principal stress axis under simple shear
/// ([`crate::ShearProtocol::rotating_frame`]).
fn origin_name(a: &RunAnalysis) -> &'static str {
    if a.protocol.rotating_frame() {
        "major principal stress axis"
    } else {
        "compression axis"
    }
}

pub(crate) fn panel(area: [f64; 4], title: impl Into<String>, x: Axis, y: Axis) -> Panel {
    Panel {
        area,
        title: title.into(),
        kind: PanelKind::Cartesian,
        x,
        y,
        series: Vec::new(),
        legend: Legend::UpperLeft,
    }
}

fn gammas(a: &RunAnalysis) -> Vec<f64> {
    a.states.iter().map(|s| s.gamma).collect()
}

fn curve(xs: &[f64], f: impl Fn(f64) -> f64) -> Vec<[f64; 2]> {
    xs.iter().map(|&x| [x, f(x)]).collect()
}

fn grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|k| lo + (hi - lo) * k as f64 / n as f64)
        .collect()
}

fn gamma_grid(a: &RunAnalysis) -> Vec<f64> {
    let gmax = a.states.iter().map(|s| s.gamma).fold(0.0, f64::max);
    grid(0.0, gmax.max(1e-6), 200)
}

fn tanh_series(label: String, fit: &TanhFit, g: &[f64], color: Rgb, style: Style) -> Series {
    let (m, g0) = (fit.m, fit.gamma0);
    Series::new(label, style, color, curve(g, |x| m * (x / g0).tanh()))
}

/// Distinct selected states in increasing γ (zero, mid, saturated, largest).
fn selected_list(a: &RunAnalysis) -> Vec<usize> {
    let s = a.selected();
    let mut v = vec![s.zero, s.mid, s.saturated, s.largest];
    v.dedup();
    v.sort_unstable();
    v.dedup();
    v
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// A range that ignores outliers: the quartiles widened by three
/// interquartile ranges, clipped to the data, padded by 8 %.
fn robust_range(values: &[f64]) -> Option<[f64; 2]> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    let (q1, q3) = (q(0.25), q(0.75));
    let iqr = (q3 - q1).max(1e-3 * q3.abs().max(1e-12));
    let lo = (q1 - 3.0 * iqr).max(v[0]);
    let hi = (q3 + 3.0 * iqr).min(v[v.len() - 1]);
    let pad = ((hi - lo) * 0.08).max(1e-9);
    Some([lo - pad, hi + pad])
}

fn count_outside(values: &[f64], r: Option<[f64; 2]>) -> usize {
    match r {
        Some([lo, hi]) => values
            .iter()
            .filter(|v| v.is_finite() && (**v < lo || **v > hi))
            .count(),
        None => 0,
    }
}

fn gamma_label(g: f64) -> String {
    format!("γ = {g:.4}")
}

/// Figure 1: anisotropies, τ/p with its tanh fit, and p versus γ; polar
/// plots of f̄_n(α′) at γ = 0, the middle of the rise and saturation.
pub fn fig1_stress(a: &RunAnalysis) -> Figure {
    let st = &a.states;
    let g = gammas(a);
    let sel = a.selected();
    let mut main = panel(
        [0.0, 0.0, 0.66, 0.68],
        "anisotropies and stress ratio",
        Axis::linear("shear strain γ"),
        Axis::linear("a, a_n, a_t, τ/p"),
    );
    let col = |f: &dyn Fn(&StateAnalysis) -> f64| -> Vec<[f64; 2]> {
        st.iter().map(|s| [s.gamma, f(s)]).collect()
    };
    main.series = vec![
        Series::new("a (fabric)", Style::Line, C[0], col(&|s| s.tensor.a)),
        Series::new(
            "a_n (normal force)",
            Style::Line,
            C[1],
            col(&|s| s.tensor.a_n),
        ),
        Series::new(
            "a_t (tangential force)",
            Style::Line,
            C[2],
            col(&|s| s.tensor.a_t),
        ),
        Series::new("τ/p", Style::Line, BLACK, col(&|s| s.stress_ratio)),
        Series::new(
            "(a + a_n + a_t)/2",
            Style::Dotted,
            GREY,
            col(&|s| s.check.first_order),
        ),
    ];
    let gg = gamma_grid(a);
    if let Some(fit) = &a.stress_ratio_fit {
        main.series.push(tanh_series(
            format!("fit m tanh(γ/γ₀): m = {:.3}, γ₀ = {:.4}", fit.m, fit.gamma0),
            fit,
            &gg,
            C[3],
            Style::Dashed,
        ));
    }
    let (pm, pg) = PAPER_STRESS_RATIO;
    main.series.push(Series::new(
        "paper: 0.167 tanh(γ/0.005)",
        Style::Dotted,
        C[4],
        curve(&gg, |x| pm * (x / pg).tanh()),
    ));
    let hl: Vec<[f64; 2]> = selected_list(a)
        .into_iter()
        .map(|k| [st[k].gamma, st[k].stress_ratio])
        .collect();
    main.series.push(Series::new(
        "states of Figs. 2 and 7",
        Style::Highlight,
        BLACK,
        hl,
    ));
    let mut p = panel(
        [0.0, 0.68, 0.66, 1.0],
        "",
        Axis::linear("shear strain γ"),
        Axis::linear("pressure p [k_n]"),
    );
    p.legend = Legend::UpperRight;
    p.series = vec![
        Series::new(
            "p",
            Style::Dotted,
            BLACK,
            g.iter().zip(st).map(|(&x, s)| [x, s.pressure]).collect(),
        ),
        Series::new(
            "",
            Style::Markers { filled: false },
            BLACK,
            g.iter().zip(st).map(|(&x, s)| [x, s.pressure]).collect(),
        ),
    ];
    let mut panels = vec![main, p];
    for (n, (k, what)) in [
        (sel.zero, "start"),
        (sel.mid, "middle of the rise"),
        (sel.saturated, "saturation"),
    ]
    .into_iter()
    .enumerate()
    {
        let s = &st[k];
        let y0 = n as f64 / 3.0;
        panels.push(Panel {
            area: [0.67, y0, 1.0, y0 + 1.0 / 3.0],
            title: format!("f̄_n(α′), {what} ({})", gamma_label(s.gamma)),
            kind: PanelKind::Polar,
            x: Axis::linear(""),
            y: Axis::linear(""),
            series: vec![Series::new(
                "f̄_n",
                Style::Line,
                C[n],
                s.bin_fits
                    .iter()
                    .map(|b| [b.alpha_center, b.mean_f])
                    .collect(),
            )],
            legend: Legend::None,
        });
    }
    Figure {
        name: "fig1_stress".into(),
        title: "Fig. 1 — anisotropies, stress ratio and pressure versus shear strain".into(),
        caption: format!(
            "a, a_n, a_t (signed, principal stress frame), τ/p with its tanh fit (dashed) and the paper's fit (dotted), p; polar plots of the mean normal force per orientation f̄_n(α′) at γ = 0, the middle of the rise and saturation ({} vertical, dashed circle f̄_n = 1).",
            origin_name(a)
        ),
        size: (1300, 860),
        panels,
    }
}

/// Figure 2: P(f_n) for increasing γ (log-linear), the multinomial band,
/// the integrated joint fit and the Bessel forms at the largest γ.
pub fn fig2_pfn(a: &RunAnalysis) -> Figure {
    let st = &a.states;
    let sel = a.selected();
    let last = &st[sel.largest];
    let mut p = panel(
        [0.0, 0.0, 1.0, 1.0],
        "",
        Axis::linear("f_n = F_n/⟨F_n⟩").range(0.0, a.options.f_max),
        Axis::log("P(f_n)"),
    );
    p.legend = Legend::LowerLeft;
    let pos = |h: &forcestat::histogram::Histogram, vals: &[f64]| -> Vec<[f64; 2]> {
        h.centers
            .iter()
            .zip(vals)
            .filter(|(_, v)| v.is_finite() && **v > 0.0)
            .map(|(&f, &v)| [f, v])
            .collect()
    };
    let band: Vec<([f64; 2], f64)> = last
        .p_fn
        .centers
        .iter()
        .zip(&last.p_fn.density)
        .zip(&last.p_fn.sigma)
        .filter(|((_, d), _)| **d > 0.0)
        .map(|((&f, &d), &e)| ([f, d], finite_or_zero(e)))
        .collect();
    p.series.push(
        Series::new(
            format!("±σ multinomial, {}", gamma_label(last.gamma)),
            Style::Band,
            C[3],
            band.iter().map(|b| b.0).collect(),
        )
        .with_sizes(band.iter().map(|b| b.1).collect()),
    );
    for (n, k) in selected_list(a).into_iter().enumerate() {
        let s = &st[k];
        p.series.push(Series::new(
            gamma_label(s.gamma),
            Style::Line,
            C[n % C.len()],
            pos(&s.p_fn, &s.p_fn.density),
        ));
    }
    if !last.integrated.is_empty() {
        p.series.push(Series::new(
            "joint fit integrated over α (Eq. 8)",
            Style::Dashed,
            BLACK,
            pos(&last.p_fn, &last.integrated),
        ));
    }
    if let Some(b) = &last.bessel {
        p.series.push(Series::new(
            "Bessel form, Eq. (7) as printed",
            Style::Dotted,
            BLACK,
            pos(&last.p_fn, &b.paper),
        ));
        p.series.push(Series::new(
            "exact δ = 2 series",
            Style::Dotted,
            C[4],
            pos(&last.p_fn, &b.exact),
        ));
    }
    Figure {
        name: "fig2_pfn".into(),
        title: "Fig. 2 — distribution of normal forces for increasing γ".into(),
        caption: format!(
            "P(f_n) at the selected states; at the largest γ ({}) the multinomial ±σ band, the joint fit integrated over α (dashed), the paper's Bessel form Eq. (7) (dotted black) and the exact δ = 2 series (dotted orange).",
            gamma_label(last.gamma)
        ),
        size: (1000, 720),
        panels: vec![p],
    }
}

/// Figure 3: P(f_n|α′) along three directions at the middle of the rise,
/// with the per-bin fits; linear and log-linear.
pub fn fig3_conditional(a: &RunAnalysis) -> Figure {
    let s = &a.states[a.selected().mid];
    let nb = s.bin_fits.len();
    let bins = [0, nb / 4, nb / 2];
    let fgrid = grid(0.0, a.options.f_max, 250);
    let c = &s.conditional;
    let mut panels = Vec::new();
    for (half, log) in [(0.0, false), (0.5, true)] {
        let y = if log {
            Axis::log("P(f_n | α′)")
        } else {
            Axis::linear("P(f_n | α′)")
        };
        let mut p = panel(
            [half, 0.0, half + 0.5, 1.0],
            if log { "log-linear" } else { "linear" },
            Axis::linear("f_n = F_n/⟨F_n⟩").range(0.0, a.options.f_max),
            y,
        );
        p.legend = if log {
            Legend::LowerLeft
        } else {
            Legend::UpperRight
        };
        let mut floor = f64::INFINITY;
        for (n, &k) in bins.iter().enumerate() {
            let Some(bin) = s.bin_fits.get(k) else {
                continue;
            };
            let deg = bin.alpha_center.to_degrees();
            let what = match n {
                0 => "compression",
                1 => "diagonal",
                _ => "extension",
            };
            let (pts, err): (Vec<[f64; 2]>, Vec<f64>) = c
                .f_centers
                .iter()
                .zip(&c.conditional[k])
                .zip(&c.conditional_sigma[k])
                .filter(|((_, v), _)| !log || **v > 0.0)
                .map(|((&f, &v), &e)| ([f, v], finite_or_zero(e)))
                .unzip();
            floor = pts
                .iter()
                .map(|q| q[1])
                .filter(|v| *v > 0.0)
                .fold(floor, f64::min);
            p.series.push(
                Series::new(
                    format!("α′ = {deg:.0}° ({what}), n = {}", bin.n),
                    Style::ErrorBars { filled: true },
                    C[n],
                    pts,
                )
                .with_sizes(err),
            );
            if let Some(fit) = &bin.fit {
                let pdf: Vec<[f64; 2]> = fgrid
                    .iter()
                    .map(|&f| [f, fit.params.pdf(f)])
                    .filter(|q| q[1].is_finite() && (!log || q[1] > 0.0))
                    .collect();
                p.series.push(Series::new(
                    format!(
                        "fit ν = {:.2}, b = {:.2}, w = {:.2}, δ = {:.2}",
                        fit.params.nu, fit.params.b, fit.params.w, fit.params.delta
                    ),
                    Style::Line,
                    C[n],
                    pdf,
                ));
            }
        }
        if log && floor.is_finite() {
            let top = p
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|q| q[1]))
                .fold(floor, f64::max);
            p.y = p.y.range(floor / 3.0, top * 2.0);
        }
        panels.push(p);
    }
    Figure {
        name: "fig3_conditional".into(),
        title: format!(
            "Fig. 3 — P(f_n | α′) along three directions at the middle of the rise ({})",
            gamma_label(s.gamma)
        ),
        caption: format!(
            "Conditional distributions of the normal force in the bins along the {}, the diagonal and the {} (symbols, multinomial ±σ) with the per-bin maximum-likelihood fits of Eq. (3) (lines).",
            origin_name(a),
            if a.protocol.rotating_frame() {
                "minor principal stress axis"
            } else {
                "extension axis"
            }
        ),
        size: (1400, 640),
        panels,
    }
}

fn harmonic_curve(h: &HarmonicFit, deg: &[f64]) -> Vec<[f64; 2]> {
    curve(deg, |d| {
        h.mean * (1.0 + h.harmonic.amplitude * (2.0 * (d.to_radians() - h.harmonic.phase)).cos())
    })
}

/// Figure 4: per-bin fit parameters versus α′ at γ = 0 and at saturation,
/// with the Fourier fit of b.
pub fn fig4_params_vs_alpha(a: &RunAnalysis) -> Figure {
    let sel = a.selected();
    let states = [(sel.zero, false), (sel.saturated, true)];
    let names = ["ν", "b", "w", "δ"];
    let deg = grid(0.0, 180.0, 180);
    let mut panels = Vec::new();
    for (n, name) in names.iter().enumerate() {
        let col = (n % 2) as f64 * 0.5;
        let row = (n / 2) as f64 * 0.5;
        let mut all = Vec::new();
        let mut series = Vec::new();
        for (m, &(k, filled)) in states.iter().enumerate() {
            let s = &a.states[k];
            let mut pts = Vec::new();
            let mut err = Vec::new();
            for b in &s.bin_fits {
                let Some(f) = &b.fit else { continue };
                let (v, e) = match n {
                    0 => (f.params.nu, f.errors.nu),
                    1 => (f.params.b, f.errors.b),
                    2 => (f.params.w, f.errors.w),
                    _ => (f.params.delta, f.errors.delta),
                };
                if v.is_finite() {
                    pts.push([b.alpha_center.to_degrees(), v]);
                    err.push(finite_or_zero(e));
                    all.push(v);
                }
            }
            series.push(
                Series::new(gamma_label(s.gamma), Style::ErrorBars { filled }, C[m], pts)
                    .with_sizes(err),
            );
            if let (1, Some(h)) = (n, &s.b_fourier) {
                series.push(Series::new(
                    format!(
                        "b₀[1 + a_b cos 2(α′ − θ_b)]: a_b = {:.3}, θ_b = {:.0}°",
                        h.harmonic.amplitude,
                        h.harmonic.phase.to_degrees()
                    ),
                    Style::Dashed,
                    C[m],
                    harmonic_curve(h, &deg),
                ));
            }
        }
        let range = robust_range(&all);
        let out = count_outside(&all, range);
        let mut y = Axis::linear(*name);
        if let Some([lo, hi]) = range {
            y = y.range(lo, hi);
        }
        let title = if out > 0 {
            format!("{name}(α′)  ({out} outlier(s) outside the axis)")
        } else {
            format!("{name}(α′)")
        };
        let mut p = panel(
            [col, row, col + 0.5, row + 0.5],
            title,
            Axis::linear(format!("α′ [deg] (0 = {})", origin_name(a))).range(0.0, 180.0),
            y,
        );
        p.legend = if n == 1 {
            Legend::LowerLeft
        } else {
            Legend::UpperLeft
        };
        p.series = series;
        panels.push(p);
    }
    Figure {
        name: "fig4_params_vs_alpha".into(),
        title: "Fig. 4 — per-bin fit parameters versus orientation".into(),
        caption: "Maximum-likelihood parameters of P(f_n|α′) per 15° bin at γ = 0 (open) and at saturation (filled), ±1σ; dashed: the Fourier fit of b(α′).".into(),
        size: (1300, 900),
        panels,
    }
}

/// Figure 5: joint-fit parameters and a_b versus γ, with the tanh fits.
pub fn fig5_params_vs_gamma(a: &RunAnalysis) -> Figure {
    let st = &a.states;
    let gg = gamma_grid(a);
    let third = 1.0 / 3.0;
    let areas = [
        [0.0, 0.0, third, 0.5],
        [third, 0.0, 2.0 * third, 0.5],
        [2.0 * third, 0.0, 1.0, 0.5],
        [0.0, 0.5, third, 1.0],
        [third, 0.5, 1.0, 1.0],
    ];
    let names = ["ν", "b", "w", "δ", "a_b"];
    let mut panels = Vec::new();
    for (n, name) in names.iter().enumerate() {
        let (pts, err): (Vec<[f64; 2]>, Vec<f64>) = st
            .iter()
            .filter_map(|s| {
                let j = s.joint.as_ref()?;
                let (v, e) = match n {
                    0 => (j.params.nu, j.errors.nu),
                    1 => (j.params.b, j.errors.b),
                    2 => (j.params.w, j.errors.w),
                    3 => (j.params.delta, j.errors.delta),
                    _ => (j.params.a_b, j.errors.a_b),
                };
                v.is_finite().then_some(([s.gamma, v], finite_or_zero(e)))
            })
            .unzip();
        let mut vals: Vec<f64> = pts.iter().map(|q| q[1]).collect();
        let label = match st.iter().find_map(|s| s.joint.as_ref()) {
            Some(j) if n == 4 => format!("a_b, joint fit ({})", j.estimator),
            Some(j) => format!("joint fit ({})", j.estimator),
            None => "joint fit".into(),
        };
        let mut series =
            vec![Series::new(label, Style::ErrorBars { filled: true }, C[0], pts).with_sizes(err)];
        if n == 3 {
            series.push(Series::new(
                "δ = 2",
                Style::Dotted,
                GREY,
                curve(&[gg[0], gg[gg.len() - 1]], |_| 2.0),
            ));
            vals.push(2.0);
        }
        if n == 4 {
            if let Some(f) = &a.ab_fit {
                series.push(tanh_series(
                    format!("fit m tanh(nγ): m = {:.3}, n = {:.1}", f.m, f.rate),
                    f,
                    &gg,
                    C[0],
                    Style::Dashed,
                ));
            }
            let (pb, eb): (Vec<[f64; 2]>, Vec<f64>) = st
                .iter()
                .filter_map(|s| {
                    let b = s.b_fourier.as_ref()?;
                    b.harmonic.amplitude.is_finite().then_some((
                        [s.gamma, b.harmonic.amplitude],
                        finite_or_zero(b.amplitude_err),
                    ))
                })
                .unzip();
            vals.extend(pb.iter().map(|q| q[1]));
            series.push(
                Series::new(
                    "a_b, Fourier fit of per-bin b",
                    Style::ErrorBars { filled: false },
                    C[1],
                    pb,
                )
                .with_sizes(eb),
            );
            if let Some(f) = &a.ab_bins_fit {
                series.push(tanh_series(
                    format!("fit (per-bin b): m = {:.3}, n = {:.1}", f.m, f.rate),
                    f,
                    &gg,
                    C[1],
                    Style::Dashed,
                ));
            }
            // The free MLE beside another estimator: the jumps that estimator removes.
            let (pm, em): (Vec<[f64; 2]>, Vec<f64>) = st
                .iter()
                .filter_map(|s| {
                    let j = s.joint_mle.as_ref()?;
                    j.params
                        .a_b
                        .is_finite()
                        .then_some(([s.gamma, j.params.a_b], finite_or_zero(j.errors.a_b)))
                })
                .unzip();
            if !pm.is_empty() {
                vals.extend(pm.iter().map(|q| q[1]));
                series.push(
                    Series::new(
                        "a_b, free MLE",
                        Style::ErrorBars { filled: false },
                        C[2],
                        pm,
                    )
                    .with_sizes(em),
                );
            }
            let (pm, pn) = PAPER_AB;
            series.push(Series::new(
                "paper: 0.51 tanh(124.5 γ)",
                Style::Dotted,
                C[4],
                curve(&gg, |x| pm * (pn * x).tanh()),
            ));
        }
        let range = robust_range(&vals);
        let out = count_outside(&vals, range);
        let mut y = Axis::linear(*name);
        if let Some([lo, hi]) = range {
            y = y.range(lo, hi);
        }
        let title = if out > 0 {
            format!("{name}(γ)  ({out} outlier(s) outside the axis)")
        } else {
            format!("{name}(γ)")
        };
        let mut p = panel(areas[n], title, Axis::linear("shear strain γ"), y);
        p.legend = if n == 4 {
            Legend::LowerRight
        } else {
            Legend::UpperLeft
        };
        if n < 3 {
            p.legend = Legend::None;
        }
        p.series = series;
        panels.push(p);
    }
    Figure {
        name: "fig5_params_vs_gamma".into(),
        title: "Fig. 5 — joint-fit parameters and a_b versus shear strain".into(),
        caption: "Parameters of the joint fit of P(f_n, α′) (Eq. 6) per state, ±1σ; a_b from the joint fit by the analysis's estimator (filled), from the Fourier fit of the per-bin b and from the free maximum-likelihood fit (open), with m tanh(nγ) fits (dashed), and the paper's fit (dotted).".into(),
        size: (1400, 860),
        panels,
    }
}

/// Figure 6: a_n measured versus a_n implied by the joint fit.
pub fn fig6_an(a: &RunAnalysis) -> Figure {
    let mut tensor = Vec::new();
    let mut fourier = Vec::new();
    for s in &a.states {
        if let Some(j) = &s.joint {
            let i = j.implied;
            if s.tensor.a_n.is_finite() && i.tensor_a_n.is_finite() {
                tensor.push([s.tensor.a_n, i.tensor_a_n]);
            }
            if s.fourier.normal.amplitude.is_finite() && i.normal.amplitude.is_finite() {
                fourier.push([s.fourier.normal.amplitude, i.normal.amplitude]);
            }
        }
    }
    let (lo, hi) = tensor
        .iter()
        .chain(&fourier)
        .flat_map(|q| [q[0], q[1]])
        .fold((0.0f64, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
    let pad = 0.05 * (hi - lo).max(1e-3);
    let (lo, hi) = (lo - pad, hi + pad);
    let mut p = panel(
        [0.0, 0.0, 1.0, 1.0],
        "",
        Axis::linear("a_n, simulation").range(lo, hi),
        Axis::linear("a_n, integrated joint fit").range(lo, hi),
    );
    p.series = vec![
        Series::new("identity", Style::Dashed, BLACK, vec![[lo, lo], [hi, hi]]),
        Series::new(
            "tensor a_n (signed, principal frame)",
            Style::Markers { filled: true },
            C[0],
            tensor,
        ),
        Series::new(
            "Fourier amplitude of f̄_n(α)",
            Style::Markers { filled: false },
            C[1],
            fourier,
        ),
    ];
    Figure {
        name: "fig6_an".into(),
        title: "Fig. 6 — a_n of the simulation versus a_n implied by the joint fit".into(),
        caption: "One point per state: the measured normal-force anisotropy against the one implied by the joint fit (tensor method in the stress frame, filled; free-phase Fourier amplitude, open); dashed: identity.".into(),
        size: (820, 760),
        panels: vec![p],
    }
}

/// Figure 7: P(f̃_t) for several γ; inset ⟨|f_t|⟩/⟨f_n⟩ versus γ.
pub fn fig7_ft(a: &RunAnalysis) -> Figure {
    let st = &a.states;
    let mut main = panel(
        [0.0, 0.0, 1.0, 1.0],
        "",
        Axis::linear("f̃_t = |f_t|/⟨|f_t|⟩").range(0.0, a.options.f_max),
        Axis::log("P(f̃_t)"),
    );
    main.legend = Legend::UpperRight;
    for (n, k) in selected_list(a).into_iter().enumerate() {
        let s = &st[k];
        let pts: Vec<[f64; 2]> = s
            .p_ft
            .centers
            .iter()
            .zip(&s.p_ft.density)
            .filter(|(_, d)| d.is_finite() && **d > 0.0)
            .map(|(&f, &d)| [f, d])
            .collect();
        main.series.push(Series::new(
            gamma_label(s.gamma),
            Style::Line,
            C[n % C.len()],
            pts,
        ));
    }
    let mut inset = panel(
        [0.12, 0.44, 0.55, 0.86],
        "",
        Axis::linear("γ"),
        Axis::linear("⟨|f_t|⟩/⟨f_n⟩"),
    );
    inset.legend = Legend::None;
    let r: Vec<[f64; 2]> = st
        .iter()
        .filter(|s| s.ft_over_fn.is_finite())
        .map(|s| [s.gamma, s.ft_over_fn])
        .collect();
    inset.series = vec![
        Series::new("", Style::Line, BLACK, r.clone()),
        Series::new("⟨|f_t|⟩/⟨f_n⟩", Style::Markers { filled: true }, BLACK, r),
    ];
    Figure {
        name: "fig7_ft".into(),
        title: "Fig. 7 — distribution of tangential forces".into(),
        caption: "P(f̃_t), f̃_t = |f_t|/⟨|f_t|⟩, at the selected states (log-linear); inset: ⟨|f_t|⟩/⟨f_n⟩ versus γ.".into(),
        size: (1000, 720),
        panels: vec![main, inset],
    }
}

/// Clips the segment from `a` (inside) towards `b` to the rectangle
/// `[x0, x1] × [y0, y1]` (Liang–Barsky).
fn clip(a: [f64; 2], b: [f64; 2], r: [f64; 4]) -> Option<[[f64; 2]; 2]> {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (p, q) in [
        (-dx, a[0] - r[0]),
        (dx, r[1] - a[0]),
        (-dy, a[1] - r[2]),
        (dy, r[3] - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 < t1).then(|| {
        [
            [a[0] + t0 * dx, a[1] + t0 * dy],
            [a[0] + t1 * dx, a[1] + t1 * dy],
        ]
    })
}

/// The force network of one state: disks and contact bonds whose width
/// scales with f_n. Each contact is drawn as two halves, one from each
/// disk's centre along the minimum-image branch vector, so bonds across
/// the periodic boundary appear on both sides of the cell.
pub fn force_network(snap: &Snapshot) -> Result<Figure> {
    let sys = snap.system()?;
    let contacts = sys.contacts();
    // The rebuilt system's disks and cell, which the contacts index.
    let cell = sys.cell();
    let particles = sys.particles();
    let h = cell.matrix();
    let hinv = cell.inverse();
    let wrapped: Vec<[f64; 2]> = particles
        .positions()
        .iter()
        .map(|&r| {
            let s = hinv * r;
            let s = glam::DVec2::new(s.x - s.x.floor(), s.y - s.y.floor());
            let w = h * s;
            [w.x, w.y]
        })
        .collect();
    let radii = particles.radii();
    let simple = snap.config.shear.protocol.rotating_frame();
    let (lx, ly) = (cell.lx(), cell.ly());
    let xmax = lx + cell.tilt().max(0.0);
    let xmin = cell.tilt().min(0.0);
    let mean_r = radii.iter().sum::<f64>() / radii.len().max(1) as f64;
    // A window of at most WINDOW mean radii from the cell's lower left
    // corner, so that single bonds stay visible in large packings.
    let side = |lo: f64, hi: f64| hi.min(lo + NETWORK_WINDOW * mean_r);
    let rect = [xmin, side(xmin, xmax), 0.0, side(0.0, ly)];
    let whole = rect[1] >= xmax && rect[3] >= ly;
    let mean_f = contacts.iter().map(|c| c.fn_).sum::<f64>() / contacts.len().max(1) as f64;
    let w0 = 0.2 * mean_r;
    let mut bonds = Vec::with_capacity(4 * contacts.len());
    let mut widths = Vec::with_capacity(2 * contacts.len());
    for c in &contacts {
        let w = if mean_f > 0.0 {
            (w0 * c.fn_ / mean_f).clamp(0.0, mean_r)
        } else {
            w0
        };
        let (bx, by) = (0.5 * c.branch.x, 0.5 * c.branch.y);
        let ri = wrapped[c.i as usize];
        let rj = wrapped[c.j as usize];
        for (start, end) in [
            (ri, [ri[0] - bx, ri[1] - by]),
            (rj, [rj[0] + bx, rj[1] + by]),
        ] {
            if let Some([p, q]) = clip(start, end, rect) {
                bonds.push(p);
                bonds.push(q);
                widths.push(w);
            }
        }
    }
    let (shown, shown_r): (Vec<[f64; 2]>, Vec<f64>) = wrapped
        .iter()
        .zip(radii)
        .filter(|(q, _)| q[0] >= rect[0] && q[0] <= rect[1] && q[1] >= rect[2] && q[1] <= rect[3])
        .map(|(q, r)| (*q, *r))
        .unzip();
    let region = if whole {
        "whole cell".to_string()
    } else {
        format!(
            "window {:.0} × {:.0} r̄ of the {:.0} × {:.0} r̄ cell",
            rect[1] - rect[0],
            rect[3] - rect[2],
            xmax - xmin,
            ly
        )
    };
    let p = Panel {
        area: [0.0, 0.0, 1.0, 1.0],
        title: format!(
            "{} disks, {} contacts ({region}); bond width ∝ f_n, {:.1} r̄ at ⟨f_n⟩",
            radii.len(),
            contacts.len(),
            w0 / mean_r
        ),
        kind: PanelKind::Network,
        x: Axis::linear("x [r̄]").range(rect[0], rect[1]),
        y: Axis::linear(if simple {
            "y [r̄]"
        } else {
            "y [r̄] (compression axis)"
        })
        .range(rect[2], rect[3]),
        series: vec![
            Series::new("disks", Style::Disks, [150, 150, 150], shown).with_sizes(shown_r),
            Series::new("contacts", Style::Bonds, [170, 20, 20], bonds).with_sizes(widths),
        ],
        legend: Legend::None,
    };
    let width = 1100u32;
    let height =
        ((width as f64 - 100.0) * (rect[3] - rect[2]) / (rect[1] - rect[0]) + 150.0) as u32;
    Ok(Figure {
        name: "force_network".into(),
        title: format!("Force network at {}", gamma_label(snap.gamma)),
        caption: format!(
            "Disks (grey) and contacts (red bars from each centre towards the contact, width ∝ f_n) of the state at {}, {region}; {}.",
            gamma_label(snap.gamma),
            if simple {
                "simple shear along x (the cell's tilt is γ L_y modulo its Lees–Edwards flips)"
            } else {
                "compression along y"
            }
        ),
        size: (width, height.min(2400)),
        panels: vec![p],
    })
}
