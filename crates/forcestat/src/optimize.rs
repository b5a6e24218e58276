//! Thin wrapper around argmin: L-BFGS with a Moré–Thuente line search on an
//! objective that returns cost and analytic gradient together, with a
//! Nelder–Mead fallback, plus a finite-difference Hessian of the gradient
//! for parameter covariances.

use argmin::core::{CostFunction, Error, Executor, Gradient, State, TerminationReason};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::neldermead::NelderMead;
use argmin::solver::quasinewton::LBFGS;
use std::cell::RefCell;

/// Objective: returns the cost and writes the gradient.
pub(crate) trait Objective {
    fn eval(&self, x: &[f64], grad: &mut [f64]) -> f64;
}

/// The cost the line search sees where the objective is not finite: far
/// above any real cost, far below overflow in the line search's cubic
/// interpolation.
const NON_FINITE_COST: f64 = 1e100;

/// L-BFGS restarts before the Nelder–Mead fallback.
const LBFGS_RESTARTS: usize = 3;

/// Below a gradient of `STALL_FACTOR × tolerance × max(1, |cost|)` the
/// search stops (reported as not converged when above 10 × the
/// tolerance); above, L-BFGS is restarted and then Nelder–Mead tried.
const STALL_FACTOR: f64 = 50.0;

/// Last evaluation `(x, cost, gradient)`: argmin asks for cost and
/// gradient separately at the same point.
type LastEval = RefCell<Option<(Vec<f64>, f64, Vec<f64>)>>;

struct Cached<'a, O: Objective> {
    obj: &'a O,
    last: LastEval,
}

impl<O: Objective> Cached<'_, O> {
    fn get(&self, x: &[f64]) -> (f64, Vec<f64>) {
        if let Some((lx, c, g)) = self.last.borrow().as_ref()
            && lx.as_slice() == x
        {
            return (*c, g.clone());
        }
        let mut g = vec![0.0; x.len()];
        let c = self.obj.eval(x, &mut g);
        // Non-finite values make the line search back off instead of failing:
        // a large but finite cost (f64::MAX would overflow in the Moré–Thuente
        // interpolation, which then gives up and leaves the fit to Nelder–Mead).
        let c = if c.is_finite() { c } else { NON_FINITE_COST };
        if g.iter().any(|v| !v.is_finite()) {
            g.iter_mut().for_each(|v| *v = 0.0);
        }
        *self.last.borrow_mut() = Some((x.to_vec(), c, g.clone()));
        (c, g)
    }
}

impl<O: Objective> CostFunction for Cached<'_, O> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, Error> {
        Ok(self.get(p).0)
    }
}

impl<O: Objective> Gradient for Cached<'_, O> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, p: &Vec<f64>) -> Result<Vec<f64>, Error> {
        Ok(self.get(p).1)
    }
}

/// Outcome of a minimisation.
pub(crate) struct Minimum {
    pub x: Vec<f64>,
    pub cost: f64,
    pub iterations: u64,
    pub converged: bool,
    pub reason: String,
}

