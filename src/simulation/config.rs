//! The configuration of a run: everything that determines its result.

use dem_core::{ContactParams, System};
use dem_relax::quasistatic::CompressionTarget;
use dem_relax::{
    DampedDynamics, DampedParams, Fire, FireParams, RelaxError, RelaxReport, Relaxer, quasistatic,
};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, invalid};
use crate::simulation::predictor::Predictor;
use crate::simulation::shear::ShearProtocol;
use dem_core::packing::PackingParams;

/// Which relaxer brings every quasi-static step to force balance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum RelaxerChoice {
    /// FIRE 2.0 over translations and rotations (default).
    Fire(FireParams),
    /// Damped dynamics (for cross-checks; much slower).
    Damped(DampedParams),
}

impl RelaxerChoice {
    /// The convergence tolerance of the chosen relaxer.
    pub fn tolerance(&self) -> f64 {
        match self {
            RelaxerChoice::Fire(p) => p.tolerance,
            RelaxerChoice::Damped(p) => p.tolerance,
        }
    }

    /// Sets the convergence tolerance.
    pub fn set_tolerance(&mut self, tol: f64) {
        match self {
            RelaxerChoice::Fire(p) => p.tolerance = tol,
            RelaxerChoice::Damped(p) => p.tolerance = tol,
        }
    }
}

/// The chosen relaxer, with its parameters as given (not checked again:
/// [`RunConfig::validate`] checks them).
impl Relaxer for RelaxerChoice {
    fn relax(&self, sys: &mut System) -> Result<RelaxReport, RelaxError> {
        match self {
            RelaxerChoice::Fire(p) => Fire { params: *p }.relax(sys),
            RelaxerChoice::Damped(p) => DampedDynamics { params: *p }.relax(sys),
        }
    }
}

/// Isotropic compression: rescale positions (radii fixed) and relax, with an
/// adaptive step, until the mean overlap (or, with
/// [`CompressionParams::target_pressure`], the pressure) reaches its target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompressionParams {
    /// Target mean normal overlap ⟨δ⟩/r̄. Default 1e-2 (so ⟨f_n⟩ ≈ 1e-2 k_n r̄;
    /// the literature uses 1e-4 to 1e-2, the paper does not say). Much
    /// smaller overlaps leave the packing so close to jamming that pure shear
    /// at constant area unjams it (static liquefaction) within γ ≈ 0.005,
    /// long before the paper's saturation at γ ≈ 0.01.
    pub target_overlap: f64,
    /// Accepted relative deviation from the target (of the overlap, or of
    /// the pressure). Default 0.02.
    pub overlap_tolerance: f64,
    /// First relative step dφ/φ. Default 0.01.
    pub initial_step: f64,
    /// Largest relative step dφ/φ. Default 0.02.
    pub max_step: f64,
    /// Smallest relative step before giving up. Default 1e-7.
    pub min_step: f64,
    /// Most compression steps (accepted and undone) before giving up with
    /// [`crate::Error::Compression`]. Default 200 (the default protocol
    /// needs about 40; a target overlap ≲ 1e-5 can take hundreds of steps
    /// of tens of thousands of iterations each near the jamming point).
    pub max_steps: usize,
    /// Friction coefficient μ during compression; `None` (default) keeps the
    /// contact law's μ. With 0 the packing is compressed frictionless (the
    /// usual way to make dense, isotropic packings: no contact can hold a
    /// tangential force, so the springs end at ξ = 0) and friction is
    /// switched on before the first shear step; any other value caps the
    /// springs at μ_c f_n while compressing, and the first evaluation with
    /// the shear μ caps them again if μ < μ_c.
    pub mu: Option<f64>,
    /// Compress to this pressure p (compression positive, in k_n units;
    /// the stress-controlled isotropic compression of YADE's and
    /// MercuryDPM's protocols) instead of the target overlap, which is then
    /// not used. `None` (default, left out of the JSON): the target overlap.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_pressure: Option<f64>,
    /// Whether the contact law's rolling resistance
    /// ([`dem_core::ContactParams::rolling`]) acts while compressing.
    /// `true` (default, left out of the JSON): the same law as the shear.
    /// `false` compresses without it and switches it on before the first
    /// shear step, with every rolling spring at ξ_r = 0. Rolling resistance
    /// holds loose, barely jammed structures (Z ≈ 2.6 at φ ≈ 0.77 for
    /// μ_r = 0.05) whose collapse under a compression step can creep for
    /// millions of FIRE iterations just above the tolerance; without it
    /// the compression reaches the dense packing the shear starts from.
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub rolling: bool,
}

