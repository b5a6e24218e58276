//! The contact law's equations, written once.
//!
//! Every function here is generic over [`Num`], which is either one contact
//! ([`Real`], the scalar law of `scalar.rs`) or four contacts in SIMD lanes
//! (`wide::f64x4`, the force kernel's form in `lanes.rs`). A function is
//! the IEEE operations of its equation in a fixed order; both forms run the
//! same operations lane by lane, so they give the same bits, and a change of
//! the physics is an edit here only. Branches are [`Num::select_or`]s: the
//! scalar form branches (computing only the side it takes), the lanes form
//! computes both sides and blends.
//!
//! Rust never contracts a·b + c into a fused multiply-add by itself, and
//! nothing here asks for one (which would change the bits).

use std::ops::{Add, BitAnd, Div, Mul, Sub};

use super::params::ContactParams;
use crate::math::Real;

/// What the equations compute with: one number or four SIMD lanes, with
/// IEEE arithmetic (no fused multiply-add) and lane-wise comparisons.
pub(crate) trait Num:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// The outcome of a comparison (a `bool`, or a lane mask).
    type Mask: Copy + BitAnd<Output = Self::Mask>;
    /// Zero in every lane.
    const ZERO: Self;
    /// `x` in every lane.
    fn splat(x: Real) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// √x (IEEE, correctly rounded).
    fn sqrt(self) -> Self;
    /// max(x, y) as `f64::max` (the other operand when one is NaN).
    fn max(self, other: Self) -> Self;
    /// The magnitude of `self` with the sign of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// self < other.
    fn less_than(self, other: Self) -> Self::Mask;
    /// self > other.
    fn greater_than(self, other: Self) -> Self::Mask;
    /// self ≤ other.
    fn at_most(self, other: Self) -> Self::Mask;
    /// `if_true` where `mask` holds, `if_false()` elsewhere; the scalar
    /// form computes `if_false()` only when it is taken (a branch), the
    /// lanes form always (a blend).
    fn select_or(mask: Self::Mask, if_true: Self, if_false: impl FnOnce() -> Self) -> Self;
    /// `self` where `keep` holds, `s.atan2(c)` elsewhere (atan2 is computed
    /// only where needed: it is rare and costly).
    fn or_atan2(self, keep: Self::Mask, s: Self, c: Self) -> Self;
}

/// The geometry of a touching pair (see [`super::ContactGeometry`], its
/// scalar and public form).
#[derive(Clone, Copy)]
pub(crate) struct Geometry<T> {
    /// Unit normal n = r_ij/d.
    pub(crate) nx: T,
    pub(crate) ny: T,
    /// Centre distance d.
    pub(crate) distance: T,
    /// Overlap δ = R_i + R_j − d.
    pub(crate) overlap: T,
    /// Lever arms ρ_i = R_i − δ/2 and ρ_j = R_j − δ/2.
    pub(crate) lever_i: T,
    pub(crate) lever_j: T,
    /// Reduced radius R* = R_i R_j/(R_i + R_j) (only the Hertz–Mindlin law
    /// reads it; the kernel of the linear law never computes it).
    pub(crate) reduced_radius: T,
}

/// The geometry of a pair at separation (r_x, r_y) = r_i − r_j with
/// distance d = |r|, its inverse 1/d and radii R_i, R_j.
#[inline(always)]
pub(crate) fn geometry<T: Num>(
    rx: T,
    ry: T,
    distance: T,
    inv_distance: T,
    ri: T,
    rj: T,
) -> Geometry<T> {
    let sum = ri + rj;
    let overlap = sum - distance;
    let half = T::splat(0.5);
    Geometry {
        nx: rx * inv_distance,
        ny: ry * inv_distance,
        distance,
        overlap,
        lever_i: ri - half * overlap,
        lever_j: rj - half * overlap,
        reduced_radius: ri * rj / sum,
    }
}

/// The stiffnesses of a contact as the force equations use them: k_n s and
/// −k_t s, with the law's stiffness factor s (`ContactLaw`): 1 without
/// `HERTZ` (the parameters themselves, no arithmetic), a = √(R* δ) with.
#[derive(Clone, Copy)]
pub(crate) struct Stiffness<T> {
    pub(crate) kn: T,
    pub(crate) neg_kt: T,
    /// s itself (1 without `HERTZ`).
    pub(crate) factor: T,
}

/// The [`Stiffness`] of the contact of geometry `g`.
#[inline(always)]
pub(crate) fn stiffness<T: Num, const HERTZ: bool>(
    p: &ContactParams,
    g: &Geometry<T>,
) -> Stiffness<T> {
    let (kn, neg_kt) = (T::splat(p.kn), T::splat(-p.kt()));
    if HERTZ {
        let a = (g.reduced_radius * g.overlap).sqrt();
        Stiffness {
            kn: kn * a,
            neg_kt: neg_kt * a,
            factor: a,
        }
    } else {
        Stiffness {
            kn,
            neg_kt,
            factor: T::splat(1.0),
        }
    }
}

/// Largest |sin Δφ| for which [`turn_angle`] takes the arcsine series
/// (with cos Δφ > 0); consecutive evaluations turn a contact far less.
const SERIES_MAX_SINE: Real = 1e-2;

