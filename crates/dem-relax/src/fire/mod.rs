//! FIRE 2.0 over translations and rotations of frictional disks.
//!
//! Generalised coordinates per disk are (x, y, θ) with forces (F, T) and
//! inertia (m, m, I), by default the stiffness-scaled inertia of
//! [`FireInertia`]. One iteration, following Guénolé et al., Comput.
//! Mater. Sci. 175, 109584 (2020) and LAMMPS `min_style fire`:
//!
//! 1. power P = Σ_i (F_i·v_i + T_i ω_i);
//! 2. if P > 0 for more than N_delay steps: Δt ← min(f_inc Δt, Δt_max),
//!    α ← f_α α; if P ≤ 0: α ← α_start, Δt ← max(f_dec Δt, Δt_min)
//!    (not during the initial delay), optionally x ← x − ½Δt v, and
//!    v = ω = 0;
//! 3. semi-implicit Euler with mixing: v ← v + Δt F/m, ω ← ω + Δt T/I; if
//!    P > 0, v ← (1 − α) v + α (|v|/|F|) F (and likewise ω with T) over the
//!    combined vector; then x ← x + Δt′ v, θ ← θ + Δt′ ω, with Δt′ ≤ Δt
//!    limiting every contact point's move |v| Δt′ + R |ω| Δt′ to `max_step`;
//! 4. new forces, without dashpots (FIRE is its own dissipation); the
//!    tangential springs evolve from the displacements of every step.
//!
//! Steps 3 and 4 are one pass over the disks whenever a bound known before
//! the kick ([`KickBound`]) shows that the step limit cannot bind, which is
//! almost always: the kick and the drift then run inside the force
//! evaluation's packing pass ([`System::update_and_compute_forces`]), with
//! the same arithmetic, so the path is the same bits either way.
//!
//! Δt_max is derived from the stiffest local mode of the inertia in use:
//! Δt_max = c/ω_loc with ω_loc = 1 for the stiffness-scaled inertia (every
//! disk's local frequency, by construction), and Δt_max = c √(m_min/k_max)
//! with k_max = max(k_n, 2 k_t) for the disks' own masses (see
//! [`FireInertia`]).
//!
//! The relaxed state depends on the path because sliding is irreversible;
//! the relaxer and its parameters are part of the protocol and are recorded
//! with every run.

use std::sync::atomic::{AtomicU64, Ordering};

use dem_core::{Dashpots, ForceTotals, ParticlesMut, Real, System, Vector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::criterion::Residuals;
use crate::criterion::StopReason;
use crate::error::RelaxError;
use crate::inertia::{FireInertia, MASS_REFRESH_INTERVAL};
use crate::report::RelaxReport;

mod kick_bound;
mod passes;

pub use kick_bound::KickBound;
use kick_bound::probe;

/// How FIRE mixes the velocity towards the force direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mixing {
    /// Over the plain vector (v_x, v_y, ω) against (F_x, F_y, T), in units
    /// r̄ = 1 (measured fastest).
    Plain,
    /// In the mass metric q = (√m x, √I θ) of FIRE's inertia (see
    /// [`FireInertia`]): frame- and unit-consistent.
    MassWeighted,
    /// Translations and rotations mixed separately, each with its own
    /// |v|/|F| and |ω|/|T| ratio (HOOMD-blue's choice), one power test.
    Separate,
}

