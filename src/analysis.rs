//! The analysis pipeline: every stored state → the paper's statistics, and
//! the fits across states.
//!
//! Orientations are measured from the compression direction for everything
//! that is binned or fitted, so bin 0 is centred on it and phases near 0
//! mean "along the compression". Under pure shear that is the compression
//! axis of the cell (y, the axis that shortens: α′ = α − π/2 folded into
//! [0, π)); under simple shear, whose principal axes rotate with the
//! strain, it is each state's own major principal stress axis θ_σ
//! (α′ = α − θ_σ), so that the statistics mean the same in the rotating
//! frame ([`crate::ShearProtocol::rotating_frame`]). Fourier anisotropies
//! keep free phases on the raw α; tensor anisotropies are signed in the
//! principal frame of each state's stress tensor (docs/physics.md §5.2).

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;

use forcestat::anisotropy::{
    FourierAnisotropies, StressRatioCheck, TensorAnisotropies, fourier_anisotropies,
    stress_ratio_check, tensor_anisotropies,
};
use forcestat::bessel::{BesselCurves, BesselForm};
use forcestat::fit_bin::{AngularBinFit, AngularFitOptions, fit_angular_bins_slices};
use forcestat::fit_joint::{JointFit, JointFitOptions, fit_joint_slices};
use forcestat::fourier_fit::{BinParameter, HarmonicFit, fit_bin_parameter};
use forcestat::histogram::{
    AngleHistogram, AngularBinning, Binning, Histogram, JointHistogram, angle_histogram, histogram,
    joint_histogram,
};
use forcestat::sample::ContactSet;
use forcestat::tanh_fit::{TanhFit, fit_tanh};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::jamming::is_jammed_state;
use dem_core::observables::Stress;
use dem_relax::StopReason;

use crate::store::{RunDir, ShearRecord, Snapshot};
use crate::{Error, Result, ShearProtocol};

/// Options of the per-state analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnalysisOptions {
    /// Angular bins on [0, π). Default 12 (15°, as in the paper).
    pub angular_bins: usize,
    /// Linear force bins of P(f_n) and P(f̃_t) on [0, `f_max`). Default 40.
    pub force_bins: usize,
    /// Upper edge of the force histograms (in units of the mean). Default 5.
    pub f_max: f64,
    /// Force bins of the conditional P(f_n|α). Default 25.
    pub conditional_bins: usize,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        AnalysisOptions {
            angular_bins: 12,
            force_bins: 40,
            f_max: 5.0,
            conditional_bins: 25,
        }
    }
}

/// Everything measured on one stored state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateAnalysis {
    /// State number.
    pub step: usize,
    /// Strain γ.
    pub gamma: f64,
    /// Number of contacts.
    pub contacts: usize,
    /// Pressure p.
    pub pressure: f64,
    /// Shear stress τ.
    pub shear_stress: f64,
    /// τ/p.
    pub stress_ratio: f64,
    /// Angle of the major principal stress from the strain's compression
    /// axis ([`crate::ShearProtocol::compression_axis_deg`]: y under pure
    /// shear, −45° from x under simple shear), degrees in (−90, 90].
    pub axis_rotation_deg: f64,
    /// Coordination number Z.
    pub z: f64,
    /// Coordination without rattlers.
    pub z_without_rattlers: f64,
    /// Mean overlap ⟨δ⟩.
    pub mean_overlap: f64,
    /// Fraction of sliding contacts.
    pub sliding_fraction: f64,
    /// ⟨|f_t|⟩/⟨f_n⟩.
    pub ft_over_fn: f64,
    /// Fourier anisotropies (free phases, raw α).
    pub fourier: FourierAnisotropies,
    /// Signed tensor anisotropies a, a_n, a_t in the principal frame.
    pub tensor: TensorAnisotropies,
    /// τ/p against (a + a_n + a_t)/2.
    pub check: StressRatioCheck,
    /// P(f_n), f_n = F_n/⟨F_n⟩.
    pub p_fn: Histogram,
    /// P(f̃_t), f̃_t = |f_t|/⟨|f_t|⟩.
    pub p_ft: Histogram,
    /// P(α′).
    pub p_alpha: AngleHistogram,
    /// Joint and conditional P(f_n, α′).
    pub conditional: JointHistogram,
    /// Per-bin fits of P(f_n|α′).
    pub bin_fits: Vec<AngularBinFit>,
    /// Fourier fit b(α′) = b₀[1 + a_b cos 2(α′ − θ_b)] of the per-bin b.
    pub b_fourier: Option<HarmonicFit>,
    /// Joint fit of P(f_n, α′).
    pub joint: Option<JointFit>,
    /// P(f_n) from integrating the joint fit over α, at `p_fn`'s centres.
    pub integrated: Vec<f64>,
    /// The Bessel form (δ = 2) of the joint fit's parameters, at `p_fn`'s centres.
    pub bessel: Option<BesselCurves>,
    /// Fits that failed, with the reason.
    pub failures: Vec<String>,
    /// Whether the state is jammed ([`crate::jamming::is_jammed`] against
    /// the first state's pressure); set by [`analyse_run`], true for a state
    /// analysed alone.
    pub jammed: bool,
    /// The convergence criterion the state's relaxation met (a simulated
    /// state; `None` for contact data from elsewhere). A state that met
    /// only the absolute force floor ([`StopReason::ForceFloor`]) is
    /// counted as unjammed and never fitted.
    pub criterion: Option<StopReason>,
}