/// Serde's default of [`CompressionParams::rolling`].
fn yes() -> bool {
    true
}

/// Whether a flag is at its default `true` (left out of the JSON).
fn is_true(b: &bool) -> bool {
    *b
}

impl CompressionParams {
    /// The compression's target: the pressure if given, else the mean
    /// overlap.
    pub fn compression_target(&self) -> CompressionTarget {
        match self.target_pressure {
            Some(p) => CompressionTarget::Pressure(p),
            None => CompressionTarget::MeanOverlap(self.target_overlap),
        }
    }

    /// The target's value: the pressure if given, else the mean overlap.
    pub fn target(&self) -> f64 {
        self.compression_target().value()
    }

    /// What the target is on, for messages: `p` or `⟨δ⟩`.
    pub fn target_name(&self) -> &'static str {
        self.compression_target().name()
    }

    /// The quantity the target is on, of a state with mean overlap ⟨δ⟩ and
    /// pressure p.
    pub fn measure(&self, mean_overlap: f64, pressure: f64) -> f64 {
        self.compression_target().measure(mean_overlap, pressure)
    }

    /// The parameters of dem-relax's compression
    /// ([`dem_relax::quasistatic`]), which the protocol compresses with:
    /// the target, the tolerance, the steps and the step budget (the
    /// friction and rolling switches act on the contact law instead,
    /// [`RunConfig::compression_contact`]).
    pub fn quasistatic(&self) -> quasistatic::CompressionParams {
        quasistatic::CompressionParams {
            target: self.compression_target(),
            tolerance: self.overlap_tolerance,
            initial_step: self.initial_step,
            max_step: self.max_step,
            min_step: self.min_step,
            max_steps: self.max_steps,
        }
    }
}

impl Default for CompressionParams {
    fn default() -> Self {
        CompressionParams {
            target_overlap: 1e-2,
            overlap_tolerance: 0.02,
            initial_step: 0.01,
            max_step: 0.02,
            min_step: 1e-7,
            max_steps: 200,
            mu: None,
            target_pressure: None,
            rolling: true,
        }
    }
}

/// What loads the tangential springs when the cell takes a strain step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SpringLoading {
    /// The affine map turns every branch vector by Δφ and the spring takes
    /// the arc d Δφ at the next evaluation, as if the disks had been carried
    /// along by the strain (default; the quasi-static limit of a homogeneous
    /// deformation rate).
    #[default]
    Affine,
    /// Only the relaxation after the step loads the springs: each stored
    /// normal is re-referenced to the mapped branch vector
    /// ([`dem_core::System::rereference_springs`]). This is what a
    /// LAMMPS-style protocol does (`fix deform … remap x` moves positions,
    /// not velocities, and `gran/hooke/history` integrates ξ from relative
    /// velocities).
    RelaxationOnly,
}

/// What a run does when a shear state is no longer jammed
/// ([`crate::jamming::is_jammed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum OnUnjam {
    /// Store the unjammed state and stop (default): the run is complete, and
    /// every fit uses the jammed states before it.
    #[default]
    Stop,
    /// Go on to γ_max (the unjammed states are stored and flagged, and still
    /// excluded from every fit).
    Continue,
}

/// Quasi-static shear at constant area ([`ShearProtocol`]: pure shear by
/// default, or simple shear): γ = k Δγ for k = 0, 1, …, up to γ_max.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShearParams {
    /// How the cell is sheared. Default pure shear, left out of the JSON
    /// (so the configurations and identities of pure-shear runs are those
    /// of before simple shear existed).
    #[serde(skip_serializing_if = "ShearProtocol::is_pure_shear")]
    pub protocol: ShearProtocol,
    /// Largest strain γ_max. Default 0.03 (the saturated regime γ ≳ 0.01 is
    /// covered twice over).
    pub gamma_max: f64,
    /// Strain step Δγ. Default 5e-4 (10 states below γ₀ ≈ 0.005; 61 states).
    pub dgamma: f64,
    /// What loads the tangential springs at a strain step. Default affine.
    pub spring_loading: SpringLoading,
    /// What to do when a state unjams. Default stop.
    pub on_unjam: OnUnjam,
    /// Where each step's relaxation starts: `None` (default) at the affine
    /// map of the previous state; with a [`Predictor`], there plus the
    /// previous step's non-affine displacement field
    /// ([`crate::predictor`]). Left out of the JSON while `None`, so the
    /// configurations (and identities) of runs without it are those of
    /// before it existed; in a file, `"off"` (or JSON `null`) is `None`,
    /// so that a sweep can list it beside predictors.
    #[serde(
        skip_serializing_if = "Option::is_none",
        deserialize_with = "predictor_or_off"
    )]
    pub predictor: Option<Predictor>,
}

