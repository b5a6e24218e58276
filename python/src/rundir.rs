//! `open_run`: a run directory and its stored states as numpy arrays.
//!
//! A state is read by [`RunDir::load_state`] (its checksum and stage
//! checked) and evaluated by [`softshear::export::evaluated_state`], so its
//! arrays are those `softshear export` writes. The run is checked as for an
//! analysis when it is opened ([`RunDir::checked_series`]).

use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use softshear::RunConfig;
use softshear::dem_core::System;
use softshear::dem_core::observables::{ContactRecord, StateSummary};
use softshear::store::{RunDir, ShearRecord, Snapshot};

use crate::arrays::{Array, rows, vec1, vec2};
use crate::errors::{conversion_error, run_error};

/// The analysis's joint-fit input: `f`, `alpha` and the clusters.
type JointInput<'py> = (
    Array<'py>,
    Array<'py>,
    Option<Bound<'py, numpy::PyArray1<u32>>>,
);

/// A run directory opened for reading (`softshear.open_run`).
#[pyclass(module = "softshear._native", frozen)]
pub struct NativeRun {
    dir: RunDir,
    steps: Vec<usize>,
    config: RunConfig,
    log: Vec<ShearRecord>,
}

/// What one stored state holds, evaluated (no Python types: built without
/// the GIL, in parallel for many states).
struct StateData {
    step: usize,
    gamma: f64,
    sys: System,
    contacts: Vec<ContactRecord>,
    summary: StateSummary,
    record: Option<ShearRecord>,
}

impl StateData {
    fn of(snap: &Snapshot) -> softshear::Result<StateData> {
        let state = softshear::export::evaluated_state(snap)?;
        Ok(StateData {
            step: snap.stage.step(),
            gamma: snap.gamma,
            sys: state.system,
            contacts: state.contacts,
            summary: state.summary,
            record: snap.shear_log.last().copied(),
        })
    }

    /// The state as a dict of scalars and arrays.
    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let d = PyDict::new(py);
        let cell = self.sys.cell();
        let m = cell.matrix();
        d.set_item("step", self.step)?;
        d.set_item("gamma", self.gamma)?;
        d.set_item(
            "cell",
            rows(py, vec![m.x_axis.x, m.y_axis.x, m.x_axis.y, m.y_axis.y], 2)?,
        )?;
        let p = self.sys.particles();
        d.set_item("positions", vec2(py, p.positions())?)?;
        d.set_item("radii", vec1(py, p.radii().to_vec()))?;
        d.set_item("angles", vec1(py, p.angles().to_vec()))?;
        d.set_item("velocities", vec2(py, p.velocities())?)?;
        d.set_item(
            "angular_velocities",
            vec1(py, p.angular_velocities().to_vec()),
        )?;
        d.set_item("forces", vec2(py, p.forces())?)?;
        d.set_item("torques", vec1(py, p.torques().to_vec()))?;
        let c = &self.contacts;
        let col = |f: fn(&ContactRecord) -> f64| c.iter().map(f).collect::<Vec<f64>>();
        let contacts = PyDict::new(py);
        contacts.set_item("i", vec1(py, c.iter().map(|r| r.i).collect::<Vec<u32>>()))?;
        contacts.set_item("j", vec1(py, c.iter().map(|r| r.j).collect::<Vec<u32>>()))?;
        contacts.set_item(
            "image",
            rows(
                py,
                c.iter()
                    .flat_map(|r| [r.image.x, r.image.y])
                    .collect::<Vec<i32>>(),
                2,
            )?,
        )?;
        contacts.set_item("f_n", vec1(py, col(|r| r.fn_)))?;
        contacts.set_item("f_t", vec1(py, col(|r| r.ft)))?;
        contacts.set_item("alpha", vec1(py, col(|r| r.alpha)))?;
        let branch: Vec<_> = c.iter().map(|r| r.branch).collect();
        contacts.set_item("branch", vec2(py, &branch)?)?;
        contacts.set_item("overlap", vec1(py, col(|r| r.overlap)))?;
        contacts.set_item("xi", vec1(py, col(|r| r.xi)))?;
        contacts.set_item(
            "sliding",
            vec1(py, c.iter().map(|r| r.sliding).collect::<Vec<bool>>()),
        )?;
        contacts.set_item("xi_roll", vec1(py, col(|r| r.xi_roll)))?;
        contacts.set_item("rolling_torque", vec1(py, col(|r| r.rolling_torque)))?;
        d.set_item("contacts", contacts)?;
        d.set_item("summary", pythonize::pythonize(py, &self.summary)?)?;
        d.set_item("record", pythonize::pythonize(py, &self.record)?)?;
        Ok(d)
    }
}

#[pymethods]
impl NativeRun {
    /// The run directory.
    #[getter]
    fn root(&self) -> String {
        self.dir.root().display().to_string()
    }

    /// Number of stored shear states.
    fn __len__(&self) -> usize {
        self.steps.len()
    }

    /// The configuration the states were made with, as JSON (the format
    /// of `config.json`).
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.config).map_err(conversion_error)
    }

    /// The shear log (one record per stored state, from the last state:
    /// the states are the truth, `shear.csv` is derived from them), as a
    /// list of dicts.
    fn shear_log<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.log)?)
    }

    /// State `step`, loaded and checked, as a dict of arrays.
    fn load<'py>(&self, py: Python<'py>, step: usize) -> PyResult<Bound<'py, PyDict>> {
        let data = py
            .detach(|| self.dir.load_state(step).and_then(|s| StateData::of(&s)))
            .map_err(run_error)?;
        data.into_dict(py)
    }

    /// Every stored state, loaded in parallel, as dicts of arrays.
    fn load_all<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let data: Vec<StateData> = py
            .detach(|| {
                self.steps
                    .par_iter()
                    .map(|&k| self.dir.load_state(k).and_then(|s| StateData::of(&s)))
                    .collect::<softshear::Result<Vec<_>>>()
            })
            .map_err(run_error)?;
        data.into_iter().map(|s| s.into_dict(py)).collect()
    }

    /// The input of the analysis's joint fits of state `step`
    /// ([`softshear::StateContacts::joint_input`]): `f_n/⟨f_n⟩`, the
    /// orientations α′ from the compression direction folded into [0, π),
    /// and the spatial block of every contact on a `blocks × blocks` grid
    /// (`None` for `blocks = 0`).
    fn joint_input<'py>(
        &self,
        py: Python<'py>,
        step: usize,
        blocks: usize,
    ) -> PyResult<JointInput<'py>> {
        let input = py
            .detach(|| {
                let snap = self.dir.load_state(step)?;
                softshear::StateContacts::of_snapshot(&snap)?.joint_input(blocks)
            })
            .map_err(run_error)?;
        Ok((
            vec1(py, input.f),
            vec1(py, input.alpha),
            input.clusters.map(|c| vec1(py, c)),
        ))
    }
}

/// Opens the run in `path`: checks its states as an analysis does (states
/// 0 … k without gaps, of one configuration) and reads the last state for
/// the configuration and the shear log (its checksum checked).
#[pyfunction]
fn open_run(py: Python<'_>, path: std::path::PathBuf) -> PyResult<NativeRun> {
    py.detach(|| {
        let dir = RunDir::new(path);
        let steps = dir.checked_series()?;
        let last = dir.load_state(steps.len() - 1)?;
        Ok(NativeRun {
            dir,
            steps,
            config: last.config,
            log: last.shear_log,
        })
    })
    .map_err(run_error)
}

/// Adds `open_run` and its class.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NativeRun>()?;
    m.add_function(wrap_pyfunction!(open_run, m)?)?;
    Ok(())
}