/// The tanh fits across the states of one strain range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CrossStateFits {
    /// The largest γ of the states fitted.
    pub gamma_max: f64,
    /// τ/p(γ) = m tanh(γ/γ₀).
    pub stress_ratio: Option<TanhFit>,
    /// a_b(γ) = m tanh(nγ) from the joint fits.
    pub ab: Option<TanhFit>,
    /// a_b(γ) = m tanh(nγ) from the Fourier fits of the per-bin b.
    pub ab_bins: Option<TanhFit>,
}

/// Why each fit of a [`CrossStateFits`] that is `None` failed.
pub type FitFailures = Vec<String>;

impl CrossStateFits {
    /// Fits the jammed states before the first unjammed one, with
    /// γ ≤ `gamma_max` (a fit that fails or whose parameters the data do
    /// not determine, [`TanhFit::is_determined`], is `None`).
    pub fn of(states: &[StateAnalysis], gamma_max: f64) -> CrossStateFits {
        Self::with_failures(states, gamma_max).0
    }

    /// [`CrossStateFits::of`] and the reason of every fit that is `None`.
    pub fn with_failures(
        states: &[StateAnalysis],
        gamma_max: f64,
    ) -> (CrossStateFits, FitFailures) {
        let used: Vec<&StateAnalysis> = states
            .iter()
            .take_while(|s| s.jammed)
            .filter(|s| s.gamma <= gamma_max * (1.0 + 1e-9))
            .collect();
        let mut failures = FitFailures::new();
        let mut fit = |what: &str, pts: Vec<(f64, f64)>| {
            let (x, y): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
            let verdict = fit_tanh(&x, &y, None)
                .map_err(|e| e.to_string())
                .and_then(|f| f.determined().map(|_| f));
            verdict
                .map_err(|reason| failures.push(format!("{what} tanh fit: {reason}")))
                .ok()
        };
        let stress_ratio = fit(
            "τ/p",
            used.iter().map(|s| (s.gamma, s.stress_ratio)).collect(),
        );
        let ab = fit(
            "a_b",
            used.iter()
                .filter_map(|s| s.joint.as_ref().map(|j| (s.gamma, j.params.a_b)))
                .collect(),
        );
        let ab_bins = fit(
            "a_b (per-bin b)",
            used.iter()
                .filter_map(|s| s.b_fourier.map(|b| (s.gamma, b.harmonic.amplitude)))
                .collect(),
        );
        let fits = CrossStateFits {
            gamma_max,
            stress_ratio,
            ab,
            ab_bins,
        };
        (fits, failures)
    }
}

/// The fits across states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunAnalysis {
    /// Per-state results, by state number.
    pub states: Vec<StateAnalysis>,
    /// γ of the first unjammed state, if any: no state from it on enters a
    /// fit across states.
    pub unjammed_at: Option<f64>,
    /// Why each fit across states that is `None` failed.
    pub fit_failures: FitFailures,
    /// τ/p(γ) = m tanh(γ/γ₀) over every jammed state
    /// ([`CrossStateFits::of`]).
    pub stress_ratio_fit: Option<TanhFit>,
    /// a_b(γ) = m tanh(nγ) from the joint fits.
    pub ab_fit: Option<TanhFit>,
    /// a_b(γ) = m tanh(nγ) from the Fourier fits of the per-bin b.
    pub ab_bins_fit: Option<TanhFit>,
    /// The options used.
    pub options: AnalysisOptions,
    /// Number of disks.
    pub disks: usize,
    /// The shear protocol of the run (pure shear for contact data from
    /// elsewhere); left out of the JSON while pure shear.
    #[serde(default, skip_serializing_if = "ShearProtocol::is_pure_shear")]
    pub protocol: ShearProtocol,
    /// States left out because they cannot be analysed (an unjammed state
    /// with too few contacts, and every state after it), with the reason.
    pub not_analysed: Vec<String>,
}