/// Parameters of FIRE 2.0. Defaults were measured on 2 000- and
/// 20 000-disk packings with the paper's contact law (see docs/).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FireParams {
    /// Convergence tolerance on both residuals (max |F|/⟨f_n⟩ and
    /// max |T|/R/⟨f_n⟩). Default 1e-8.
    pub tolerance: Real,
    /// Iteration budget. Default 1 000 000.
    pub max_iterations: usize,
    /// The inertia of FIRE's dynamics and its Δt_max rule. Default
    /// [`FireInertia::STIFFNESS`] (fewer iterations than the disks' own
    /// masses over whole protocols; docs/performance.md).
    pub inertia: FireInertia,
    /// Δt_start = ratio · Δt_max. Default 0.2.
    pub dt_start_ratio: Real,
    /// Δt_min = ratio · Δt_max. Default 0.02.
    pub dt_min_ratio: Real,
    /// N_delay: steps with P > 0 before Δt may grow and α shrink. Default 1
    /// (FIRE 2.0's 20 cost more iterations per quasi-static step: FIRE
    /// restarts several times per step and each restart waited N_delay
    /// steps at a reduced Δt; docs/performance.md).
    pub n_delay: usize,
    /// Δt growth factor f_inc. Default 1.1.
    pub f_inc: Real,
    /// Δt shrink factor f_dec on a restart. Default 0.9 (Δt is rarely the
    /// cause of a restart below the stability edge; 0.5 cost a few
    /// iterations per restart).
    pub f_dec: Real,
    /// α_start. Default 0.2 (with the stiffness-scaled inertia, larger
    /// values cost more iterations; docs/performance.md).
    pub alpha_start: Real,
    /// α shrink factor f_α. Default 0.99.
    pub f_alpha: Real,
    /// Consecutive uphill steps before giving up. Default 2000.
    pub max_uphill: usize,
    /// Half step back on P ≤ 0 (x ← x − Δt v/2 before v = 0), as FIRE 2.0
    /// is published (Guénolé et al. 2020, Algorithm 2). Default off (no
    /// measurable gain, and sliding cannot be undone anyway); kept so the
    /// published variant can be run and compared.
    pub half_step_back: bool,
    /// No Δt/α reset on P ≤ 0 during the first N_delay steps (FIRE 2.0's
    /// "initial delay"). Default on, as published.
    pub initial_delay: bool,
    /// Mixing metric. Default [`Mixing::Plain`].
    pub mixing: Mixing,
    /// Largest move of any contact point per step, in r̄. Default 0.1.
    pub max_step: Real,
    /// Absolute force floor (units k_n r̄): a state whose every force and
    /// torque/R is below it counts as relaxed even if its mean normal force
    /// is vanishing too (an unjammed packing losing its last overlaps). The
    /// floor used is never below the rounding level of overlaps,
    /// 32 ε k_n L_max ([`crate::effective_floor`]). Default 1e-14.
    pub force_floor: Real,
}

impl Default for FireParams {
    fn default() -> Self {
        FireParams {
            tolerance: 1e-8,
            max_iterations: 1_000_000,
            inertia: FireInertia::STIFFNESS,
            dt_start_ratio: 0.2,
            dt_min_ratio: 0.02,
            n_delay: 1,
            f_inc: 1.1,
            f_dec: 0.9,
            alpha_start: 0.2,
            f_alpha: 0.99,
            max_uphill: 2000,
            half_step_back: false,
            initial_delay: true,
            mixing: Mixing::Plain,
            max_step: 0.1,
            force_floor: 1e-14,
        }
    }
}

fn check(
    name: &'static str,
    value: Real,
    ok: bool,
    reason: &'static str,
) -> Result<(), RelaxError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(RelaxError::InvalidParameter {
            name,
            value,
            reason,
        })
    }
}

impl FireParams {
    /// Checks every parameter's domain.
    pub fn validate(&self) -> Result<(), RelaxError> {
        check(
            "tolerance",
            self.tolerance,
            self.tolerance > 0.0,
            "must be positive",
        )?;
        let c = self.inertia.dt_max_factor();
        check("dt_max_factor", c, c > 0.0, "must be positive")?;
        check(
            "dt_start_ratio",
            self.dt_start_ratio,
            self.dt_start_ratio > 0.0 && self.dt_start_ratio <= 1.0,
            "must be in (0, 1]",
        )?;
        check(
            "dt_min_ratio",
            self.dt_min_ratio,
            self.dt_min_ratio > 0.0 && self.dt_min_ratio <= self.dt_start_ratio,
            "must be in (0, dt_start_ratio]",
        )?;
        check("f_inc", self.f_inc, self.f_inc >= 1.0, "must be at least 1")?;
        check(
            "f_dec",
            self.f_dec,
            self.f_dec > 0.0 && self.f_dec < 1.0,
            "must be in (0, 1)",
        )?;
        check(
            "alpha_start",
            self.alpha_start,
            self.alpha_start > 0.0 && self.alpha_start < 1.0,
            "must be in (0, 1)",
        )?;
        check(
            "f_alpha",
            self.f_alpha,
            self.f_alpha > 0.0 && self.f_alpha <= 1.0,
            "must be in (0, 1]",
        )?;
        check(
            "max_step",
            self.max_step,
            self.max_step > 0.0,
            "must be positive",
        )
    }

