//! `softshear run` (and `examples/pure_shear.rs`): one run of the protocol,
//! configured by an optional file and flags that override it.

use std::path::{Path, PathBuf};

use clap::parser::ValueSource;
use clap::{ArgMatches, Args, ValueEnum};

use super::progress::Bars;
use dem_relax::{DampedParams, FireInertia, FireParams};
use softshear::predictor::Predictor;
use softshear::{FieldEdit, ShearProtocol};
use softshear::{OnUnjam, RelaxerChoice, RunConfig, SpringLoading};

/// Which relaxer brings every step to force balance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RelaxerKind {
    /// FIRE 2.0 over translations and rotations.
    Fire,
    /// Damped dynamics (for cross-checks; much slower).
    Damped,
}

/// The shear protocol of `--protocol` ([`ShearProtocol`]'s variants
/// without parameters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProtocolKind {
    /// Pure shear at constant area (a = L_y/L_x from 1 downward).
    PureShear,
    /// Simple shear at constant area (the cell tilts; Lees–Edwards flips).
    SimpleShear,
    /// Biaxial compression along y at constant lateral stress σ_xx (the
    /// pressure of state 0, to 10⁻³).
    Biaxial,
}

impl From<ProtocolKind> for ShearProtocol {
    fn from(kind: ProtocolKind) -> ShearProtocol {
        match kind {
            ProtocolKind::PureShear => ShearProtocol::PureShear,
            ProtocolKind::SimpleShear => ShearProtocol::SimpleShear,
            ProtocolKind::Biaxial => ShearProtocol::BIAXIAL,
        }
    }
}

/// A named protocol ([`RunConfig`]'s constructors).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// The paper's size with the calibrated preparation: the springs loaded
    /// by the relaxation only, compressed with μ_c = 0.413 to ⟨δ⟩ = 0.00495
    /// ([`RunConfig::paper_match`]).
    PaperMatch,
}

/// The contact law ([`softshear::dem_core::ContactLaw`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LawKind {
    /// Linear springs: f_n = k_n δ, f_t = −k_t ξ.
    Linear,
    /// Hertz–Mindlin: f_n = k_n √(R* δ) δ, f_t = −k_t √(R* δ) ξ (set
    /// `--kt-ratio` to 3(1 − ν)/(2 − ν) for a material of Poisson ratio ν).
    HertzMindlin,
}

impl From<LawKind> for dem_core::ContactLaw {
    fn from(k: LawKind) -> Self {
        match k {
            LawKind::Linear => dem_core::ContactLaw::Linear,
            LawKind::HertzMindlin => dem_core::ContactLaw::HertzMindlin,
        }
    }
}

/// FIRE's inertia.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InertiaKind {
    /// Stiffness-scaled masses (fastest).
    Stiffness,
    /// The disks' own masses (α_start 0.25, as the FIRE before the
    /// stiffness-scaled default).
    Own,
}

/// The value of `--rolling`: `off`, or `KR_RATIO,MU_R`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollingFlag(pub Option<dem_core::RollingResistance>);

impl std::str::FromStr for RollingFlag {
    type Err = String;

    /// `off` or two numbers separated by a comma.
    ///
    /// ```
    /// use softshear::cli::RollingFlag;
    /// use softshear::dem_core::RollingResistance;
    /// assert_eq!("off".parse::<RollingFlag>(), Ok(RollingFlag(None)));
    /// let r = RollingResistance { kr_ratio: 0.25, mu_r: 0.1 };
    /// assert_eq!("0.25,0.1".parse::<RollingFlag>(), Ok(RollingFlag(Some(r))));
    /// assert!("0.25".parse::<RollingFlag>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "off" {
            return Ok(RollingFlag(None));
        }
        let bad = || format!("`{s}`: expected `off` or KR_RATIO,MU_R (two numbers)");
        let (kr, mu) = s.split_once(',').ok_or_else(bad)?;
        let number = |x: &str| x.trim().parse::<f64>().map_err(|_| bad());
        Ok(RollingFlag(Some(dem_core::RollingResistance {
            kr_ratio: number(kr)?,
            mu_r: number(mu)?,
        })))
    }
}

