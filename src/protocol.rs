//! The quasi-static protocol: random packing → isotropic compression to a
//! target mean overlap → shear at constant area (pure shear, or simple
//! shear with Lees–Edwards flips: [`crate::ShearProtocol`]), relaxing after
//! every step and storing every shear state.
//!
//! A run is a pure function of its [`RunConfig`]: it can be interrupted at
//! any point and resumed from its output directory, and produces exactly
//! (bit for bit) what an uninterrupted run produces. To make that hold, the
//! running system is rebuilt from every state it stores, so the resumed and
//! the uninterrupted run continue from identical data.

use dem_box::AffineMap;
use dem_core::{CoreError, System};
use dem_relax::quasistatic::{self, CompressionError, CompressionTarget, deform_prepare_relax};
use dem_relax::{RelaxError, RelaxReport, Relaxer};

use crate::error::{Error, Result};
use crate::simulation::config::{
    CompressionParams, OnUnjam, RelaxerChoice, RunConfig, SpringLoading,
};
use crate::simulation::jamming::is_jammed_state;
use crate::simulation::packing::random_packing;
use crate::simulation::predictor::{NonAffineField, Predictor};
use crate::simulation::shear::{ShearProtocol, state_strain};
use crate::simulation::stress_control::{AxisTarget, hold_x_stress_from};
use crate::store::audit::IntegrityEvent;
use crate::store::{CompressionRecord, CompressionState, RunDir, ShearRecord, Snapshot, Stage};

/// The most trials of the biaxial servo per state.
const SERVO_TRIALS: usize = 50;

/// Whether to go on after a stored state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// Stop after this state (it is stored; a later run resumes from it).
    Stop,
}

/// Receives progress of a run (all methods have no-op defaults).
pub trait Observer: Send {
    /// Compression starts (or resumes) at packing fraction `phi`, towards
    /// the target of `compression` (its mean overlap, or its pressure:
    /// [`CompressionParams::target`]).
    fn compression_start(&mut self, _phi: f64, _compression: &CompressionParams) {}
    /// A compression step finished (its checkpoint is stored).
    fn compression_step(&mut self, _record: &CompressionRecord) -> Control {
        Control::Continue
    }
    /// Shear starts (or resumes) with `done` of `total` states stored.
    fn shear_start(&mut self, _done: usize, _total: usize) {}
    /// A shear state was stored.
    fn shear_state(&mut self, _record: &ShearRecord) -> Control {
        Control::Continue
    }
    /// The run found something in its directory it could not trust, and
    /// repaired it ([`crate::store::audit`]).
    fn integrity(&mut self, _event: &IntegrityEvent) {}
}

/// An observer that ignores everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;
impl Observer for Silent {}

fn relax(
    sys: &mut System,
    choice: &RelaxerChoice,
    stage: impl Fn() -> String,
) -> Result<RelaxReport> {
    choice.relax(sys).map_err(|e| step_error(e, stage))
}

/// The error of a quasi-static step of `stage`: a failed deformation (or
/// preparation) as [`Error::Core`], the error [`System::deform`]'s own
/// would be, a failed relaxation as [`Error::Relax`].
fn step_error(e: RelaxError, stage: impl FnOnce() -> String) -> Error {
    match e {
        RelaxError::Deform(e) => Error::Core(e),
        source => Error::Relax {
            stage: stage(),
            source,
        },
    }
}

