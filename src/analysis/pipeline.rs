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
use forcestat::fit_joint::{
    JointEstimator, JointFit, JointFitOptions, JointSample, StepScatter, fit_joint_sample,
    fit_joint_series,
};
use forcestat::fourier_fit::{BinParameter, HarmonicFit, fit_bin_parameter};
use forcestat::histogram::{
    AngleHistogram, AngularBinning, Binning, Histogram, JointHistogram, angle_histogram, histogram,
    joint_histogram,
};
use forcestat::sample::ContactSet;
use forcestat::tanh_fit::{TanhFit, fit_tanh};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::simulation::jamming::is_jammed_state;
use dem_core::observables::Stress;
use dem_relax::StopReason;

use crate::error::{Error, Result};
use crate::simulation::shear::ShearProtocol;
use crate::store::{RunDir, ShearRecord, Snapshot};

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
    /// The estimator of the joint fit, hence of a_b(γ)
    /// (docs/ab-estimators.md); the free MLE is kept beside any other in
    /// [`StateAnalysis::joint_mle`]. Default
    /// [`JointEstimator::BinnedLeastSquares`], whose a_b(γ) is smooth with
    /// errors that a seed ensemble confirms.
    #[serde(default = "default_ab_estimator")]
    pub ab_estimator: JointEstimator,
    /// `B`: the cluster-robust errors of the joint fits count the contacts
    /// of each of `B × B` spatial blocks of the cell as one cluster
    /// (0: every contact its own). Default 8 (64 blocks; at 10 000 disks
    /// about 12 diameters across, longer than the force chains' correlation).
    #[serde(default = "default_error_blocks")]
    pub error_blocks: usize,
}

fn default_error_blocks() -> usize {
    8
}

fn default_ab_estimator() -> JointEstimator {
    JointEstimator::BinnedLeastSquares
}

impl AnalysisOptions {
    /// The angular bins on [0, π), centred on α′ = 0.
    pub fn angular_binning(&self) -> AngularBinning {
        AngularBinning {
            bins: self.angular_bins,
            offset: fold(-PI / (2.0 * self.angular_bins as f64)),
        }
    }

    /// The options of the joint fits (the α-marginal χ² on the angular bins).
    pub fn joint_fit_options(&self) -> JointFitOptions {
        JointFitOptions {
            alpha_binning: self.angular_binning(),
            ..Default::default()
        }
    }
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        AnalysisOptions {
            angular_bins: 12,
            force_bins: 40,
            f_max: 5.0,
            conditional_bins: 25,
            ab_estimator: default_ab_estimator(),
            error_blocks: default_error_blocks(),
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
    /// Joint fit of P(f_n, α′) by [`AnalysisOptions::ab_estimator`] (its
    /// [`JointFit::estimator`] says which: a state after the first unjammed
    /// one keeps its free MLE).
    pub joint: Option<JointFit>,
    /// The free MLE of the same contacts when `joint` is another estimator's
    /// fit; `None` when `joint` is the MLE.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_mle: Option<JointFit>,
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
    /// a_b(γ) = m tanh(nγ) from the free MLE when the joint fits are
    /// another estimator's ([`StateAnalysis::joint_mle`]).
    #[serde(default)]
    pub ab_mle: Option<TanhFit>,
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
        let mle: Vec<(f64, f64)> = used
            .iter()
            .filter_map(|s| s.joint_mle.as_ref().map(|j| (s.gamma, j.params.a_b)))
            .collect();
        let ab_mle = if mle.is_empty() {
            None
        } else {
            fit("a_b (free MLE)", mle)
        };
        let fits = CrossStateFits {
            gamma_max,
            stress_ratio,
            ab,
            ab_bins,
            ab_mle,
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
    /// a_b(γ) = m tanh(nγ) from the free MLE when the estimator is another
    /// ([`StateAnalysis::joint_mle`]).
    #[serde(default)]
    pub ab_mle_fit: Option<TanhFit>,
    /// The joint fits' estimator ([`AnalysisOptions::ab_estimator`]).
    #[serde(default)]
    pub estimator: JointEstimator,
    /// The step scatter ratio of a_b over the jammed states with
    /// γ ≥ [`STEP_SCATTER_GAMMA`]: `r = rms(a_b(k+1) − a_b(k))/(√2 rms σ(a_b))`,
    /// 1 for independent estimates with honest errors, below 1 for honest
    /// errors of states that share most contacts, far above 1 for an
    /// estimator that jumps by more than its errors admit.
    #[serde(default)]
    pub a_b_step_scatter: Option<StepScatter>,
    /// The same for the free MLE when the estimator is another.
    #[serde(default)]
    pub a_b_step_scatter_mle: Option<StepScatter>,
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
    /// Where every contact lies, as fractional coordinates `s ∈ [0, 1)²` of
    /// its branch vector's midpoint in the cell (they label the spatial
    /// blocks of the cluster-robust errors, [`AnalysisOptions::error_blocks`]);
    /// `None` when the positions are unknown.
    pub fractional_positions: Option<Vec<[f64; 2]>>,
}

/// The input of the joint fits of one state: `f_n/⟨f_n⟩`, the orientations
/// α′ from [`StateContacts::orientation_origin`], and every contact's
/// spatial block.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInput {
    /// Normalised normal forces.
    pub f: Vec<f64>,
    /// Orientations α′ in [0, π).
    pub alpha: Vec<f64>,
    /// Block `bx + B·by` of a `B × B` grid in the cell's fractional
    /// coordinates; `None` when positions are unknown or `B = 0`.
    pub clusters: Option<Vec<u32>>,
}

impl JointInput {
    /// As a [`JointSample`] for forcestat's joint fits.
    pub fn sample(&self) -> JointSample<'_> {
        JointSample {
            f: &self.f,
            alpha: &self.alpha,
            clusters: self.clusters.as_deref(),
        }
    }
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