/// The value of `--predictor`: `off`, or the scale of the predicted field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PredictorFlag {
    /// No predictor: every step's relaxation starts at the affine map.
    Off,
    /// The previous step's non-affine field times this scale.
    Scale(f64),
}

impl std::str::FromStr for PredictorFlag {
    type Err = String;

    /// `off` or a number.
    ///
    /// ```
    /// use softshear::cli::PredictorFlag;
    /// assert_eq!("off".parse::<PredictorFlag>(), Ok(PredictorFlag::Off));
    /// assert_eq!("0.5".parse::<PredictorFlag>(), Ok(PredictorFlag::Scale(0.5)));
    /// assert!("on".parse::<PredictorFlag>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "off" {
            return Ok(PredictorFlag::Off);
        }
        s.parse()
            .map(PredictorFlag::Scale)
            .map_err(|_| format!("`{s}` is neither `off` nor a scale such as 1 or 0.5"))
    }
}

/// The options of one run. A flag given on the command line overrides the
/// configuration file; the defaults shown are those of [`RunConfig`].
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Configuration file (TOML, or JSON such as a run's own config.json):
    /// missing keys take the defaults, unknown keys are an error.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Number of disks [default: 10000, or 20000 with --paper].
    #[arg(short = 'n', long)]
    pub n: Option<usize>,
    /// The paper's size: 20 000 disks.
    #[arg(long)]
    pub paper: bool,
    /// A named protocol: `paper-match` is `--paper` with the preparation
    /// calibrated against the paper's table (docs/calibration.md): springs
    /// loaded by the relaxation only, compressed with μ_c = 0.413 to
    /// ⟨δ⟩ = 0.00495. Applied after the file, before the flags.
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// How the cell is sheared at constant area: `pure-shear` (the aspect
    /// ratio decreases from 1) or `simple-shear` (the cell tilts, γ = k Δγ
    /// the accumulated tilt over L_y, with Lees–Edwards flips) [default:
    /// pure-shear].
    #[arg(long, value_enum)]
    pub protocol: Option<ProtocolKind>,
    /// Seed of the random packing.
    #[arg(long, default_value_t = RunConfig::default().packing.seed)]
    pub seed: u64,
    /// The contact law [default: the file's, else linear].
    #[arg(long, value_enum)]
    pub law: Option<LawKind>,
    /// Rolling resistance `KR_RATIO,MU_R`: a rolling spring of stiffness
    /// k_r = KR_RATIO k_n capped at MU_R f_n (LAMMPS `rolling sds`), or
    /// `off` [default: the file's, else off].
    #[arg(long, value_name = "KR_RATIO,MU_R|off")]
    pub rolling: Option<RollingFlag>,
    /// Friction coefficient μ.
    #[arg(long, default_value_t = RunConfig::default().contact.mu)]
    pub mu: f64,
    /// Stiffness ratio k_t/k_n.
    #[arg(long, default_value_t = RunConfig::default().contact.kt_ratio)]
    pub kt_ratio: f64,
    /// Normal contact damping γ_n (γ_t = γ_n/2); used by the damped relaxer only.
    #[arg(long, default_value_t = RunConfig::default().contact.gamma_n)]
    pub damping: f64,
    /// Target mean overlap ⟨δ⟩/r̄ of the compression.
    #[arg(long, default_value_t = RunConfig::default().compression.target_overlap)]
    pub target_overlap: f64,
    /// Compress to this pressure p (k_n units) instead of the target
    /// overlap.
    #[arg(long, value_name = "P")]
    pub target_pressure: Option<f64>,
    /// Friction coefficient during compression (0: compress frictionless,
    /// switch friction on before shearing) [default: μ].
    #[arg(long, value_name = "MU")]
    pub mu_compression: Option<f64>,
    /// Compress without the rolling resistance and switch it on before
    /// shearing (rolling resistance can hold loose packings that creep
    /// near jamming).
    #[arg(long)]
    pub compress_without_rolling: bool,
    /// What loads the tangential springs at a strain step.
    #[arg(long, value_enum, default_value_t = RunConfig::default().shear.spring_loading)]
    pub spring_loading: SpringLoading,
    /// What to do when a shear state unjams (p < 1e-3 p₀ or Z without
    /// rattlers < 3).
    #[arg(long, value_enum, default_value_t = RunConfig::default().shear.on_unjam)]
    pub on_unjam: OnUnjam,
    /// Start each shear step's relaxation from the affine map plus SCALE
    /// times the previous step's non-affine displacement field (positions
    /// and rotations; docs/predictor.md), or from the affine map alone
    /// (`off`, the default). Changes the results: a different run.
    #[arg(long, value_name = "off|SCALE")]
    pub predictor: Option<PredictorFlag>,
    /// With a predictor: predict only when the previous step's largest
    /// non-affine displacement is at most R (in r̄), so that a step after a
    /// plastic rearrangement starts from the affine map [default: always].
    #[arg(long, value_name = "R")]
    pub predictor_max_displacement: Option<f64>,
    /// Largest shear strain γ_max.
    #[arg(long, default_value_t = RunConfig::default().shear.gamma_max)]
    pub gamma_max: f64,
    /// Shear strain step Δγ.
    #[arg(long, default_value_t = RunConfig::default().shear.dgamma)]
    pub dgamma: f64,
    /// Force-balance tolerance (max |F| and |T|/R relative to ⟨f_n⟩).
    #[arg(long, default_value_t = RunConfig::default().relaxer.tolerance())]
    pub tolerance: f64,
    /// Relaxer.
    #[arg(long, value_enum, default_value_t = RelaxerKind::Fire)]
    pub relaxer: RelaxerKind,
    /// FIRE's inertia.
    #[arg(long, value_enum, default_value_t = InertiaKind::Stiffness)]
    pub fire_inertia: InertiaKind,
    /// Worker threads (0 = all cores). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Output directory (default `out/pure_shear_N{n}_s{seed}`, or
    /// `out/simple_shear_N{n}_s{seed}`).
    #[arg(
        short,
        long,
        help = "Output directory [default: out/pure_shear_N<n>_s<seed>, out/simple_shear_… for simple shear]"
    )]
    pub out: Option<PathBuf>,
    /// Skip the simulation: analyse the states already in the output
    /// directory (with the configuration stored there), under the run's
    /// lock: refused while another process runs or analyses it.
    #[arg(long)]
    pub analyse_only: bool,
    /// The joint fit's estimator, hence a_b(γ)'s (docs/ab-estimators.md):
    /// `binned-lsq` (least squares on the binned P(f_n, α)), `mle` (unbinned
    /// maximum likelihood, every parameter free), `fixed-delta=<δ>` or
    /// `shared-shape` (ν and δ shared by every state of the run). The free
    /// MLE is reported beside any other.
    #[arg(long, default_value_t = softshear::AnalysisOptions::default().ab_estimator)]
    pub ab_estimator: forcestat::fit_joint::JointEstimator,
}