/// Folds an angle into [0, π).
fn fold(a: f64) -> f64 {
    forcestat::sample::fold_angle(a)
}

/// The contacts of one state and what is known about it besides them: the
/// input of [`analyse_contacts`].
#[derive(Debug, Clone)]
pub struct StateContacts {
    /// State number.
    pub step: usize,
    /// Strain γ.
    pub gamma: f64,
    /// The contacts, with branch vectors (they give the stress).
    pub set: ContactSet,
    /// The stress tensor σ = (1/A) Σ_c F ⊗ l.
    pub stress: Stress,
    /// Coordination Z and Z without rattlers (NaN when the disks are unknown).
    pub z: [f64; 2],
    /// Mean overlap ⟨δ⟩ (NaN when unknown).
    pub mean_overlap: f64,
    /// Fraction of sliding contacts (NaN when unknown).
    pub sliding_fraction: f64,
    /// The shear protocol that made the state: it sets the direction
    /// orientations are measured from (pure shear for contact data from
    /// elsewhere: the y axis).
    pub protocol: ShearProtocol,
}

impl StateContacts {
    /// The direction α′ = 0 of the binned and fitted orientations, radians
    /// from x: the compression axis y (π/2) under pure shear, the state's
    /// major principal stress axis under simple shear.
    pub fn orientation_origin(&self) -> f64 {
        if self.protocol.rotating_frame() {
            self.stress.major_axis
        } else {
            FRAC_PI_2
        }
    }

    /// The contacts of a stored state, from its rebuilt system.
    pub fn of_snapshot(snap: &Snapshot) -> Result<StateContacts> {
        let sys = snap.system()?;
        let contacts = sys.contacts();
        let summary = sys.summary();
        Ok(StateContacts {
            step: snap.stage.step(),
            gamma: snap.gamma,
            set: crate::contact_set(&contacts)?,
            stress: summary.stress,
            z: [
                summary.coordination.z,
                summary.coordination.z_without_rattlers,
            ],
            mean_overlap: summary.mean_overlap,
            sliding_fraction: summary.sliding_fraction,
            protocol: snap.config.shear.protocol,
        })
    }
}

/// The contacts of a state as a [`forcestat::sample::ContactSet`] (f_n, f_t, α and
/// the branch vectors), the bridge from dem-core to the statistics.
///
/// ```
/// use softshear::dem_box::Cell;
/// use softshear::dem_core::{ContactParams, Particles, System, Vector};
/// let p = Particles::new(vec![Vector::new(5.0, 5.0), Vector::new(6.9, 5.0)], vec![1.0, 1.0]).unwrap();
/// let sys = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
/// let set = softshear::contact_set(&sys.contacts()).unwrap();
/// assert_eq!(set.len(), 1);
/// assert!((set.f_n()[0] - 0.1).abs() < 1e-12); // k_n δ with δ = 0.1
/// ```
pub fn contact_set(records: &[dem_core::observables::ContactRecord]) -> Result<ContactSet> {
    let f_n: Vec<f64> = records.iter().map(|c| c.fn_).collect();
    let f_t: Vec<f64> = records.iter().map(|c| c.ft).collect();
    let alpha: Vec<f64> = records.iter().map(|c| c.alpha).collect();
    let branch: Vec<[f64; 2]> = records.iter().map(|c| [c.branch.x, c.branch.y]).collect();
    Ok(ContactSet::from_slices(&f_n, &f_t, &alpha)?.with_branch_vectors(&branch)?)
}

/// Analyses one snapshot.
pub fn analyse_state(snap: &Snapshot, opt: &AnalysisOptions) -> Result<StateAnalysis> {
    let mut state = analyse_contacts(&StateContacts::of_snapshot(snap)?, opt)?;
    state.criterion = snap.relax.map(|r| r.reason);
    Ok(state)
}