    /// Δt_max for the disks and contact law of `sys` ([`FireInertia::dt_max`]).
    pub fn dt_max(&self, sys: &System) -> Real {
        self.inertia.dt_max(sys)
    }
}

/// The state FIRE carries between iterations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FireState {
    /// Current time step Δt.
    pub dt: Real,
    /// Largest allowed Δt.
    pub dt_max: Real,
    /// Smallest Δt the shrink may reach.
    pub dt_min: Real,
    /// Mixing parameter α.
    pub alpha: Real,
    /// Consecutive steps with P > 0.
    pub n_positive: usize,
    /// Consecutive steps with P ≤ 0.
    pub n_negative: usize,
    /// Iterations done.
    pub iteration: usize,
    /// Total restarts (steps with P ≤ 0).
    pub restarts: usize,
    /// Residuals after the last force evaluation.
    pub residuals: Residuals,
    /// Rebuild count of the neighbour list at the start.
    pub builds_at_start: u64,
    /// The absolute force floor in use ([`crate::effective_floor`]).
    pub force_floor: Real,
    /// The sums of the next iteration at the current state, computed in the
    /// residuals' pass.
    pub sums: FireSums,
    /// The masses FIRE integrates with, per disk ([`FireInertia::masses`]).
    pub mass: Vec<Real>,
    /// The moments of inertia FIRE integrates with, per disk.
    pub inertia: Vec<Real>,
    /// The number of contacts when the masses were taken.
    pub masses_contacts: usize,
    /// The iteration after which the masses were taken (0: at the start).
    pub masses_iteration: usize,
    /// What bounds the next kick's contact-point speeds ([`KickBound`]);
    /// a state stored without it bounds nothing, so its kicks run apart.
    #[serde(default)]
    pub kick_bound: KickBound,
}

/// The sums over the disks that a FIRE iteration starts from, taken at the
/// current state in the pass that measures the residuals (in a fixed order,
/// so the same bits on any pool); m and I are FIRE's masses
/// ([`FireState::mass`], [`FireState::inertia`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FireSums {
    /// The power P = Σ (F·v + T ω): downhill while positive.
    pub power: Real,
    /// Σ |v|².
    pub velocity_sq: Real,
    /// Σ |F|².
    pub force_sq: Real,
    /// Σ ω².
    pub omega_sq: Real,
    /// Σ T².
    pub torque_sq: Real,
    /// Σ (m |v|² + I ω²), the velocity in the mass metric (taken only for
    /// [`Mixing::MassWeighted`], 0 otherwise).
    pub weighted_velocity_sq: Real,
    /// Σ (|F|²/m + T²/I), the force in the mass metric (taken only for
    /// [`Mixing::MassWeighted`], 0 otherwise).
    pub weighted_force_sq: Real,
}

impl FireSums {
    /// Number of sums.
    const COUNT: usize = 7;

    /// The terms of disk `i` (force `f`, torque `t`, velocity `v`, angular
    /// velocity `w`, FIRE's mass `m` and inertia `inr`), in the order of
    /// [`FireSums::from_totals`]; the mass-metric terms are 0 unless
    /// `mass_weighted`.
    #[inline(always)]
    fn terms(
        f: Vector,
        t: Real,
        v: Vector,
        w: Real,
        m: Real,
        inr: Real,
        mass_weighted: bool,
    ) -> [Real; Self::COUNT] {
        let (weighted_v, weighted_f) = if mass_weighted {
            (
                m * v.length_squared() + inr * w * w,
                f.length_squared() / m + t * t / inr,
            )
        } else {
            (0.0, 0.0)
        };
        [
            f.dot(v) + t * w,
            v.length_squared(),
            f.length_squared(),
            w * w,
            t * t,
            weighted_v,
            weighted_f,
        ]
    }

    /// The sums of the terms of [`FireSums::terms`], named.
    fn from_totals(
        [
            power,
            velocity_sq,
            force_sq,
            omega_sq,
            torque_sq,
            weighted_velocity_sq,
            weighted_force_sq,
        ]: [Real; Self::COUNT],
    ) -> FireSums {
        FireSums {
            power,
            velocity_sq,
            force_sq,
            omega_sq,
            torque_sq,
            weighted_velocity_sq,
            weighted_force_sq,
        }
    }
}