impl Default for ShearParams {
    fn default() -> Self {
        ShearParams {
            protocol: ShearProtocol::PureShear,
            gamma_max: 0.03,
            dgamma: 5e-4,
            spring_loading: SpringLoading::Affine,
            on_unjam: OnUnjam::Stop,
            predictor: None,
        }
    }
}

/// [`ShearParams::predictor`] from a file: a predictor's table (its keys
/// checked as [`Predictor`]'s), or `"off"` or `null` for none.
fn predictor_or_off<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<Predictor>, D::Error> {
    struct Choice;
    impl<'de> serde::de::Visitor<'de> for Choice {
        type Value = Option<Predictor>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("\"off\" or a table of `scale` and `max_displacement`")
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Self::Value, E> {
            match v {
                "off" => Ok(None),
                _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
            }
        }
        fn visit_unit<E: serde::de::Error>(self) -> std::result::Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_none<E: serde::de::Error>(self) -> std::result::Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_some<D2: serde::Deserializer<'de>>(
            self,
            d: D2,
        ) -> std::result::Result<Self::Value, D2::Error> {
            d.deserialize_any(self)
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            map: A,
        ) -> std::result::Result<Self::Value, A::Error> {
            Predictor::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(Some)
        }
    }
    d.deserialize_any(Choice)
}

/// Inserts into a configuration's JSON the keys it leaves out while they
/// are at their defaults ([`ShearParams::predictor`] and the rolling
/// resistance as `null`, the contact law as `"linear"`,
/// [`ShearParams::protocol`] as `"pure-shear"`), so that a sweep can name
/// them as fields of its axes.
pub(crate) fn spell_out_unset(config: &mut serde_json::Value) {
    if let Some(shear) = config.get_mut("shear").and_then(|s| s.as_object_mut()) {
        shear.entry("predictor").or_insert(serde_json::Value::Null);
        shear
            .entry("protocol")
            .or_insert_with(|| ShearProtocol::PureShear.name().into());
    }
    if let Some(c) = config
        .get_mut("compression")
        .and_then(|s| s.as_object_mut())
    {
        c.entry("target_pressure")
            .or_insert(serde_json::Value::Null);
        c.entry("rolling").or_insert(serde_json::Value::Bool(true));
    }
    if let Some(contact) = config.get_mut("contact").and_then(|s| s.as_object_mut()) {
        contact
            .entry("law")
            .or_insert_with(|| serde_json::Value::from("linear"));
        contact.entry("rolling").or_insert(serde_json::Value::Null);
    }
}

/// The largest number of shear states a run may store.
pub const MAX_SHEAR_STATES: usize = 100_000;

impl ShearParams {
    /// The strain γ of a state in `cell` ([`ShearProtocol::strain_of`]
    /// with this Δγ).
    pub(crate) fn strain_of(&self, shear_state: Option<usize>, cell: &dem_box::Cell) -> f64 {
        self.protocol.strain_of(self.dgamma, shear_state, cell)
    }

    /// The affine map of shear step `step` from the cell of state
    /// `step − 1` ([`ShearProtocol::step_map`] with this Δγ): the protocol
    /// deforms the cell with it, and the predictor maps state k − 1 with it.
    pub fn step_map(
        &self,
        step: usize,
        cell: &mut dem_box::Cell,
    ) -> std::result::Result<dem_box::AffineMap, dem_box::CellError> {
        self.protocol.step_map(self.dgamma, step, cell)
    }