/// Analyses the contacts of one state (simulated, or anyone's: see
/// `softshear analyse`).
pub fn analyse_contacts(input: &StateContacts, opt: &AnalysisOptions) -> Result<StateAnalysis> {
    let set = &input.set;
    let alpha = set.alpha();
    let stress = input.stress.tensor;
    let fourier = fourier_anisotropies(set)?;
    let tensor = tensor_anisotropies(set, stress)?;
    let check = stress_ratio_check(&tensor, stress)?;
    let fnorm = set.normalised_f_n()?;
    let ftnorm = set
        .normalised_abs_f_t()
        .unwrap_or_else(|_| vec![0.0; set.len()]);
    let lin = |bins| Binning::Linear {
        min: 0.0,
        max: opt.f_max,
        bins,
    };
    let p_fn = histogram(&fnorm, &lin(opt.force_bins))?;
    let p_ft = histogram(&ftnorm, &lin(opt.force_bins))?;
    // Orientations from the compression direction, bins centred on it.
    let origin = input.orientation_origin();
    let rel: Vec<f64> = alpha.iter().map(|a| fold(a - origin)).collect();
    let angular = AngularBinning {
        bins: opt.angular_bins,
        offset: fold(-PI / (2.0 * opt.angular_bins as f64)),
    };
    let p_alpha = angle_histogram(&rel, &angular)?;
    let conditional = joint_histogram(&fnorm, &rel, &lin(opt.conditional_bins), &angular)?;
    let mut failures = Vec::new();
    let bin_fits = fit_angular_bins_slices(
        &fnorm,
        &rel,
        &AngularFitOptions {
            binning: angular,
            ..Default::default()
        },
    )?;
    for b in &bin_fits {
        if let Some(f) = &b.failure {
            failures.push(format!("bin {}: {f}", b.bin));
        }
    }
    let b_fourier = match fit_bin_parameter(&bin_fits, BinParameter::B) {
        Ok(f) => Some(f),
        Err(e) => {
            failures.push(format!("b(α) Fourier fit: {e}"));
            None
        }
    };
    let joint = match fit_joint_slices(
        &fnorm,
        &rel,
        &JointFitOptions {
            alpha_binning: angular,
            ..Default::default()
        },
    ) {
        Ok(j) => Some(j),
        Err(e) => {
            failures.push(format!("joint fit: {e}"));
            None
        }
    };
    let (integrated, bessel) = match &joint {
        Some(j) => {
            let integrated = p_fn
                .centers
                .iter()
                .map(|&f| j.params.marginal_f(f, j.norm))
                .collect();
            let bessel = BesselForm::from_joint(&j.params).curves(&p_fn.centers).ok();
            (integrated, bessel)
        }
        None => (Vec::new(), None),
    };
    let theta = input.stress.major_axis.to_degrees();
    let mut rot = theta - input.protocol.compression_axis_deg();
    while rot <= -90.0 {
        rot += 180.0;
    }
    while rot > 90.0 {
        rot -= 180.0;
    }
    Ok(StateAnalysis {
        step: input.step,
        gamma: input.gamma,
        contacts: set.len(),
        pressure: input.stress.pressure,
        shear_stress: input.stress.shear,
        stress_ratio: if input.stress.pressure > 0.0 {
            input.stress.ratio()
        } else {
            0.0
        },
        axis_rotation_deg: rot,
        z: input.z[0],
        z_without_rattlers: input.z[1],
        mean_overlap: input.mean_overlap,
        sliding_fraction: input.sliding_fraction,
        ft_over_fn: set.mean_abs_f_t() / set.mean_f_n(),
        fourier,
        tensor,
        check,
        p_fn,
        p_ft,
        p_alpha,
        conditional,
        bin_fits,
        b_fourier,
        joint,
        integrated,
        bessel,
        failures,
        jammed: true,
        criterion: None,
    })
}