/// Whether the user gave argument `id` (not its default).
fn given(m: &ArgMatches, id: &str) -> bool {
    matches!(
        m.value_source(id),
        Some(ValueSource::CommandLine | ValueSource::EnvVariable)
    )
}

impl RunArgs {
    /// The configuration: the file (or the defaults), then `--paper`,
    /// `--preset` and every flag given in `m` (the matches these arguments
    /// were parsed from) as field edits ([`FieldEdit`]), validated merged.
    pub fn config(&self, m: &ArgMatches) -> softshear::Result<RunConfig> {
        let base = match &self.config {
            // Validated with the flags applied, by `with_fields`.
            Some(path) => RunConfig::parse_file(path)?,
            None => RunConfig::default(),
        };
        let mut edits = Vec::new();
        if self.paper {
            edits.extend(FieldEdit::between(
                &RunConfig::default(),
                &RunConfig::paper(),
            ));
        }
        if let Some(Preset::PaperMatch) = self.preset {
            edits.extend(FieldEdit::between(
                &RunConfig::default(),
                &RunConfig::paper_match(),
            ));
        }
        if let Some(n) = self.n {
            edits.push(FieldEdit::new("packing.n", n));
        }
        if let Some(kind) = self.protocol {
            edits.push(FieldEdit::new("shear.protocol", ShearProtocol::from(kind)));
        }
        if given(m, "seed") {
            edits.push(FieldEdit::new("packing.seed", self.seed));
        }
        if let Some(law) = self.law {
            edits.push(FieldEdit::new(
                "contact.law",
                dem_core::ContactLaw::from(law),
            ));
        }
        if let Some(RollingFlag(rolling)) = self.rolling {
            edits.push(FieldEdit::new("contact.rolling", rolling));
        }
        if given(m, "mu") {
            edits.push(FieldEdit::new("contact.mu", self.mu));
        }
        if given(m, "kt_ratio") {
            edits.push(FieldEdit::new("contact.kt_ratio", self.kt_ratio));
        }
        if given(m, "damping") {
            edits.push(FieldEdit::new("contact.gamma_n", self.damping));
            edits.push(FieldEdit::new("contact.gamma_t", 0.5 * self.damping));
        }
        if given(m, "target_overlap") {
            edits.push(FieldEdit::new(
                "compression.target_overlap",
                self.target_overlap,
            ));
        }
        if let Some(p) = self.target_pressure {
            edits.push(FieldEdit::new("compression.target_pressure", p));
        }
        if let Some(mu) = self.mu_compression {
            edits.push(FieldEdit::new("compression.mu", mu));
        }
        if self.compress_without_rolling {
            edits.push(FieldEdit::new("compression.rolling", false));
        }
        if given(m, "spring_loading") {
            edits.push(FieldEdit::new("shear.spring_loading", self.spring_loading));
        }
        if given(m, "on_unjam") {
            edits.push(FieldEdit::new("shear.on_unjam", self.on_unjam));
        }
        if self.predictor.is_some() || self.predictor_max_displacement.is_some() {
            edits.push(FieldEdit::new(
                "shear.predictor",
                self.predictor(base.shear.predictor)?,
            ));
        }
        if given(m, "gamma_max") {
            edits.push(FieldEdit::new("shear.gamma_max", self.gamma_max));
        }
        if given(m, "dgamma") {
            edits.push(FieldEdit::new("shear.dgamma", self.dgamma));
        }
        if given(m, "relaxer") || given(m, "fire_inertia") || given(m, "tolerance") {
            edits.push(FieldEdit::new("relaxer", self.relaxer(m, base.relaxer)));
        }
        base.with_fields(&edits)
    }

