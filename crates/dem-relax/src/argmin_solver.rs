//! FIRE as a real `argmin::core::Solver`, so argmin's executor, observers and
//! checkpointing can drive a relaxation.
//!
//! The problem is the [`System`] itself (relaxed in place), the state an
//! `IterState` whose cost is the larger of the two residuals,
//! max(max|F|, max|T|/R)/⟨f_n⟩. The solver stops with
//! `TerminationReason::SolverConverged` when [`Fire::terminate`] says so.
//! argmin's own error type appears only in this trait implementation, not in
//! softshear's APIs.
//!
//! ```
//! use argmin::core::{Executor, State, TerminationReason, TerminationStatus};
//! use dem_box::Cell;
//! use dem_core::{ContactParams, Particles, System, Vector};
//! use dem_relax::{FireParams, FireSolver};
//! // Three disks pushed together in a row: FIRE separates them to balance.
//! let p = Particles::new(
//!     vec![Vector::new(4.0, 5.0), Vector::new(5.9, 5.0), Vector::new(7.8, 5.1)],
//!     vec![1.0; 3],
//! ).unwrap();
//! let sys = System::new(Cell::square(30.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
//! let res = Executor::new(sys, FireSolver::new(FireParams::default()).unwrap())
//!     .configure(|s| s.max_iters(100_000))
//!     .run()
//!     .unwrap();
//! // Three disks in free space end apart: no contacts, relaxed by definition.
//! assert_eq!(
//!     res.state().get_termination_status(),
//!     &TerminationStatus::Terminated(TerminationReason::SolverConverged)
//! );
//! assert!(res.problem.problem.unwrap().neighbors().touching() == 0);
//! ```

use argmin::core::{
    Error as ArgminError, IterState, KV, Problem, Solver, TerminationReason, TerminationStatus,
};
use dem_core::System;

use crate::error::RelaxError;
use crate::fire::{Fire, FireParams, FireState};

/// argmin state of [`FireSolver`]: only the cost (the residual) is used.
pub type FireIterState = IterState<(), (), (), (), (), f64>;

/// FIRE 2.0 wrapped as an argmin solver on a [`System`].
#[derive(Debug, Clone)]
pub struct FireSolver {
    fire: Fire,
    state: Option<FireState>,
}

impl FireSolver {
    /// A solver with the given FIRE parameters.
    pub fn new(params: FireParams) -> Result<FireSolver, RelaxError> {
        Ok(FireSolver {
            fire: Fire::new(params)?,
            state: None,
        })
    }

    /// FIRE's own state (Δt, α, restarts, residuals) after the last iteration.
    pub fn fire_state(&self) -> Option<&FireState> {
        self.state.as_ref()
    }
}

fn system(problem: &mut Problem<System>) -> Result<&mut System, ArgminError> {
    problem
        .problem
        .as_mut()
        .ok_or_else(|| ArgminError::msg("FireSolver: the problem holds no system"))
}

fn cost(st: &FireState) -> f64 {
    st.residuals.force.max(st.residuals.torque)
}

impl Solver<System, FireIterState> for FireSolver {
    fn name(&self) -> &str {
        "FIRE 2.0 with rotations"
    }

    fn init(
        &mut self,
        problem: &mut Problem<System>,
        state: FireIterState,
    ) -> Result<(FireIterState, Option<KV>), ArgminError> {
        let st = self.fire.init(system(problem)?)?;
        let c = cost(&st);
        self.state = Some(st);
        Ok((state.cost(c), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<System>,
        state: FireIterState,
    ) -> Result<(FireIterState, Option<KV>), ArgminError> {
        let sys = system(problem)?;
        let st = self
            .state
            .as_mut()
            .ok_or_else(|| ArgminError::msg("FireSolver: next_iter before init"))?;
        self.fire.next_iter(sys, st)?;
        let kv = argmin::kv!("dt" => st.dt; "alpha" => st.alpha; "restarts" => st.restarts as u64;);
        Ok((state.cost(cost(st)), Some(kv)))
    }

    fn terminate(&mut self, _state: &FireIterState) -> TerminationStatus {
        match self.state.as_ref().and_then(|st| self.fire.terminate(st)) {
            Some(_) => TerminationStatus::Terminated(TerminationReason::SolverConverged),
            None => TerminationStatus::NotTerminated,
        }
    }
}