/// asin s = s + s³/6 + 3s⁵/40 + 5s⁷/112 for |s| < [`SERIES_MAX_SINE`]; the
/// next term is below 1e-17·s there.
#[inline(always)]
fn arcsine_series<T: Num>(s: T) -> T {
    let s2 = s * s;
    let tail = T::splat(1.0 / 6.0) + s2 * (T::splat(3.0 / 40.0) + s2 * T::splat(5.0 / 112.0));
    s * (T::splat(1.0) + s2 * tail)
}

/// The signed angle from the unit vector a to the unit vector b: the
/// arcsine series of sin = a × b for the small turns of consecutive
/// evaluations (no division), atan2 for the rare others.
#[inline(always)]
pub(crate) fn turn_angle<T: Num>(ax: T, ay: T, bx: T, by: T) -> T {
    let s = ax * by - ay * bx;
    let c = ax * bx + ay * by;
    let series = arcsine_series(s);
    let small = c.greater_than(T::ZERO) & s.abs().less_than(T::splat(SERIES_MAX_SINE));
    series.or_atan2(small, s, c)
}

/// The spring increment Δξ = d Δφ − (ρ_i Δθ_i + ρ_j Δθ_j) of a contact whose
/// normal turned by `angle` = Δφ while the disks turned by Δθ_i, Δθ_j (see
/// [`super::spring_increment`]).
#[inline(always)]
pub(crate) fn spring_increment<T: Num>(g: &Geometry<T>, angle: T, dthi: T, dthj: T) -> T {
    g.distance * angle - (g.lever_i * dthi + g.lever_j * dthj)
}

/// The relative velocities (v_n, v_t) at the contact point of disks with
/// relative velocity v_ij = (v_x, v_y) and angular velocities ω_i, ω_j:
/// v_n = v_ij·n, v_t = v_ij·t − (ρ_i ω_i + ρ_j ω_j) with t = (−n_y, n_x),
/// v_ij·t written v_y n_x − v_x n_y (the same bits as (−v_x n_y) + v_y n_x).
#[inline(always)]
pub(crate) fn relative_velocities<T: Num>(g: &Geometry<T>, vx: T, vy: T, wi: T, wj: T) -> (T, T) {
    let vn = vx * g.nx + vy * g.ny;
    let vt = (vy * g.nx - vx * g.ny) - (g.lever_i * wi + g.lever_j * wj);
    (vn, vt)
}

/// The normal force f_n = k_n s δ − γ_n m_eff v_n (positive = repulsive;
/// `k` holds k_n s).
#[inline(always)]
pub(crate) fn normal_force<T: Num>(
    p: &ContactParams,
    k: &Stiffness<T>,
    overlap: T,
    vn: T,
    meff: T,
) -> T {
    k.kn * overlap - T::splat(p.gamma_n) * meff * vn
}

/// The tangential force of a law with friction (k_t > 0, μ > 0): the trial
/// force f_t = −k_t s ξ − γ_t m_eff v_t (`k` holds −k_t s), capped at
/// μ max(f_n, 0) (Coulomb). A contact that slides has its spring reset to
/// ξ = −(f_t + γ_t m_eff v_t)/(k_t s), written
/// (f_t + γ_t m_eff v_t)/(−k_t s), the same bits (division is
/// sign-symmetric). Returns f_t and whether the contact sticks.
#[inline(always)]
pub(crate) fn tangential_force<T: Num>(
    p: &ContactParams,
    k: &Stiffness<T>,
    fn_: T,
    vt: T,
    meff: T,
    xi: &mut T,
) -> (T, T::Mask) {
    let damp_t = T::splat(p.gamma_t) * meff * vt;
    let trial = k.neg_kt * *xi - damp_t;
    let cap = T::splat(p.mu) * fn_.max(T::ZERO);
    let stick = trial.abs().at_most(cap);
    let ft = T::select_or(stick, trial, || cap.copysign(trial));
    // Where the contact slides f_t is the capped force.
    *xi = T::select_or(stick, *xi, || (ft + damp_t) / k.neg_kt);
    (ft, stick)
}

/// The rolling resistance of a contact (`RollingResistance`, which `p`
/// has) of stiffness factor `k.factor`: the spring `xi_r` (as the caller
/// loaded it: the stored ξ_r plus [`rolling_increment`], 0 for a new
/// contact), its force
/// f_r = −k_r s ξ_r capped at μ_r max(f_n, 0) with the spring reset to
/// f_r/(−k_r s) where the cap holds (the tangential spring's rule); returns
/// the rolling torque M = R* f_r on i (−M on j).
#[inline(always)]
pub(crate) fn rolling_torque<T: Num>(
    p: &ContactParams,
    g: &Geometry<T>,
    k: &Stiffness<T>,
    fn_: T,
    xi_r: &mut T,
) -> T {
    let mu_r = p.rolling.map_or(0.0, |r| r.mu_r);
    // −k_r s; s = 1 exactly for the linear law (x · 1 = x in IEEE).
    let neg_kr = T::splat(-p.kr()) * k.factor;
    let trial = neg_kr * *xi_r;
    let cap = T::splat(mu_r) * fn_.max(T::ZERO);
    let stick = trial.abs().at_most(cap);
    let fr = T::select_or(stick, trial, || cap.copysign(trial));
    *xi_r = T::select_or(stick, *xi_r, || fr / neg_kr);
    g.reduced_radius * fr
}