/// The velocity mixing of one FIRE step: v ← keep v + force_gain F (or F/m
/// in the mass metric), ω ← keep ω + torque_gain T (or T/I).
#[derive(Debug, Clone, Copy)]
struct MixCoefficients {
    keep: Real,
    force_gain: Real,
    torque_gain: Real,
}

impl MixCoefficients {
    /// No mixing (the step after a restart).
    const NONE: MixCoefficients = MixCoefficients {
        keep: 1.0,
        force_gain: 0.0,
        torque_gain: 0.0,
    };
}

/// The FIRE 2.0 relaxer, shaped like an argmin solver:
/// [`Fire::init`], [`Fire::next_iter`], [`Fire::terminate`], driven by
/// [`Fire::relax`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Fire {
    /// Its parameters.
    pub params: FireParams,
}

impl Fire {
    /// FIRE with the given parameters.
    pub fn new(params: FireParams) -> Result<Fire, RelaxError> {
        params.validate()?;
        Ok(Fire { params })
    }

    /// Starts a relaxation: disks at rest, forces evaluated.
    pub fn init(&self, sys: &mut System) -> Result<FireState, RelaxError> {
        self.params.validate()?;
        sys.particles_mut().stop();
        let totals = sys.compute_forces(Dashpots::Off)?;
        let (mass, inertia) = self.params.inertia.masses(sys);
        let (residuals, sums) =
            passes::measure(sys, &totals, &mass, &inertia, self.mass_weighted());
        let dt_max = self.params.dt_max(sys);
        let kick_bound = KickBound::at_rest(&mass, &inertia, sys.particles().max_radius());
        Ok(FireState {
            dt: self.params.dt_start_ratio * dt_max,
            dt_max,
            dt_min: self.params.dt_min_ratio * dt_max,
            alpha: self.params.alpha_start,
            n_positive: 0,
            n_negative: 0,
            iteration: 0,
            restarts: 0,
            residuals,
            builds_at_start: sys.neighbors().builds(),
            force_floor: crate::criterion::effective_floor(sys, self.params.force_floor),
            sums,
            mass,
            inertia,
            masses_contacts: totals.contacts,
            masses_iteration: 0,
            kick_bound,
        })
    }

    /// Why to stop now, if the criterion is met.
    pub fn terminate(&self, state: &FireState) -> Option<StopReason> {
        state
            .residuals
            .criterion(self.params.tolerance, state.force_floor)
    }

    /// One FIRE 2.0 iteration. `state` must come from [`Fire::init`] or the
    /// previous iteration on the same, otherwise unmodified system (its
    /// [`KickBound`] holds the last kick's speeds and the radii): it
    /// carries the sums FIRE measured there with the residuals (a system of
    /// another size is [`RelaxError::StateMismatch`]).
    ///
    /// The steps, in order: the power test (Δt and α grow while downhill, a
    /// restart stops the disks otherwise), the kick with velocity mixing,
    /// the drift limited to `max_step` and the new forces, the masses
    /// retaken if the contacts changed, and the sums of the next iteration.
    pub fn next_iter(&self, sys: &mut System, state: &mut FireState) -> Result<(), RelaxError> {
        if state.mass.len() != sys.particles().len() {
            return Err(RelaxError::StateMismatch {
                state_disks: state.mass.len(),
                system_disks: sys.particles().len(),
            });
        }
        let downhill = state.sums.power > 0.0;
        let mix = if downhill {
            self.speed_up(state);
            self.mix_coefficients(state)
        } else {
            self.restart(sys, state)?;
            MixCoefficients::NONE
        };
        let bound =
            state
                .kick_bound
                .speed_after(state.dt, mix, &state.residuals, self.mass_weighted());
        // Half the limit: a margin far beyond the bound's rounding.
        let fuse = bound * state.dt <= 0.5 * self.params.max_step && !probe::separate_forced();
        let (totals, vmax) = if fuse {
            probe::fused();
            self.kick_drift_and_evaluate(sys, state, mix)?
        } else {
            let vmax = self.kick_and_mix(sys, state, mix);
            probe::separate(bound, vmax, state.dt);
            let dt = self.limited_step(state.dt, vmax);
            // The drift runs inside the packing pass of the evaluation.
            (sys.drift_and_compute_forces(dt, Dashpots::Off)?, vmax)
        };
        state.kick_bound.speed = vmax;
        state.iteration += 1;
        self.refresh_masses(sys, state, &totals);
        (state.residuals, state.sums) = passes::measure(
            sys,
            &totals,
            &state.mass,
            &state.inertia,
            self.mass_weighted(),
        );
        Ok(())
    }