    /// The predictor of `--predictor` and `--predictor-max-displacement`
    /// over the file's `predictor`.
    fn predictor(&self, file: Option<Predictor>) -> softshear::Result<Option<Predictor>> {
        let mut predictor = match self.predictor {
            Some(PredictorFlag::Off) => None,
            Some(PredictorFlag::Scale(scale)) => Some(Predictor {
                scale,
                ..file.unwrap_or_default()
            }),
            None => file,
        };
        if let Some(r) = self.predictor_max_displacement {
            let Some(p) = &mut predictor else {
                return Err(softshear::Error::Config {
                    field: "predictor_max_displacement",
                    value: r.to_string(),
                    reason: "needs a predictor (--predictor SCALE)".into(),
                });
            };
            p.max_displacement = Some(r);
        }
        Ok(predictor)
    }

    /// The relaxer of `--relaxer`, `--fire-inertia` and `--tolerance` over
    /// the file's `relaxer`.
    fn relaxer(&self, m: &ArgMatches, file: RelaxerChoice) -> RelaxerChoice {
        let kind = if given(m, "relaxer") {
            self.relaxer
        } else {
            match file {
                RelaxerChoice::Fire(_) => RelaxerKind::Fire,
                RelaxerChoice::Damped(_) => RelaxerKind::Damped,
            }
        };
        let mut relaxer = match (kind, file) {
            (RelaxerKind::Fire, RelaxerChoice::Fire(p)) => RelaxerChoice::Fire(p),
            (RelaxerKind::Fire, _) => RelaxerChoice::Fire(FireParams::default()),
            (RelaxerKind::Damped, RelaxerChoice::Damped(p)) => RelaxerChoice::Damped(p),
            (RelaxerKind::Damped, _) => RelaxerChoice::Damped(DampedParams::default()),
        };
        if let (true, RelaxerChoice::Fire(p)) = (given(m, "fire_inertia"), &mut relaxer) {
            let tolerance = p.tolerance;
            *p = match self.fire_inertia {
                InertiaKind::Stiffness => FireParams::default(),
                // α_start 0.25 as before the stiffness-scaled default:
                // `own` reproduces the runs of that FIRE.
                InertiaKind::Own => FireParams {
                    inertia: FireInertia::PHYSICAL,
                    alpha_start: 0.25,
                    ..FireParams::default()
                },
            };
            p.tolerance = tolerance;
        }
        if given(m, "tolerance") {
            relaxer.set_tolerance(self.tolerance);
        }
        relaxer
    }