/// The record of shear state `step` of `config`; `p0` is the pressure of
/// state 0 (`None` for state 0 itself).
fn shear_record(
    config: &RunConfig,
    sys: &System,
    step: usize,
    report: Option<&RelaxReport>,
    p0: Option<f64>,
) -> ShearRecord {
    let s = sys.summary();
    let p = s.stress.pressure;
    ShearRecord {
        step,
        gamma: config.shear.strain_of(Some(step), sys.cell()),
        aspect: sys.cell().aspect_ratio(),
        pressure: s.stress.pressure,
        shear_stress: s.stress.shear,
        stress_ratio: if s.stress.pressure > 0.0 {
            s.stress.ratio()
        } else {
            0.0
        },
        major_axis_deg: s.stress.major_axis.to_degrees(),
        z: s.coordination.z,
        z_without_rattlers: s.coordination.z_without_rattlers,
        mean_overlap: s.mean_overlap,
        sliding_fraction: s.sliding_fraction,
        iterations: report.map_or(0, |r| r.iterations),
        residual_force: report.map_or(0.0, |r| r.residuals.force),
        residual_torque: report.map_or(0.0, |r| r.residuals.torque),
        jammed: is_jammed_state(
            p,
            p0.unwrap_or(p),
            s.coordination.z_without_rattlers,
            report.map(|r| r.reason),
        ),
        criterion: report.map(|r| r.reason),
    }
}

/// Runs (or resumes) the whole protocol into `dir`. Returns the number of
/// stored shear states (0 if the observer stopped it during compression).
/// With [`OnUnjam::Stop`] a run is complete at its first unjammed state
/// (stored, with `jammed = false` in its record), so it may return fewer
/// than `config.shear.steps() + 1`.
/// The directory is locked for the duration ([`RunDir::lock`]): a second
/// process on it gets [`Error::Locked`].
///
/// ```no_run
/// let config = softshear::RunConfig::default();
/// let n = softshear::run(&config, "out/pure_shear", &mut softshear::Silent).unwrap();
/// assert_eq!(n, config.shear.steps() + 1);
/// ```
pub fn run(
    config: &RunConfig,
    dir: impl AsRef<std::path::Path>,
    obs: &mut dyn Observer,
) -> Result<usize> {
    check_before_run(config)?;
    let store = RunDir::new(dir.as_ref());
    let _lock = store.lock()?;
    run_locked(config, &store, obs)
}

/// What [`run`] checks before it touches the directory: the configuration
/// and the memory its packing needs. A caller that locks the directory
/// itself (as `softshear run` does, to hold the lock through the analysis)
/// calls it before [`run_locked`].
pub fn check_before_run(config: &RunConfig) -> Result<()> {
    config.validate()?;
    crate::simulation::packing::check_memory(&config.packing)
}

/// Whether a run whose last stored state is `last` is complete: every
/// state of `config` is stored, or the run stopped at its first unjammed
/// state under [`OnUnjam::Stop`].
pub fn is_complete(config: &RunConfig, last: &Snapshot) -> bool {
    let Stage::Shear { step } = last.stage else {
        return false;
    };
    step >= config.shear.steps()
        || (config.shear.on_unjam == OnUnjam::Stop
            && last.shear_log.last().is_some_and(|r| !r.jammed))
}