    /// A downhill step (P > 0): after N_delay of them in a row Δt grows
    /// towards Δt_max and α shrinks.
    fn speed_up(&self, state: &mut FireState) {
        let p = &self.params;
        state.n_positive += 1;
        state.n_negative = 0;
        if state.n_positive > p.n_delay {
            state.dt = (state.dt * p.f_inc).min(state.dt_max);
            state.alpha *= p.f_alpha;
        }
    }

    /// An uphill step (P ≤ 0): a restart, which resets α and shrinks Δt
    /// (not during the initial delay), optionally steps half back, and stops
    /// every disk. Too many uphill steps in a row are [`RelaxError::Stuck`].
    fn restart(&self, sys: &mut System, state: &mut FireState) -> Result<(), RelaxError> {
        let p = &self.params;
        state.n_positive = 0;
        state.n_negative += 1;
        state.restarts += 1;
        if state.n_negative > p.max_uphill {
            return Err(RelaxError::Stuck {
                uphill: state.n_negative,
                report: self.report(sys, state, StopReason::Stuck),
            });
        }
        if !(p.initial_delay && state.iteration < p.n_delay) {
            state.alpha = p.alpha_start;
            if state.dt * p.f_dec >= state.dt_min {
                state.dt *= p.f_dec;
            }
        }
        let back = 0.5 * state.dt;
        let q = sys.particles_mut().view_mut();
        for i in 0..q.pos.len() {
            if p.half_step_back {
                q.pos[i] -= back * q.vel[i];
                q.theta[i] -= back * q.omega[i];
            }
            q.vel[i] = Vector::ZERO;
            q.omega[i] = 0.0;
        }
        state.kick_bound.speed = 0.0;
        Ok(())
    }

    /// The mixing of a downhill step with the current α, in the metric of
    /// [`FireParams::mixing`].
    fn mix_coefficients(&self, state: &FireState) -> MixCoefficients {
        let ratio = |num: Real, den: Real| {
            if den > 1e-300 {
                (num / den).sqrt()
            } else {
                0.0
            }
        };
        let s = &state.sums;
        let a = state.alpha;
        let (force_gain, torque_gain) = match self.params.mixing {
            Mixing::Plain => {
                let r = ratio(s.velocity_sq + s.omega_sq, s.force_sq + s.torque_sq);
                (a * r, a * r)
            }
            Mixing::MassWeighted => {
                let r = ratio(s.weighted_velocity_sq, s.weighted_force_sq);
                (a * r, a * r)
            }
            Mixing::Separate => (
                a * ratio(s.velocity_sq, s.force_sq),
                a * ratio(s.omega_sq, s.torque_sq),
            ),
        };
        MixCoefficients {
            keep: 1.0 - a,
            force_gain,
            torque_gain,
        }
    }

    /// The kick v ← v + Δt F/m, ω ← ω + Δt T/I with the mixing `mix`,
    /// element-wise (deterministic in parallel); returns the largest
    /// contact-point speed |v| + R |ω|, from the same pass.
    fn kick_and_mix(&self, sys: &mut System, state: &FireState, mix: MixCoefficients) -> Real {
        let q = sys.particles_mut().view_mut();
        let kick = passes::Kick {
            force: q.force,
            torque: q.torque,
            radius: q.radius,
            mass: &state.mass,
            inertia: &state.inertia,
            dt: state.dt,
            mix,
            mass_weighted: self.mass_weighted(),
        };
        let n = q.vel.len();
        if dem_core::reduce::splits(n) {
            // (The separate kick, when the step limit may bind.) One piece
            // per thread (a multiple of four disks): rayon hands the calling
            // thread the first, as dem-core's segmented passes do, so each
            // thread kicks the disks it packs and evaluates.
            let piece = n.div_ceil(4 * rayon::current_num_threads()) * 4;
            q.vel
                .par_chunks_mut(piece)
                .zip(q.omega.par_chunks_mut(piece))
                .enumerate()
                .map(|(c, (v, w))| kick.chunk(c * piece, v, w))
                .reduce(|| 0.0, Real::max)
        } else {
            kick.chunk(0, q.vel, q.omega)
        }
    }