    /// The joint fits' input, with `blocks × blocks` spatial clusters.
    pub fn joint_input(&self, blocks: usize) -> Result<JointInput> {
        let origin = self.orientation_origin();
        let clusters = self
            .fractional_positions
            .as_ref()
            .filter(|_| blocks > 0)
            .map(|pos| {
                let b = blocks as f64;
                let cell = |s: f64| ((s * b) as usize).min(blocks - 1) as u32;
                pos.iter()
                    .map(|s| cell(s[0]) + blocks as u32 * cell(s[1]))
                    .collect()
            });
        Ok(JointInput {
            f: self.set.normalised_f_n()?,
            alpha: self.set.alpha().iter().map(|a| fold(a - origin)).collect(),
            clusters,
        })
    }

    /// The contacts of a stored state, from its rebuilt system.
    pub fn of_snapshot(snap: &Snapshot) -> Result<StateContacts> {
        let sys = snap.system()?;
        let contacts = sys.contacts();
        let summary = sys.summary();
        let positions = sys.particles().positions();
        let cell = sys.cell();
        let fractional_positions = contacts
            .iter()
            .map(|c| {
                let mid = positions[c.i as usize] - 0.5 * c.branch;
                let s = cell.to_fractional(mid);
                [s.x - s.x.floor(), s.y - s.y.floor()]
            })
            .collect();
        Ok(StateContacts {
            step: snap.stage.step(),
            gamma: snap.gamma,
            set: crate::analysis::pipeline::contact_set(&contacts)?,
            stress: summary.stress,
            z: [
                summary.coordination.z,
                summary.coordination.z_without_rattlers,
            ],
            mean_overlap: summary.mean_overlap,
            sliding_fraction: summary.sliding_fraction,
            protocol: snap.config.shear.protocol,
            fractional_positions: Some(fractional_positions),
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
    Ok(ContactSet::from_records(records)?)
}

/// Analyses one snapshot (a series estimator, [`JointEstimator::SharedShape`],
/// fits it as a series of one: the free MLE).
pub fn analyse_state(snap: &Snapshot, opt: &AnalysisOptions) -> Result<StateAnalysis> {
    Ok(analyse_snapshot(snap, opt)?.0)
}

/// [`analyse_state`] and the state's joint-fit input.
fn analyse_snapshot(snap: &Snapshot, opt: &AnalysisOptions) -> Result<(StateAnalysis, JointInput)> {
    let (mut state, input) =
        analyse_contacts_keeping_input(&StateContacts::of_snapshot(snap)?, opt)?;
    state.criterion = snap.relax.map(|r| r.reason);
    Ok((state, input))
}

/// Analyses the contacts of one state (simulated, or anyone's: see
/// `softshear analyse`); a series estimator fits a series of one.
pub fn analyse_contacts(input: &StateContacts, opt: &AnalysisOptions) -> Result<StateAnalysis> {
    Ok(analyse_contacts_keeping_input(input, opt)?.0)
}

/// [`analyse_contacts`] and the input of its joint fits, which
/// [`analyse_series`] needs for a series estimator.
pub fn analyse_contacts_keeping_input(
    input: &StateContacts,
    opt: &AnalysisOptions,
) -> Result<(StateAnalysis, JointInput)> {
    let set = &input.set;
    let stress = input.stress.tensor;
    let fourier = fourier_anisotropies(set)?;
    let tensor = tensor_anisotropies(set, stress)?;
    let check = stress_ratio_check(&tensor, stress)?;
    let joint_input = input.joint_input(opt.error_blocks)?;
    let fnorm = &joint_input.f;
    let ftnorm = set
        .normalised_abs_f_t()
        .unwrap_or_else(|_| vec![0.0; set.len()]);
    let lin = |bins| Binning::Linear {
        min: 0.0,
        max: opt.f_max,
        bins,
    };
    let p_fn = histogram(fnorm, &lin(opt.force_bins))?;
    let p_ft = histogram(&ftnorm, &lin(opt.force_bins))?;
    // Orientations from the compression direction, bins centred on it.
    let rel = &joint_input.alpha;
    let angular = opt.angular_binning();
    let p_alpha = angle_histogram(rel, &angular)?;
    let conditional = joint_histogram(fnorm, rel, &lin(opt.conditional_bins), &angular)?;
    let mut failures = Vec::new();
    let bin_fits = fit_angular_bins_slices(
        fnorm,
        rel,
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
    let mut joint_fit = |estimator: JointEstimator, initial: Option<&JointFit>| {
        let options = JointFitOptions {
            initial: initial.map(|f| f.params),
            ..opt.joint_fit_options()
        };
        fit_joint_sample(&joint_input.sample(), estimator, &options)
            .map_err(|e| failures.push(format!("joint fit ({estimator}): {e}")))
            .ok()
    };
    // A series estimator replaces the per-state MLE in analyse_series; the
    // binned one starts from it.
    let mle = joint_fit(JointEstimator::Mle, None);
    let (joint, joint_mle) = match opt.ab_estimator {
        JointEstimator::Mle | JointEstimator::SharedShape => (mle, None),
        e => (joint_fit(e, mle.as_ref()), mle),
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
    let state = StateAnalysis {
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
        joint_mle,
        integrated,
        bessel,
        failures,
        jammed: true,
        criterion: None,
    };
    Ok((state, joint_input))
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
    type Loaded = (Result<(StateAnalysis, JointInput)>, Option<Kept>);
    let mut loaded: Vec<Loaded> = steps
        .par_iter()
        .map(|&k| match store.load_state(k) {
            Ok(snap) => (
                analyse_snapshot(&snap, opt),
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
    let mut inputs = Vec::with_capacity(results.len());
    let mut not_analysed = Vec::new();
    for (k, result) in results.into_iter().enumerate() {
        match result {
            Ok((s, input)) if not_analysed.is_empty() => {
                states.push(s);
                inputs.push(input);
            }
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
    let mut a = analyse_series(states, &inputs, disks, opt);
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
/// not, fits a series estimator ([`JointEstimator::SharedShape`]) over the
/// jammed states before the first unjammed one from their joint-fit
/// `inputs` (in the states' order; without them every state keeps its
/// per-state fit), and fits the jammed states across strain
/// ([`CrossStateFits`]). `disks` is 0 when unknown.
pub fn analyse_series(
    mut states: Vec<StateAnalysis>,
    inputs: &[JointInput],
    disks: usize,
    opt: &AnalysisOptions,
) -> RunAnalysis {
    let p0 = states.first().map_or(f64::NAN, |s| s.pressure);
    for s in &mut states {
        s.jammed = is_jammed_state(s.pressure, p0, s.z_without_rattlers, s.criterion);
    }
    let unjammed_at = states.iter().find(|s| !s.jammed).map(|s| s.gamma);
    let mut series_failures = Vec::new();
    if opt.ab_estimator == JointEstimator::SharedShape
        && inputs.len() == states.len()
        && let Err(e) = fit_shared_shape(&mut states, inputs, opt)
    {
        series_failures.push(format!("joint fit ({}): {e}", opt.ab_estimator));
    }
    let (all, mut fit_failures) = CrossStateFits::with_failures(&states, f64::INFINITY);
    fit_failures.extend(series_failures);
    let scatter = |fit: &dyn Fn(&StateAnalysis) -> Option<&JointFit>| {
        let (v, e): (Vec<f64>, Vec<f64>) = states
            .iter()
            .take_while(|s| s.jammed)
            .filter(|s| s.gamma >= STEP_SCATTER_GAMMA - 1e-12)
            .filter_map(|s| fit(s).map(|j| (j.params.a_b, j.errors.a_b)))
            .unzip();
        StepScatter::of(&v, &e)
    };
    let a_b_step_scatter = scatter(&|s| s.joint.as_ref());
    let a_b_step_scatter_mle = scatter(&|s| s.joint_mle.as_ref());
    RunAnalysis {
        a_b_step_scatter,
        a_b_step_scatter_mle,
        ab_mle_fit: all.ab_mle,
        estimator: opt.ab_estimator,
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

/// The smallest γ of the states whose a_b enters the step scatter ratio
/// ([`RunAnalysis::a_b_step_scatter`]): the saturated regime.
pub const STEP_SCATTER_GAMMA: f64 = 0.01;

/// Replaces the per-state MLE of the jammed states before the first
/// unjammed one by their shared-shape fit, keeping the MLE in
/// [`StateAnalysis::joint_mle`].
fn fit_shared_shape(
    states: &mut [StateAnalysis],
    inputs: &[JointInput],
    opt: &AnalysisOptions,
) -> Result<()> {
    let jammed = states.iter().take_while(|s| s.jammed).count();
    let samples: Vec<JointSample<'_>> = inputs[..jammed].iter().map(JointInput::sample).collect();
    let fits = fit_joint_series(
        &samples,
        JointEstimator::SharedShape,
        &opt.joint_fit_options(),
    )?;
    for (s, fit) in states.iter_mut().zip(fits) {
        s.joint_mle = s.joint.replace(fit);
    }
    Ok(())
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