/// Analyses every stored state of a run directory and fits across states.
/// It takes no lock: a caller that writes the results beside the states
/// holds the run's lock ([`RunDir::lock`]) from the analysis to its last
/// file, as `softshear run` (also with `--analyse-only`) and sweep tasks
/// do, so that no run goes on meanwhile.
pub fn analyse_run(dir: impl AsRef<Path>, opt: &AnalysisOptions) -> Result<RunAnalysis> {
    let store = RunDir::new(dir.as_ref());
    let steps = store.checked_series()?;
    // The last state's shear log covers the series, and it knows the
    // number of disks: both kept from its load.
    let last = steps.len() - 1;
    type Kept = (Vec<ShearRecord>, usize, ShearProtocol);
    type Loaded = (Result<StateAnalysis>, Option<Kept>);
    let mut loaded: Vec<Loaded> = steps
        .par_iter()
        .map(|&k| match store.load_state(k) {
            Ok(snap) => (
                analyse_state(&snap, opt),
                (k == last).then(|| {
                    let protocol = snap.config.shear.protocol;
                    (snap.shear_log.clone(), snap.particles.len(), protocol)
                }),
            ),
            Err(e) => (Err(e), None),
        })
        .collect();
    let (log, disks, protocol) = match loaded[last].1.take() {
        Some(kept) => kept,
        None => {
            let (result, _) = loaded.swap_remove(last);
            return Err(result.err().unwrap_or_else(|| Error::Store {
                path: store.state_path(last),
                message: "the last state's log was not kept".into(),
            }));
        }
    };
    let results = loaded.into_iter().map(|(r, _)| r);
    // An unjammed state may have too few contacts for any statistics; it
    // ends the analysed series (no state after it could enter a fit).
    let mut states = Vec::with_capacity(results.len());
    let mut not_analysed = Vec::new();
    for (k, result) in results.into_iter().enumerate() {
        match result {
            Ok(s) if not_analysed.is_empty() => states.push(s),
            Ok(_) => not_analysed.push(format!(
                "state {k} (γ = {:.4e}): comes after an unjammed state that cannot be analysed",
                log[k].gamma
            )),
            Err(Error::Stat(e)) if !log[k].jammed => not_analysed.push(format!(
                "state {k} (γ = {:.4e}): unjammed ({} contacts per disk), cannot be analysed: {e}",
                log[k].gamma, log[k].z
            )),
            Err(e) => return Err(e),
        }
    }
    if states.is_empty() {
        return Err(Error::Store {
            path: store.state_path(0),
            message: format!("no state can be analysed: {}", not_analysed.join("; ")),
        });
    }
    let mut a = analyse_series(states, disks, opt);
    a.protocol = protocol;
    if !not_analysed.is_empty() {
        let first = a.states.len();
        a.unjammed_at = a.unjammed_at.or(Some(log[first].gamma));
    }
    a.not_analysed = not_analysed;
    Ok(a)
}

/// The fits across analysed states (in strain order; the first is the
/// reference of the jamming criterion): classifies every state jammed or
/// not and fits the jammed ones ([`CrossStateFits`]). `disks` is 0 when
/// unknown.
pub fn analyse_series(
    mut states: Vec<StateAnalysis>,
    disks: usize,
    opt: &AnalysisOptions,
) -> RunAnalysis {
    let p0 = states.first().map_or(f64::NAN, |s| s.pressure);
    for s in &mut states {
        s.jammed = is_jammed_state(s.pressure, p0, s.z_without_rattlers, s.criterion);
    }
    let unjammed_at = states.iter().find(|s| !s.jammed).map(|s| s.gamma);
    let (all, fit_failures) = CrossStateFits::with_failures(&states, f64::INFINITY);
    RunAnalysis {
        states,
        unjammed_at,
        fit_failures,
        stress_ratio_fit: all.stress_ratio,
        ab_fit: all.ab,
        ab_bins_fit: all.ab_bins,
        options: *opt,
        disks,
        protocol: ShearProtocol::PureShear,
        not_analysed: Vec::new(),
    }
}

impl RunAnalysis {
    /// Index of the state whose γ is closest to `gamma`.
    pub fn nearest(&self, gamma: f64) -> usize {
        let mut best = 0;
        for (k, s) in self.states.iter().enumerate() {
            if (s.gamma - gamma).abs() < (self.states[best].gamma - gamma).abs() {
                best = k;
            }
        }
        best
    }

    /// The states the figures single out: γ = 0, the middle of the rise
    /// (γ₀ of the τ/p fit, or 0.005), saturation (2γ₀ … 3γ₀, at least
    /// 0.01), and the largest γ.
    pub fn selected(&self) -> SelectedStates {
        let g0 = self
            .stress_ratio_fit
            .as_ref()
            .map(|f| f.gamma0)
            .filter(|g| g.is_finite() && *g > 0.0)
            .unwrap_or(0.005);
        SelectedStates {
            zero: self.nearest(0.0),
            mid: self.nearest(g0),
            saturated: self.nearest((3.0 * g0).max(0.01)),
            largest: self.states.len() - 1,
        }
    }
}

/// Indices (into [`RunAnalysis::states`]) of the states figures single out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SelectedStates {
    /// γ = 0.
    pub zero: usize,
    /// The middle of the τ/p rise.
    pub mid: usize,
    /// Saturation.
    pub saturated: usize,
    /// The largest γ.
    pub largest: usize,
}