/// [`run`] into a directory this process has locked
/// ([`RunDir::lock`](crate::store::RunDir::lock), held by the caller for
/// as long as the directory must not change under it); validates the
/// configuration again, but leaves the memory check to
/// [`check_before_run`].
pub fn run_locked(config: &RunConfig, store: &RunDir, obs: &mut dyn Observer) -> Result<usize> {
    config.validate()?;
    store.claim(config)?;
    let total = config.shear.steps() + 1;
    let audit = store.audit(config)?;
    let mut events = audit.events;
    let mut snap = match audit.last {
        Some(snap) => {
            events.extend(
                store
                    .write_logs(&snap)?
                    .into_iter()
                    .map(IntegrityEvent::RewroteLog),
            );
            let restore = untrusted_checkpoint(config, store, &snap)?;
            if let Some(event) = &restore {
                events.push(event.clone());
            }
            events.iter().for_each(|e| obs.integrity(e));
            if restore.is_some() && !restore_checkpoint(config, store, &snap, obs)? {
                return Ok(snap.stage.step() + 1);
            }
            snap
        }
        None => {
            events.iter().for_each(|e| obs.integrity(e));
            match compress(config, store, obs)? {
                Some(s) => s,
                None => return Ok(0),
            }
        }
    };
    let mut step = snap.stage.step();
    let p0 = snap.shear_log.first().map(|r| r.pressure);
    // The state before `snap`, from which the predictor takes the last
    // step's non-affine field: read from the store on resuming, exactly as
    // it was written.
    let mut before = match (config.shear.predictor, snap.stage) {
        (Some(_), Stage::Shear { step }) if step >= 1 && !is_complete(config, &snap) => {
            Some(store.load_state(step - 1)?)
        }
        _ => None,
    };
    obs.shear_start(step + 1, total);
    while !is_complete(config, &snap) {
        step += 1;
        let mut sys = snap.system()?;
        let gamma = state_strain(step, config.shear.dgamma);
        let field = match (config.shear.predictor, &before) {
            (Some(predictor), Some(prev)) => prediction(config, &predictor, prev, &snap, step)?,
            _ => None,
        };
        // Between the step's affine map and its relaxation.
        let prepare = |sys: &mut System, _: &AffineMap| -> Result<(), CoreError> {
            if config.shear.spring_loading == SpringLoading::RelaxationOnly {
                sys.rereference_springs();
            }
            match &field {
                Some((field, scale)) => field.apply(sys, *scale),
                None => Ok(()),
            }
        };
        let stage = || format!("shear state {step} (γ = {gamma})");
        let relaxed = deform_prepare_relax(
            &mut sys,
            &config.relaxer,
            |c| config.shear.step_map(step, c),
            prepare,
        )
        .map_err(|e| step_error(e, stage))?;
        let report = match (config.shear.protocol, p0) {
            (
                ShearProtocol::Biaxial {
                    lateral_stress,
                    tolerance,
                },
                Some(p0),
            ) => {
                let target = AxisTarget {
                    stress: lateral_stress.unwrap_or(p0),
                    tolerance,
                    max_trials: SERVO_TRIALS,
                };
                let servo = hold_x_stress_from(
                    &mut sys,
                    &target,
                    relaxed,
                    |s| relax(s, &config.relaxer, stage),
                    stage,
                )?;
                // The state's report counts every relaxation of the servo.
                RelaxReport {
                    iterations: servo.relax_iterations,
                    ..servo.last
                }
            }
            _ => relaxed,
        };
        let mut log = snap.shear_log.clone();
        let record = shear_record(config, &sys, step, Some(&report), p0);
        log.push(record);
        let next = Snapshot::of(
            &sys,
            config,
            Stage::Shear { step },
            &snap.compression,
            &log,
            Some(report),
        );
        let last = std::mem::replace(&mut snap, next);
        if config.shear.predictor.is_some() {
            before = Some(last);
        }
        snap.save(&store.state_path(step))?;
        store.write_logs(&snap)?;
        if obs.shear_state(&record) == Control::Stop {
            break;
        }
    }
    Ok(step + 1)
}

/// Where the relaxation of shear step `step` starts by the prediction of
/// `predictor` (added to the step's affine map): the non-affine field of
/// the step from `prev` (state step − 2) to `last` (state step − 1) and
/// its scale ([`crate::predictor`]). `None` when the field's largest
/// displacement exceeds [`Predictor::max_displacement`].
fn prediction(
    config: &RunConfig,
    predictor: &Predictor,
    prev: &Snapshot,
    last: &Snapshot,
    step: usize,
) -> Result<Option<(NonAffineField, f64)>> {
    let mut cell = prev.cell.clone();
    let map = config.shear.step_map(step - 1, &mut cell)?;
    let field = NonAffineField::between(&prev.particles, &map, &last.particles, &last.cell)?;
    if predictor
        .max_displacement
        .is_some_and(|m| field.max_displacement() > m)
    {
        return Ok(None);
    }
    Ok(Some((field, predictor.scale)))
}

