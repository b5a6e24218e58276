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
//! Δt_max is derived from the stiffest local mode of the inertia in use:
//! Δt_max = c/ω_loc with ω_loc = 1 for the stiffness-scaled inertia (every
//! disk's local frequency, by construction), and Δt_max = c √(m_min/k_max)
//! with k_max = max(k_n, 2 k_t) for the disks' own masses (see
//! [`FireInertia`]).
//!
//! The relaxed state depends on the path because sliding is irreversible;
//! the relaxer and its parameters are part of the protocol and are recorded
//! with every run.

use dem_core::reduce::fixed_order_sum_max;
use dem_core::{Dashpots, ForceTotals, Real, System, Vector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{FireInertia, MASS_REFRESH_INTERVAL, RelaxError, RelaxReport, Residuals, StopReason};

/// Disks per chunk of the element-wise passes.
const PASS_CHUNK: usize = 4096;

/// Whether an element-wise pass over `n` disks is worth splitting.
fn parallel(n: usize) -> bool {
    n >= 2 * PASS_CHUNK && rayon::current_num_threads() > 1
}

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
    /// [`FireInertia::STIFFNESS`] (10–27 % fewer iterations than the
    /// disks' own masses over whole protocols).
    pub inertia: FireInertia,
    /// Δt_start = ratio · Δt_max. Default 0.2.
    pub dt_start_ratio: Real,
    /// Δt_min = ratio · Δt_max. Default 0.02.
    pub dt_min_ratio: Real,
    /// N_delay: steps with P > 0 before Δt may grow and α shrink. Default 1
    /// (FIRE 2.0's 20 cost 3–10 % more iterations per quasi-static step at
    /// 2 000 and 20 000 disks: FIRE restarts 4–8 times per step and each
    /// restart waited N_delay steps at a reduced Δt).
    pub n_delay: usize,
    /// Δt growth factor f_inc. Default 1.1.
    pub f_inc: Real,
    /// Δt shrink factor f_dec on a restart. Default 0.9 (Δt is rarely the
    /// cause of a restart below the stability edge; 0.5 cost a few
    /// iterations per restart).
    pub f_dec: Real,
    /// α_start. Default 0.2 (with the stiffness-scaled inertia; 0.25 and
    /// 0.3 cost 5–20 % more iterations).
    pub alpha_start: Real,
    /// α shrink factor f_α. Default 0.99.
    pub f_alpha: Real,
    /// Consecutive uphill steps before giving up. Default 2000.
    pub max_uphill: usize,
    /// Half step back on P ≤ 0. Default off (no measurable gain, and
    /// sliding cannot be undone anyway).
    pub half_step_back: bool,
    /// No Δt/α reset during the first N_delay steps. Default on.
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
    /// residuals' pass: Σ(F·v + Tω), Σ|v|², Σ|F|², Σω², ΣT², Σ(m|v|² + Iω²),
    /// Σ(|F|²/m + T²/I), with FIRE's masses m and I ([`FireState::mass`]).
    pub sums: [Real; 7],
    /// The masses FIRE integrates with, per disk ([`FireInertia::masses`]).
    pub mass: Vec<Real>,
    /// The moments of inertia FIRE integrates with, per disk.
    pub inertia: Vec<Real>,
    /// The number of contacts when the masses were taken.
    pub masses_contacts: usize,
    /// The iteration after which the masses were taken (0: at the start).
    pub masses_iteration: usize,
}

/// The FIRE 2.0 relaxer, shaped like an argmin solver:
/// [`Fire::init`], [`Fire::next_iter`], [`Fire::terminate`], driven by
/// [`Fire::relax`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Fire {
    /// Its parameters.
    pub params: FireParams,
}