fn grad_norm<O: Objective>(obj: &O, x: &[f64]) -> f64 {
    let mut g = vec![0.0; x.len()];
    obj.eval(x, &mut g);
    g.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// L-BFGS from `start`: best point, cost, iterations, termination text.
fn run_lbfgs<O: Objective>(
    obj: &O,
    start: Vec<f64>,
    max_iters: u64,
    grad_tol: f64,
) -> Option<(Vec<f64>, f64, u64, String)> {
    let problem = Cached {
        obj,
        last: RefCell::new(None),
    };
    let solver = LBFGS::new(MoreThuenteLineSearch::new(), 7)
        .with_tolerance_grad(grad_tol)
        .ok()?
        .with_tolerance_cost(1e-14)
        .ok()?;
    let res = Executor::new(problem, solver)
        .configure(|s| s.param(start).max_iters(max_iters))
        .run()
        .ok()?;
    let st = res.state();
    let reason = st
        .get_termination_reason()
        .map(TerminationReason::text)
        .unwrap_or("unknown")
        .to_string();
    Some((
        st.get_best_param()?.clone(),
        st.get_best_cost(),
        st.get_iter(),
        reason,
    ))
}

/// Minimises `obj` from `x0` by L-BFGS alone (for warm-started or costly
/// objectives where a Nelder–Mead fallback would cost more than it saves).
pub(crate) fn minimise_lbfgs<O: Objective>(
    obj: &O,
    x0: Vec<f64>,
    max_iters: u64,
    grad_tol: f64,
) -> Minimum {
    let mut g = vec![0.0; x0.len()];
    let c0 = obj.eval(&x0, &mut g);
    let (x, cost, iterations, reason) = match run_lbfgs(obj, x0.clone(), max_iters, grad_tol) {
        Some((x, c, it, r)) if c <= c0 || !c0.is_finite() => (x, c, it, r),
        Some((_, _, it, r)) => (x0, c0, it, r),
        None => (x0, c0, 0, "L-BFGS could not start".into()),
    };
    Minimum {
        converged: grad_norm(obj, &x) <= 10.0 * grad_tol,
        x,
        cost,
        iterations,
        reason,
    }
}

/// Minimises `obj` from `x0`: L-BFGS, restarted from its best point while
/// that lowers the cost and the gradient is far above the tolerance, then
/// Nelder–Mead (and L-BFGS again) if it still is.
pub(crate) fn minimise<O: Objective>(
    obj: &O,
    x0: Vec<f64>,
    max_iters: u64,
    grad_tol: f64,
) -> Minimum {
    let run_lbfgs = |start: Vec<f64>| run_lbfgs(obj, start, max_iters, grad_tol);
    let mut total_iters = 0;
    let mut best = (x0.clone(), {
        let mut g = vec![0.0; x0.len()];
        obj.eval(&x0, &mut g)
    });
    let mut reason = String::from("not started");
    if let Some((x, c, it, r)) = run_lbfgs(x0.clone()) {
        total_iters += it;
        reason = r;
        if c <= best.1 || !best.1.is_finite() {
            best = (x, c);
        }
    }
    let tol_ok = |x: &[f64]| grad_norm(obj, x) <= 10.0 * grad_tol;
    // A gradient within STALL_FACTOR of the tolerance, relative to the
    // cost's magnitude, is the objective's own precision (its quadrature
    // nodes move with the parameters, an error that scales with the cost):
    // neither a restart nor Nelder–Mead improves on it.
    let stalled =
        |x: &[f64], cost: f64| grad_norm(obj, x) <= STALL_FACTOR * grad_tol * cost.abs().max(1.0);
    // Above it, an L-BFGS stopped early (its curvature pairs spoilt by a
    // flat, curved valley) usually goes on from its best point with a
    // fresh memory.
    for _ in 0..LBFGS_RESTARTS {
        if stalled(&best.0, best.1) {
            break;
        }
        let Some((x, c, it, r)) = run_lbfgs(best.0.clone()) else {
            break;
        };
        total_iters += it;
        if c >= best.1 {
            break;
        }
        best = (x, c);
        reason = format!("L-BFGS restarted: {r}");
    }
    // Nelder–Mead is slow but robust to poor starts.
    if !stalled(&best.0, best.1) {
        // Then polish again.
        let n = best.0.len();
        let mut simplex = vec![best.0.clone()];
        for i in 0..n {
            let mut v = best.0.clone();
            v[i] += 0.1 * (1.0 + v[i].abs());
            simplex.push(v);
        }
        let problem = Cached {
            obj,
            last: RefCell::new(None),
        };
        if let Ok(nm) = NelderMead::new(simplex).with_sd_tolerance(1e-10)
            && let Ok(res) = Executor::new(problem, nm)
                .configure(|s| s.max_iters(50 * max_iters))
                .run()
        {
            total_iters += res.state().get_iter();
            if let Some(p) = res.state().get_best_param()
                && res.state().get_best_cost() < best.1
            {
                best = (p.clone(), res.state().get_best_cost());
                reason = "Nelder-Mead fallback".into();
            }
        }
        if let Some((x, c, it, r)) = run_lbfgs(best.0.clone()) {
            total_iters += it;
            if c <= best.1 {
                best = (x, c);
                reason = format!("Nelder-Mead then L-BFGS: {r}");
            }
        }
    }
    let converged = tol_ok(&best.0);
    Minimum {
        x: best.0,
        cost: best.1,
        iterations: total_iters,
        converged,
        reason,
    }
}

/// Symmetric Hessian by central differences of the analytic gradient.
pub(crate) fn hessian<O: Objective>(obj: &O, x: &[f64]) -> Vec<Vec<f64>> {
    let n = x.len();
    let mut h = vec![vec![0.0; n]; n];
    let mut gp = vec![0.0; n];
    let mut gm = vec![0.0; n];
    for j in 0..n {
        let step = 1e-5 * (1.0 + x[j].abs());
        let mut xp = x.to_vec();
        let mut xm = x.to_vec();
        xp[j] += step;
        xm[j] -= step;
        obj.eval(&xp, &mut gp);
        obj.eval(&xm, &mut gm);
        for i in 0..n {
            h[i][j] = (gp[i] - gm[i]) / (2.0 * step);
        }
    }
    for i in 0..n {
        for j in 0..i {
            let m = 0.5 * (h[i][j] + h[j][i]);
            h[i][j] = m;
            h[j][i] = m;
        }
    }
    h
}