    /// The kick, the drift by the full Δt (the step limit cannot bind:
    /// [`KickBound`]) and the new forces, the kick and the drift run chunk
    /// by chunk inside the evaluation's packing pass: the arithmetic of
    /// [`Fire::kick_and_mix`] followed by the drift, in one pass over the
    /// disks instead of two. Returns the totals and the kick's largest
    /// contact-point speed.
    fn kick_drift_and_evaluate(
        &self,
        sys: &mut System,
        state: &FireState,
        mix: MixCoefficients,
    ) -> Result<(ForceTotals, Real), RelaxError> {
        let (mass, inertia, dt) = (&state.mass, &state.inertia, state.dt);
        let mass_weighted = self.mass_weighted();
        // Speeds are ≥ 0, whose bits order as the numbers do: the maximum
        // over the runs is the same in any order.
        let vmax = AtomicU64::new(0);
        let update = |first: usize, q: &mut ParticlesMut<'_>| {
            let run = first..first + q.len();
            let kick = passes::Kick {
                force: q.force,
                torque: q.torque,
                radius: q.radius,
                mass: &mass[run.clone()],
                inertia: &inertia[run],
                dt,
                mix,
                mass_weighted,
            };
            let speed = kick.chunk(0, q.vel, q.omega);
            q.drift(dt);
            vmax.fetch_max(speed.to_bits(), Ordering::Relaxed);
        };
        let totals = sys.update_and_compute_forces(Some(&update), Dashpots::Off)?;
        Ok((totals, Real::from_bits(vmax.into_inner())))
    }

    /// Whether the mixing uses the mass metric.
    fn mass_weighted(&self) -> bool {
        self.params.mixing == Mixing::MassWeighted
    }

    /// The drift's time step: Δt, shortened so that no contact point moves
    /// by more than `max_step` at the largest contact-point speed `vmax`.
    fn limited_step(&self, dt: Real, vmax: Real) -> Real {
        let max_step = self.params.max_step;
        if vmax * dt > max_step {
            max_step / vmax
        } else {
            dt
        }
    }

    /// Retakes the stiffness-scaled masses when the contacts changed: a disk
    /// that gained springs must not stay light for them. At most every
    /// [`MASS_REFRESH_INTERVAL`] iterations: taking them costs a pass over
    /// the list, and the contact count flickers.
    fn refresh_masses(&self, sys: &System, state: &mut FireState, totals: &ForceTotals) {
        let p = &self.params;
        if matches!(p.inertia, FireInertia::Stiffness { .. })
            && totals.contacts != state.masses_contacts
            && state.iteration >= state.masses_iteration + MASS_REFRESH_INTERVAL
        {
            (state.mass, state.inertia) = p.inertia.masses(sys);
            state.kick_bound.retake_masses(&state.mass, &state.inertia);
            (state.masses_contacts, state.masses_iteration) = (totals.contacts, state.iteration);
        }
    }

    fn report(&self, sys: &System, state: &FireState, reason: StopReason) -> RelaxReport {
        RelaxReport {
            iterations: state.iteration,
            residuals: state.residuals,
            tolerance: self.params.tolerance,
            reason,
            restarts: state.restarts,
            rebuilds: sys.neighbors().builds() - state.builds_at_start,
        }
    }

    /// Relaxes `sys` to the criterion, leaving it at rest. Non-convergence
    /// within the budget is [`RelaxError::NotConverged`] with the report.
    pub fn relax(&self, sys: &mut System) -> Result<RelaxReport, RelaxError> {
        let mut state = self.init(sys)?;
        loop {
            if let Some(reason) = self.terminate(&state) {
                sys.particles_mut().stop();
                return Ok(self.report(sys, &state, reason));
            }
            if state.iteration >= self.params.max_iterations {
                sys.particles_mut().stop();
                return Err(RelaxError::NotConverged {
                    report: self.report(sys, &state, StopReason::IterationBudget),
                });
            }
            self.next_iter(sys, &mut state)?;
        }
    }
}