/// Compression from the random packing (or the checkpoint) to the target
/// overlap; stores and returns the γ = 0 shear state (`None` if stopped).
fn compress(
    config: &RunConfig,
    store: &RunDir,
    obs: &mut dyn Observer,
) -> Result<Option<Snapshot>> {
    let Some(snap) = compress_to_target(config, store, obs)? else {
        return Ok(None);
    };
    let state0 = shear_state_zero(config, snap)?;
    state0.save(&store.state_path(0))?;
    store.write_logs(&state0)?;
    obs.shear_state(&state0.shear_log[0]);
    Ok(Some(state0))
}

/// Why the compression checkpoint cannot stand beside the stored states
/// ending with `last` (`None`: it can): missing, untrusted (moved to
/// `quarantine/`), or the checkpoint of an interrupted restore, which
/// goes on. It must be the compression the states were sheared from: of
/// this configuration, finished, with their compression log.
fn untrusted_checkpoint(
    config: &RunConfig,
    store: &RunDir,
    last: &Snapshot,
) -> Result<Option<IntegrityEvent>> {
    let path = store.compression_path();
    let why = match Snapshot::load(&path) {
        Ok(c) if c.config.identity() != config.identity() => {
            "written by a run of another configuration".to_string()
        }
        Ok(c) if c.compression == last.compression => return Ok(None),
        Ok(c)
            if !c.compression.state.done
                && last.compression.log.starts_with(&c.compression.log) =>
        {
            return Ok(Some(IntegrityEvent::Restored {
                file: path,
                reason: "an interrupted recomputation".into(),
            }));
        }
        Ok(_) => "not the compression the stored states were sheared from".to_string(),
        Err(Error::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Some(IntegrityEvent::Restored {
                file: path,
                reason: "missing while shear states are stored".into(),
            }));
        }
        Err(e) => e.to_string(),
    };
    store.quarantine(&path, &why).map(Some)
}

/// Recomputes the compression checkpoint of the stored states ending with
/// `last` (from the trusted part of it, or from the random packing): the
/// run is deterministic, so it is the file the run wrote, and a
/// compression log other than the states' is an error. Returns false if
/// the observer stopped it.
fn restore_checkpoint(
    config: &RunConfig,
    store: &RunDir,
    last: &Snapshot,
    obs: &mut dyn Observer,
) -> Result<bool> {
    let Some(done) = compress_to_target(config, store, obs)? else {
        return Ok(false);
    };
    if done.compression != last.compression {
        return Err(Error::Store {
            path: store.compression_path(),
            message: "the recomputed compression is not the one the stored states were \
                      sheared from (was the program changed?)"
                .into(),
        });
    }
    Ok(true)
}

/// The compression from the random packing (or the trusted checkpoint) to
/// the target, checkpointed at every step; returns its last state (`None`
/// if the observer stopped it).
fn compress_to_target(
    config: &RunConfig,
    store: &RunDir,
    obs: &mut dyn Observer,
) -> Result<Option<Snapshot>> {
    let mut snap = compression_start(config, store, obs)?;
    obs.compression_start(
        snap.particles.disk_area() / snap.cell.area(),
        &config.compression,
    );
    while !snap.compression.state.done {
        let record = compression_step(config, &mut snap)?;
        snap.save(&store.compression_path())?;
        store.write_logs(&snap)?;
        if obs.compression_step(&record) == Control::Stop {
            return Ok(None);
        }
    }
    Ok(Some(snap))
}

/// The compression's starting point: the trusted checkpoint (its log
/// rewritten to match), or the relaxed random packing.
fn compression_start(
    config: &RunConfig,
    store: &RunDir,
    obs: &mut dyn Observer,
) -> Result<Snapshot> {
    let mut events = Vec::new();
    let checkpoint = store.trusted_checkpoint(config, &mut events)?;
    events.iter().for_each(|e| obs.integrity(e));
    if let Some(snap) = checkpoint {
        for log in store.write_logs(&snap)? {
            obs.integrity(&IntegrityEvent::RewroteLog(log));
        }
        return Ok(snap);
    }
    let (cell, particles) = random_packing(&config.packing)?;
    let mut sys = System::new(cell, particles, config.compression_contact(), config.skin)?;
    let report = relax(&mut sys, &config.relaxer, || "the random packing".into())?;
    let state = CompressionState {
        state: quasistatic::CompressionState::new(&config.compression.quasistatic()),
        log: Vec::new(),
    };
    Ok(Snapshot::of(
        &sys,
        config,
        Stage::Compression { step: 0 },
        &state,
        &[],
        Some(report),
    ))
}