/// The rolling spring's increment R* (Δθ_i − Δθ_j) since the last
/// evaluation.
#[inline(always)]
pub(crate) fn rolling_increment<T: Num>(g: &Geometry<T>, dthi: T, dthj: T) -> T {
    g.reduced_radius * (dthi - dthj)
}

/// The force on i, F_ij = f_n n + f_t t with t = (−n_y, n_x), as
/// (f_n n_x − f_t n_y, f_n n_y + f_t n_x) (the same bits as adding
/// f_t (−n_y)).
#[inline(always)]
pub(crate) fn force_on_i<T: Num>(fn_: T, ft: T, nx: T, ny: T) -> (T, T) {
    (fn_ * nx - ft * ny, fn_ * ny + ft * nx)
}

/// How the disks of a touching pair move: the relative velocity v_ij, the
/// angular velocities, and the rotations since the last evaluation.
#[derive(Clone, Copy)]
pub(crate) struct PairMotion<T> {
    pub(crate) vx: T,
    pub(crate) vy: T,
    pub(crate) wi: T,
    pub(crate) wj: T,
    pub(crate) dthi: T,
    pub(crate) dthj: T,
}

/// What the law gives for a touching pair: the new normal, the spring ξ,
/// f_n, the force on i and the negated torques ρ_i f_t = −T_i and
/// ρ_j f_t = −T_j.
#[derive(Clone, Copy)]
pub(crate) struct ContactResult<T> {
    pub(crate) nx: T,
    pub(crate) ny: T,
    pub(crate) xi: T,
    pub(crate) fn_: T,
    pub(crate) fx: T,
    pub(crate) fy: T,
    pub(crate) torque_i: T,
    pub(crate) torque_j: T,
    /// The rolling spring ξ_r (0 without rolling resistance).
    pub(crate) xi_r: T,
}

/// The whole law for a touching pair of geometry `g` (see [`geometry`]),
/// as the force kernel runs it: the spring increment from the normal
/// (`prev_nx`, `prev_ny`) of the last evaluation and the rotations, the
/// spring `spring(Δξ)` (the stored ξ plus Δξ for a continuing contact, 0
/// for a new one: the history is the kernel's), the relative velocities
/// (with `DAMPED` only; without, the dashpot terms are those of v = 0 and
/// m_eff = 0), the forces (with `FRICTION` = `!p.is_frictionless()`;
/// without, f_t = 0 and ξ = 0) and the torques, with the stiffness factor
/// of the Hertz–Mindlin law with `HERTZ` (`p.law` is not read: the caller
/// chose), and with `p.rolling` the rolling spring `rolling(Δξ_r)` (loaded
/// like the tangential one) and its torque. `meff` is called only with
/// `DAMPED`.
#[inline(always)]
pub(crate) fn touching_pair<T: Num, const DAMPED: bool, const FRICTION: bool, const HERTZ: bool>(
    p: &ContactParams,
    g: &Geometry<T>,
    motion: &PairMotion<T>,
    (prev_nx, prev_ny): (T, T),
    spring: impl FnOnce(T) -> T,
    rolling: impl FnOnce(T) -> T,
    meff: impl FnOnce() -> T,
) -> ContactResult<T> {
    let angle = turn_angle(prev_nx, prev_ny, g.nx, g.ny);
    let mut xi = spring(spring_increment(g, angle, motion.dthi, motion.dthj));
    let (vn, vt, m) = if DAMPED {
        let (vn, vt) = relative_velocities(g, motion.vx, motion.vy, motion.wi, motion.wj);
        (vn, vt, meff())
    } else {
        (T::ZERO, T::ZERO, T::ZERO)
    };
    let k = stiffness::<T, HERTZ>(p, g);
    let fn_ = normal_force(p, &k, g.overlap, vn, m);
    let ft = if FRICTION {
        tangential_force(p, &k, fn_, vt, m, &mut xi).0
    } else {
        xi = T::ZERO;
        T::ZERO
    };
    let (fx, fy) = force_on_i(fn_, ft, g.nx, g.ny);
    let (mut torque_i, mut torque_j) = (g.lever_i * ft, g.lever_j * ft);
    let mut xi_r = T::ZERO;
    if p.rolling.is_some() {
        xi_r = rolling(rolling_increment(g, motion.dthi, motion.dthj));
        let m = rolling_torque(p, g, &k, fn_, &mut xi_r);
        // The negated torques: −T_i = ρ_i f_t − M, −T_j = ρ_j f_t + M.
        (torque_i, torque_j) = (torque_i - m, torque_j + m);
    }
    ContactResult {
        nx: g.nx,
        ny: g.ny,
        xi,
        fn_,
        fx,
        fy,
        torque_i,
        torque_j,
        xi_r,
    }
}