/// The residuals of the forces just evaluated and FIRE's sums for the next
/// iteration with masses `m` and moments of inertia `inr`, in one pass over
/// the disks.
fn measure(sys: &System, totals: &ForceTotals, m: &[Real], inr: &[Real]) -> (Residuals, [Real; 7]) {
    let q = sys.particles();
    let (f, t, v, w) = (
        q.forces(),
        q.torques(),
        q.velocities(),
        q.angular_velocities(),
    );
    let residual_terms = crate::criterion::maxima_terms(q);
    let (sums, maxima) = fixed_order_sum_max(q.len(), |i| {
        (
            [
                f[i].dot(v[i]) + t[i] * w[i],
                v[i].length_squared(),
                f[i].length_squared(),
                w[i] * w[i],
                t[i] * t[i],
                m[i] * v[i].length_squared() + inr[i] * w[i] * w[i],
                f[i].length_squared() / m[i] + t[i] * t[i] / inr[i],
            ],
            residual_terms(i),
        )
    });
    (Residuals::from_squared_maxima(totals, maxima), sums)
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
        let (residuals, sums) = measure(sys, &totals, &mass, &inertia);
        let dt_max = self.params.dt_max(sys);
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
            force_floor: crate::effective_floor(sys, self.params.force_floor),
            sums,
            mass,
            inertia,
            masses_contacts: totals.contacts,
            masses_iteration: 0,
        })
    }

    /// Why to stop now, if the criterion is met.
    pub fn terminate(&self, state: &FireState) -> Option<StopReason> {
        state
            .residuals
            .criterion(self.params.tolerance, state.force_floor)
    }

    /// One FIRE 2.0 iteration. `state` must come from [`Fire::init`] or the
    /// previous iteration on the same, otherwise unmodified system: it
    /// carries the sums FIRE measured there with the residuals (a system of
    /// another size is [`RelaxError::StateMismatch`]).
    pub fn next_iter(&self, sys: &mut System, state: &mut FireState) -> Result<(), RelaxError> {
        if state.mass.len() != sys.particles().len() {
            return Err(RelaxError::StateMismatch {
                state_disks: state.mass.len(),
                system_disks: sys.particles().len(),
            });
        }
        let p = &self.params;
        let mass_weighted = p.mixing == Mixing::MassWeighted;
        let [power, v2, f2, w2, t2, mv2, fm2] = state.sums;
        let mix = power > 0.0;
        if mix {
            state.n_positive += 1;
            state.n_negative = 0;
            if state.n_positive > p.n_delay {
                state.dt = (state.dt * p.f_inc).min(state.dt_max);
                state.alpha *= p.f_alpha;
            }
        } else {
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
        }
        let dt = state.dt;
        // Mixing v ← c₁ v + c_v F (or F/m), ω ← c₁ ω + c_ω T (or T/I).
        let ratio = |num: Real, den: Real| {
            if den > 1e-300 {
                (num / den).sqrt()
            } else {
                0.0
            }
        };
        let (c1, cv, cw) = if mix {
            let a = state.alpha;
            match p.mixing {
                Mixing::Plain => {
                    let r = ratio(v2 + w2, f2 + t2);
                    (1.0 - a, a * r, a * r)
                }
                Mixing::MassWeighted => {
                    let r = ratio(mv2, fm2);
                    (1.0 - a, a * r, a * r)
                }
                Mixing::Separate => (1.0 - a, a * ratio(v2, f2), a * ratio(w2, t2)),
            }
        } else {
            (1.0, 0.0, 0.0)
        };
        let q = sys.particles_mut().view_mut();
        let (force, torque, radius) = (q.force, q.torque, q.radius);
        let (mass, inertia) = (&state.mass[..], &state.inertia[..]);
        // Kick and mix, element-wise (deterministic in parallel); the largest
        // contact-point speed comes out of the same pass.
        let kick = |c: usize, vel: &mut [Vector], omega: &mut [Real]| {
            let mut vmax: Real = 0.0;
            for (k, (v, w)) in vel.iter_mut().zip(omega.iter_mut()).enumerate() {
                let i = c * PASS_CHUNK + k;
                let (f, t, m, inr) = (force[i], torque[i], mass[i], inertia[i]);
                let mut vn = *v + dt * f / m;
                let mut wn = *w + dt * t / inr;
                if mass_weighted {
                    vn = c1 * vn + cv * f / m;
                    wn = c1 * wn + cw * t / inr;
                } else {
                    vn = c1 * vn + cv * f;
                    wn = c1 * wn + cw * t;
                }
                *v = vn;
                *w = wn;
                vmax = vmax.max(vn.length() + radius[i] * wn.abs());
            }
            vmax
        };
        let vmax = if parallel(q.pos.len()) {
            q.vel
                .par_chunks_mut(PASS_CHUNK)
                .zip(q.omega.par_chunks_mut(PASS_CHUNK))
                .enumerate()
                .map(|(c, (v, w))| kick(c, v, w))
                .reduce(|| 0.0, Real::max)
        } else {
            q.vel
                .chunks_mut(PASS_CHUNK)
                .zip(q.omega.chunks_mut(PASS_CHUNK))
                .enumerate()
                .map(|(c, (v, w))| kick(c, v, w))
                .fold(0.0, Real::max)
        };
        let dtx = if vmax * dt > p.max_step {
            p.max_step / vmax
        } else {
            dt
        };
        // The drift runs inside the packing pass of the evaluation.
        let totals = sys.drift_and_compute_forces(dtx, Dashpots::Off)?;
        // Stiffness-scaled masses follow the contacts (a disk that gained
        // springs must not stay light for them), at most every
        // MASS_REFRESH_INTERVAL iterations (taking them costs a pass over the
        // list, and the contact count flickers).
        state.iteration += 1;
        if matches!(p.inertia, FireInertia::Stiffness { .. })
            && totals.contacts != state.masses_contacts
            && state.iteration >= state.masses_iteration + MASS_REFRESH_INTERVAL
        {
            (state.mass, state.inertia) = p.inertia.masses(sys);
            (state.masses_contacts, state.masses_iteration) = (totals.contacts, state.iteration);
        }
        (state.residuals, state.sums) = measure(sys, &totals, &state.mass, &state.inertia);
        Ok(())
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