/// One compression step from `snap` (dem-relax's
/// [`quasistatic::compression_step`] on the state rebuilt from it): keeps
/// the compressed state, or (past the target) only the step's record and
/// the halved step. Returns the step's log record.
fn compression_step(config: &RunConfig, snap: &mut Snapshot) -> Result<CompressionRecord> {
    let params = config.compression.quasistatic();
    let mut sys = snap.system()?;
    let sys_rolls = sys.params().rolling.is_some();
    let mut state = snap.compression.state;
    let measure = snap_measure(&params.target, snap);
    let step =
        quasistatic::compression_step(&mut sys, &config.relaxer, &params, &mut state, measure)
            .map_err(|e| compression_error(e, state.steps, sys_rolls))?;
    let mut log = snap.compression.log.clone();
    log.push(step.record);
    let compression = CompressionState { state, log };
    if step.record.accepted {
        *snap = Snapshot::of(
            &sys,
            config,
            Stage::Compression {
                step: step.record.step,
            },
            &compression,
            &[],
            Some(step.report),
        );
    } else {
        snap.compression = compression;
    }
    Ok(step.record)
}

/// softshear's error of a compression step that failed after `steps`
/// steps, with what to change: the relaxation's (with a hint on rolling
/// resistance when the system `rolls`), the spent step budget's, the
/// others as they are.
fn compression_error(e: CompressionError, steps: usize, rolls: bool) -> Error {
    match e {
        CompressionError::Relax {
            step,
            source: source @ RelaxError::NotConverged { .. },
        } if rolls => Error::Relax {
            stage: format!(
                "compression step {step} (with rolling resistance, which can hold loose packings that creep \
                     near jamming; compression.rolling = false, or --compress-without-rolling, \
                     compresses without it)"
            ),
            source,
        },
        CompressionError::Relax { step, source } => {
            step_error(source, || format!("compression step {step}"))
        }
        CompressionError::StepBudget { steps, target, .. } => Error::Compression {
            step: steps,
            message: format!(
                "{e}; a packing compressed to so small an overlap is barely jammed (each step needs \
                 tens of thousands of iterations and {name} jumps by orders of magnitude): use a \
                 larger target, or raise compression.max_steps",
                name = target.name(),
            ),
        },
        CompressionError::Overshoot { step, .. } => Error::Compression {
            step,
            message: e.to_string(),
        },
        e => Error::Compression {
            step: steps,
            message: e.to_string(),
        },
    }
}

/// The compressed state as shear state 0, with the shear's friction.
fn shear_state_zero(config: &RunConfig, mut snap: Snapshot) -> Result<Snapshot> {
    snap.stage = Stage::Shear { step: 0 };
    let sys = snap.system()?;
    let record = shear_record(config, &sys, 0, snap.relax.as_ref(), None);
    Ok(Snapshot::of(
        &sys,
        config,
        Stage::Shear { step: 0 },
        &snap.compression,
        &[record],
        snap.relax,
    ))
}

/// The compression's measure (⟨δ⟩ or p) of the last accepted state of
/// `snap`'s log (0 before any), as it was recorded when the state was
/// relaxed.
fn snap_measure(target: &CompressionTarget, snap: &Snapshot) -> f64 {
    snap.compression
        .log
        .iter()
        .rev()
        .find(|r| r.accepted)
        .map_or(0.0, |r| r.measure(target))
}