    /// Number of shear steps after γ = 0: the largest k with k Δγ ≤ γ_max
    /// (to a relative 1e-9, so that 0.03/5e-4 is 60 despite rounding).
    /// [`RunConfig::validate`] bounds it by [`MAX_SHEAR_STATES`].
    ///
    /// ```
    /// let s = softshear::ShearParams { gamma_max: 0.03, dgamma: 5e-4, ..Default::default() };
    /// assert_eq!(s.steps(), 60);
    /// let s = softshear::ShearParams { gamma_max: 0.0049, dgamma: 1e-3, ..Default::default() };
    /// assert_eq!(s.steps(), 4); // γ never exceeds γ_max
    /// ```
    pub fn steps(&self) -> usize {
        let k = (self.gamma_max / self.dgamma * (1.0 + 1e-9)).floor();
        if k.is_finite() && k >= 0.0 {
            (k as usize).min(MAX_SHEAR_STATES)
        } else {
            0
        }
    }
}

/// Everything that determines a run: a run is a pure function of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// The initial random packing (N, seed, radii, starting φ).
    pub packing: PackingParams,
    /// The contact law.
    pub contact: ContactParams,
    /// Verlet skin. Default 0.3.
    pub skin: f64,
    /// The relaxer.
    pub relaxer: RelaxerChoice,
    /// The compression.
    pub compression: CompressionParams,
    /// The shear.
    pub shear: ShearParams,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            packing: PackingParams::default(),
            contact: ContactParams::default(),
            skin: 0.3,
            relaxer: RelaxerChoice::Fire(FireParams::default()),
            compression: CompressionParams::default(),
            shear: ShearParams::default(),
        }
    }
}

impl RunConfig {
    /// The contact law while compressing: the law with μ replaced by
    /// [`CompressionParams::mu`] when that is set, and without rolling
    /// resistance if [`CompressionParams::rolling`] is `false`.
    pub fn compression_contact(&self) -> ContactParams {
        ContactParams {
            mu: self.compression.mu.unwrap_or(self.contact.mu),
            rolling: self.contact.rolling.filter(|_| self.compression.rolling),
            ..self.contact
        }
    }

    /// The paper's size: 20 000 disks, otherwise the defaults (the
    /// parameters the paper states).
    pub fn paper() -> RunConfig {
        let mut c = RunConfig::default();
        c.packing.n = 20_000;
        c
    }

    /// The paper's protocol as calibrated against its table
    /// (`softshear calibrate examples/calibration/paper.toml`,
    /// docs/calibration.md): [`RunConfig::paper`] with the springs loaded by
    /// the relaxation only ([`SpringLoading::RelaxationOnly`], as a LAMMPS
    /// `fix deform remap x` protocol does), compressed with friction
    /// μ_c = 0.413 (μ = 0.5 in the shear) to ⟨δ⟩ = 0.00495: a packing close
    /// to frictional jamming (φ₀ ≈ 0.801, Z₀ ≈ 3.5 without rattlers). At
    /// 20 000 disks (three packings) it gives τ/p = 0.173 tanh(γ/0.0052)
    /// (paper 0.167, 0.005), a_b = 0.61 tanh(101 γ) (paper 0.51, 124.5),
    /// a_t/a_n = 0.13, δ = 1.93, a principal-axis rotation of 1.1°, jammed
    /// to γ = 0.03 in every packing; the distance from the paper's numbers
    /// is 0.16 (0.83 for [`RunConfig::paper`]).
    ///
    /// ```
    /// let c = softshear::RunConfig::paper_match();
    /// assert_eq!(c.packing.n, 20_000);
    /// assert_eq!(c.compression.mu, Some(0.41317904280728135));
    /// assert!((c.compression.target_overlap - 0.00495).abs() < 1e-5);
    /// ```
    pub fn paper_match() -> RunConfig {
        let mut c = RunConfig::paper();
        c.shear.spring_loading = SpringLoading::RelaxationOnly;
        // Evaluation 10 of the calibration, confirmed at 20 000 disks
        // (examples/sweeps/paper_calibrated.toml, point 1).
        c.compression.mu = Some(0.41317904280728135);
        c.compression.target_overlap = 0.004946381086409179;
        c
    }

    /// The identity of the run this configuration makes: XXH3-64 of its
    /// JSON (as in `config.json`) with `shear.gamma_max` set to 0. Every
    /// snapshot carries it, so a state of another run is recognised
    /// without decoding it; γ_max is left out because a run extended to a
    /// larger γ_max keeps its stored states.
    ///
    /// ```
    /// let a = softshear::RunConfig::default();
    /// let mut b = a;
    /// b.shear.gamma_max = 0.05;
    /// assert_eq!(a.identity(), b.identity());
    /// b.contact.mu = 0.3;
    /// assert_ne!(a.identity(), b.identity());
    /// ```
    pub fn identity(&self) -> u64 {
        let mut c = *self;
        c.shear.gamma_max = 0.0;
        let json = serde_json::to_vec(&c).expect("config serialises");
        xxhash_rust::xxh3::xxh3_64(&json)
    }