    /// The output directory for `config`.
    pub fn out_dir(&self, config: &RunConfig) -> PathBuf {
        self.out.clone().unwrap_or_else(|| {
            PathBuf::from(format!(
                "out/{}_N{}_s{}",
                config.shear.protocol.name().replace('-', "_"),
                config.packing.n,
                config.packing.seed
            ))
        })
    }
}

/// Runs (or resumes) the protocol as `args` say, then analyses it and
/// writes the tables, figures and report; prints progress. The run's lock
/// is held from the start to the last file of the analysis: an analysis
/// (`--analyse-only` too) refuses a directory another process runs or
/// analyses, so that it never replaces a finished run's analysis by one of
/// fewer states.
pub fn execute(args: &RunArgs, m: &ArgMatches) -> Result<(), Box<dyn std::error::Error>> {
    let mut config = args.config(m)?;
    let out = args.out_dir(&config);
    let store = softshear::store::RunDir::new(&out);
    if args.analyse_only {
        config = RunConfig::from_file(store.config_path())?;
    } else {
        softshear::check_before_run(&config)?;
    }
    // The run executes on a pool thread, so that parallel loops split or
    // run inline without waking threads from outside the pool.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    say!(
        "softshear {}: {} disks, seed {}, output {}",
        config.shear.protocol.name().replace('-', " "),
        config.packing.n,
        config.packing.seed,
        out.display()
    );
    let _lock = store.lock()?;
    let start = std::time::Instant::now();
    if !args.analyse_only {
        let mut bars = Bars::default();
        let n = pool.install(|| softshear::run_locked(&config, &store, &mut bars))?;
        bars.finish();
        say!(
            "{n} states in {} ({:.1} s)",
            out.display(),
            start.elapsed().as_secs_f64()
        );
    }
    let options = softshear::AnalysisOptions {
        ab_estimator: args.ab_estimator,
        ..Default::default()
    };
    analyse(&pool, &out, &options)
}

fn analyse(
    pool: &rayon::ThreadPool,
    out: &Path,
    options: &softshear::AnalysisOptions,
) -> Result<(), Box<dyn std::error::Error>> {
    let t = std::time::Instant::now();
    let analysis = pool.install(|| softshear::analyse_run(out, options))?;
    if let Some(gamma) = analysis.unjammed_at {
        say!(
            "the packing unjammed at γ = {gamma} (p < 1e-3 p₀ or Z without rattlers < 3): \
             the fits use the {} jammed states before it",
            analysis.states.iter().take_while(|s| s.jammed).count()
        );
    }
    let written = softshear::report::write_report(out, &analysis)?;
    say!(
        "analysis: {} tables in {} ({:.1} s)",
        written.tables.len(),
        out.join("analysis").display(),
        t.elapsed().as_secs_f64()
    );
    say!(
        "report: {} ({} figures in {})",
        written.report.display(),
        written.figures.len(),
        out.join("figures").display()
    );
    Ok(())
}