    /// Reads a configuration file and validates it ([`RunConfig::parse_file`],
    /// then [`RunConfig::validate`]).
    ///
    /// ```
    /// let dir = std::env::temp_dir().join(format!("softshear-doc-config-{}", std::process::id()));
    /// std::fs::create_dir_all(&dir).unwrap();
    /// let path = dir.join("run.toml");
    /// std::fs::write(&path, "[packing]\nn = 500\n[contact]\nmu = 0.3\n").unwrap();
    /// let c = softshear::RunConfig::from_file(&path).unwrap();
    /// assert_eq!((c.packing.n, c.contact.mu, c.contact.kt_ratio), (500, 0.3, 0.5));
    /// std::fs::write(&path, "[packing]\nN = 500\n").unwrap();
    /// let e = softshear::RunConfig::from_file(&path).unwrap_err().to_string();
    /// assert!(e.contains("unknown field `N`"), "{e}");
    /// # std::fs::remove_dir_all(&dir).unwrap();
    /// ```
    pub fn from_file(path: impl AsRef<std::path::Path>) -> Result<RunConfig> {
        let config = RunConfig::parse_file(path)?;
        config.validate()?;
        Ok(config)
    }

    /// Reads a configuration file without validating it: TOML or JSON
    /// (e.g. the `config.json` a run writes, which reproduces that run bit
    /// for bit; the extension `.toml` or `.json` tells which, else the
    /// text: JSON if it starts with `{`), with or without a byte-order
    /// mark. Missing keys take their defaults; an unknown key or
    /// a value of the wrong type is an error naming the key. For a caller
    /// that overrides some fields (flags override a file) and validates
    /// what results, so that a value is judged with the others in force.
    pub fn parse_file(path: impl AsRef<std::path::Path>) -> Result<RunConfig> {
        read_toml_or_json(path.as_ref())
    }

    /// Reads `text` as [`RunConfig::from_file`] reads a file named
    /// `origin` (the format by its extension, else by the text; missing
    /// keys take their defaults, unknown keys are an error) and validates
    /// it; `origin` names the source in errors. For configurations that
    /// are not files, e.g. a Python dict sent as JSON.
    ///
    /// ```
    /// let c = softshear::RunConfig::from_text(r#"{"packing": {"n": 500}}"#, "dict.json").unwrap();
    /// assert_eq!(c.packing.n, 500);
    /// let e = softshear::RunConfig::from_text(r#"{"packing": {"N": 500}}"#, "dict.json").unwrap_err();
    /// assert!(e.to_string().contains("unknown field `N`"), "{e}");
    /// ```
    pub fn from_text(text: &str, origin: impl AsRef<std::path::Path>) -> Result<RunConfig> {
        let config: RunConfig = parse_toml_or_json(text, origin.as_ref())?;
        config.validate()?;
        Ok(config)
    }

    /// Checks the values that the lower crates do not check themselves.
    pub fn validate(&self) -> Result<()> {
        crate::simulation::packing::validate(&self.packing)?;
        self.contact.validate()?;
        self.compression.validate(&self.contact)?;
        self.shear.validate()?;
        if !(self.skin > 0.0 && self.skin < 2.0) {
            return invalid("skin", self.skin, "must be in (0, 2)");
        }
        let tol = self.relaxer.tolerance();
        if !(tol > 0.0 && tol < 1.0) {
            return invalid("relaxer.tolerance", tol, "must be in (0, 1)");
        }
        Ok(())
    }
}

impl CompressionParams {
    /// Checks the compression's fields; compressing without rolling
    /// resistance needs the shear's `contact` to have it.
    pub fn validate(&self, contact: &ContactParams) -> Result<()> {
        let c = self;
        if !(c.target_overlap > 0.0 && c.target_overlap < 0.1) {
            return invalid(
                "compression.target_overlap",
                c.target_overlap,
                "must be in (0, 0.1)",
            );
        }
        if let Some(p) = c.target_pressure
            && !(p > 0.0 && p.is_finite())
        {
            return invalid(
                "compression.target_pressure",
                p,
                "must be positive and finite",
            );
        }
        if !(c.overlap_tolerance > 0.0 && c.overlap_tolerance < 0.5) {
            return invalid(
                "compression.overlap_tolerance",
                c.overlap_tolerance,
                "must be in (0, 0.5)",
            );
        }
        if !(c.min_step > 0.0
            && c.min_step <= c.initial_step
            && c.initial_step <= c.max_step
            && c.max_step < 0.2)
        {
            return invalid(
                "compression.initial_step",
                c.initial_step,
                "need 0 < min_step ≤ initial_step ≤ max_step < 0.2",
            );
        }
        if c.max_steps == 0 {
            return invalid("compression.max_steps", 0.0, "must be at least 1");
        }
        if let Some(mu) = c.mu
            && !(mu >= 0.0 && mu.is_finite())
        {
            return invalid("compression.mu", mu, "must be finite and ≥ 0");
        }
        if !c.rolling && contact.rolling.is_none() {
            return Err(Error::Config {
                field: "compression.rolling",
                value: "false".into(),
                reason: "compressing without rolling resistance needs contact.rolling".into(),
            });
        }
        Ok(())
    }
}

impl ShearParams {
    /// Checks the shear's fields: γ_max in the protocol's range, Δγ
    /// positive and at most γ_max, at most [`MAX_SHEAR_STATES`] states, the
    /// predictor's scale and bound.
    pub fn validate(&self) -> Result<()> {
        let s = self;
        if !(s.dgamma > 0.0 && s.dgamma.is_finite()) {
            return invalid("shear.dgamma", s.dgamma, "must be positive");
        }
        s.protocol
            .validate(s.gamma_max, s.predictor.as_ref().map(|p| p.scale))?;
        if s.gamma_max > 0.0 && s.dgamma > s.gamma_max * (1.0 + 1e-9) {
            return invalid(
                "shear.dgamma",
                s.dgamma,
                &format!("is larger than gamma_max = {}", s.gamma_max),
            );
        }
        // NaN or infinite counts fail too: only a finite count below the
        // maximum passes.
        let states = s.gamma_max / s.dgamma;
        if !states.is_finite() || states >= MAX_SHEAR_STATES as f64 {
            return invalid(
                "shear.dgamma",
                s.dgamma,
                &format!(
                    "gives {states:.3e} states up to gamma_max = {}, more than the maximum {MAX_SHEAR_STATES}",
                    s.gamma_max
                ),
            );
        }
        if let Some(p) = &s.predictor {
            if !(p.scale.is_finite() && p.scale >= 0.0 && p.scale <= 2.0) {
                return invalid("shear.predictor.scale", p.scale, "must be in [0, 2]");
            }
            if let Some(m) = p.max_displacement
                && !(m > 0.0 && m.is_finite())
            {
                return invalid(
                    "shear.predictor.max_displacement",
                    m,
                    "must be positive and finite",
                );
            }
        }
        Ok(())
    }
}

/// Reads `path` into `T`: as TOML with the extension `.toml`, as JSON with
/// `.json`, otherwise as JSON if its text starts with `{`, else as TOML; a
/// leading byte-order mark is skipped. An error names the file, the format
/// tried and why, and, through serde, the key and its position.
pub(crate) fn read_toml_or_json<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_toml_or_json(&text, path)
}

/// [`read_toml_or_json`] on the text of the file `path`.
fn parse_toml_or_json<T: serde::de::DeserializeOwned>(
    text: &str,
    path: &std::path::Path,
) -> Result<T> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let ext = path.extension().and_then(|e| e.to_str());
    let (json, why) = match ext {
        Some("toml") => (false, "by its extension"),
        Some("json") => (true, "by its extension"),
        _ if text.trim_start().starts_with('{') => {
            (true, "by its content: no .toml or .json extension")
        }
        _ => (false, "by its content: no .toml or .json extension"),
    };
    let parsed = if json {
        serde_json::from_str::<T>(text).map_err(|e| e.to_string())
    } else {
        toml::from_str::<T>(text).map_err(|e| e.to_string())
    };
    parsed.map_err(|message| Error::ConfigFile {
        path: path.to_path_buf(),
        message: format!(
            "read as {} ({why}): {}",
            if json { "JSON" } else { "TOML" },
            message.trim_end()
        ),
    })
}
