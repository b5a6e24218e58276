//! `run` and `analyse`: the protocol from Python.
//!
//! The protocol runs on a thread of its own (inside a rayon pool of
//! `threads` threads) while the calling thread, with the GIL released,
//! waits for its events. Every event (a compression step, a stored state)
//! is handed to the Python progress callback on the calling thread, which
//! then checks for signals: Ctrl-C (or an exception raised by the callback)
//! makes the observer stop the run after the state just stored
//! ([`Control::Stop`]), and the exception is raised once the run has
//! returned and released its lock. The states stored so far stay; the same
//! call resumes from them and produces what an uninterrupted run produces.

use std::sync::mpsc;
use std::time::Duration;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use softshear::store::audit::IntegrityEvent;
use softshear::store::{CompressionRecord, ShearRecord};
use softshear::{AnalysisOptions, CompressionParams, Control, Observer, RunConfig};

use crate::errors::{config_error, conversion_error, run_error, stat_error};

/// What the run reports, owned so that it crosses to the calling thread.
enum Event {
    CompressionStart {
        phi: f64,
        target: f64,
        target_name: &'static str,
    },
    CompressionStep(CompressionRecord),
    ShearStart {
        done: usize,
        total: usize,
    },
    ShearState(ShearRecord),
    Integrity(String),
}

/// The observer on the run's thread: sends every event and waits for the
/// calling thread's answer.
struct Relay {
    events: mpsc::Sender<Event>,
    answers: mpsc::Receiver<Control>,
}

impl Relay {
    fn ask(&mut self, event: Event) -> Control {
        if self.events.send(event).is_err() {
            return Control::Stop;
        }
        self.answers.recv().unwrap_or(Control::Stop)
    }
}

impl Observer for Relay {
    fn compression_start(&mut self, phi: f64, compression: &CompressionParams) {
        self.ask(Event::CompressionStart {
            phi,
            target: compression.target(),
            target_name: compression.target_name(),
        });
    }
    fn compression_step(&mut self, record: &CompressionRecord) -> Control {
        self.ask(Event::CompressionStep(*record))
    }
    fn shear_start(&mut self, done: usize, total: usize) {
        self.ask(Event::ShearStart { done, total });
    }
    fn shear_state(&mut self, record: &ShearRecord) -> Control {
        self.ask(Event::ShearState(*record))
    }
    fn integrity(&mut self, event: &IntegrityEvent) {
        self.ask(Event::Integrity(event.to_string()));
    }
}

/// The event as the dict the progress callback receives.
fn event_dict<'py>(py: Python<'py>, event: &Event) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let record = |d: &Bound<'py, PyDict>, value: Bound<'py, PyAny>| -> PyResult<()> {
        if let Ok(fields) = value.cast::<PyDict>() {
            d.update(fields.as_mapping())?;
        }
        Ok(())
    };
    match event {
        Event::CompressionStart {
            phi,
            target,
            target_name,
        } => {
            d.set_item("event", "compression_start")?;
            d.set_item("packing_fraction", phi)?;
            d.set_item("target", target)?;
            d.set_item("target_name", target_name)?;
        }
        Event::CompressionStep(r) => {
            d.set_item("event", "compression_step")?;
            record(&d, pythonize::pythonize(py, r)?)?;
        }
        Event::ShearStart { done, total } => {
            d.set_item("event", "shear_start")?;
            d.set_item("done", done)?;
            d.set_item("total", total)?;
        }
        Event::ShearState(r) => {
            d.set_item("event", "shear_state")?;
            record(&d, pythonize::pythonize(py, r)?)?;
        }
        Event::Integrity(message) => {
            d.set_item("event", "integrity")?;
            d.set_item("message", message)?;
        }
    }
    Ok(d)
}

/// Hands `event` to `progress` and checks for signals; the first
/// exception is kept in `pending`, which stops the run.
fn deliver(
    py: Python<'_>,
    progress: Option<&Py<PyAny>>,
    event: &Event,
    pending: &mut Option<PyErr>,
) {
    if pending.is_some() {
        return;
    }
    let result = (|| -> PyResult<()> {
        if let Some(cb) = progress {
            cb.call1(py, (event_dict(py, event)?,))?;
        }
        py.check_signals()
    })();
    if let Err(e) = result {
        *pending = Some(e);
    }
}

/// The configuration from JSON text (a dict, sent by the Python layer) or
/// a file.
fn config_of(text: Option<&str>, path: Option<&std::path::Path>) -> softshear::Result<RunConfig> {
    match (text, path) {
        (Some(text), _) => RunConfig::from_text(text, "config.json"),
        (None, Some(path)) => RunConfig::from_file(path),
        (None, None) => Ok(RunConfig::default()),
    }
}

/// The analysis options with the estimator `estimator` (`None`: the
/// default's).
fn analysis_options(estimator: Option<&str>) -> PyResult<AnalysisOptions> {
    let mut options = AnalysisOptions::default();
    if let Some(e) = estimator {
        options.ab_estimator = e.parse().map_err(stat_error)?;
    }
    Ok(options)
}

/// Runs (or resumes) the protocol of `config_json` (or of the file
/// `config_path`, or the defaults) into `out`, then, unless it was
/// interrupted and with `analyse`, analyses it and writes the tables,
/// figures and report. Returns `(states stored, analysed)`.
#[pyfunction]
#[pyo3(signature = (out, config_json=None, config_path=None, progress=None, threads=0, analyse=true, estimator=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    out: std::path::PathBuf,
    config_json: Option<String>,
    config_path: Option<std::path::PathBuf>,
    progress: Option<Py<PyAny>>,
    threads: usize,
    analyse: bool,
    estimator: Option<String>,
) -> PyResult<(usize, bool)> {
    let config = config_of(config_json.as_deref(), config_path.as_deref()).map_err(config_error)?;
    let options = analysis_options(estimator.as_deref())?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(conversion_error)?;
    let mut pending: Option<PyErr> = None;
    let outcome = py.detach(|| {
        let (event_tx, event_rx) = mpsc::channel();
        let (answer_tx, answer_rx) = mpsc::channel();
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let mut relay = Relay {
                    events: event_tx,
                    answers: answer_rx,
                };
                pool.install(|| softshear::run(&config, &out, &mut relay))
            });
            loop {
                match event_rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(event) => {
                        Python::attach(|py| deliver(py, progress.as_ref(), &event, &mut pending));
                        let answer = if pending.is_some() {
                            Control::Stop
                        } else {
                            Control::Continue
                        };
                        if answer_tx.send(answer).is_err() {
                            break;
                        }
                    }
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        // Ctrl-C while a step relaxes: noticed now, acted on
                        // at the next stored state.
                        if pending.is_none() {
                            Python::attach(|py| {
                                if let Err(e) = py.check_signals() {
                                    pending = Some(e);
                                }
                            });
                        }
                    }
                    Err(mpsc::RecvTimeoutError::Disconnected) => break,
                }
            }
            worker.join()
        })
    });
    let states = match outcome {
        Ok(result) => result,
        Err(panic) => std::panic::resume_unwind(panic),
    };
    if let Some(e) = pending {
        return Err(e);
    }
    let states = states.map_err(run_error)?;
    if !analyse {
        return Ok((states, false));
    }
    py.detach(|| pool.install(|| softshear::analyse_and_write(&out, &options)))
        .map_err(run_error)?;
    Ok((states, true))
}

/// Analyses the run in `path` under its lock and writes the tables,
/// figures and report (`softshear run --analyse-only`); returns the
/// summary (`analysis/summary.json`) as a dict.
#[pyfunction]
#[pyo3(signature = (path, estimator=None, threads=0))]
fn analyse<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    estimator: Option<String>,
    threads: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let options = analysis_options(estimator.as_deref())?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(conversion_error)?;
    let summary = py
        .detach(|| {
            pool.install(|| softshear::analyse_and_write(&path, &options))
                .map(|a| softshear::tables::summary(&a))
        })
        .map_err(run_error)?;
    Ok(pythonize::pythonize(py, &summary)?)
}

/// The configuration of `config_json` (or of the file `config_path`, or
/// the defaults), validated and with every default filled in, as JSON.
#[pyfunction]
#[pyo3(signature = (config_json=None, config_path=None))]
fn resolve_config(
    config_json: Option<String>,
    config_path: Option<std::path::PathBuf>,
) -> PyResult<String> {
    let config = config_of(config_json.as_deref(), config_path.as_deref()).map_err(config_error)?;
    serde_json::to_string(&config).map_err(conversion_error)
}

/// The analysis's defaults (`softshear::AnalysisOptions`) with its
/// angular binning (`offset`: the first edge, radians) as a dict.
#[pyfunction]
fn analysis_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let options = AnalysisOptions::default();
    let d = pythonize::pythonize(py, &options)?;
    let binning = options.angular_binning();
    d.set_item("angular_offset", binning.offset)?;
    Ok(d)
}

/// Adds `run`, `analyse`, `resolve_config` and `analysis_defaults`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(analyse, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_config, m)?)?;
    m.add_function(wrap_pyfunction!(analysis_defaults, m)?)?;
    Ok(())
}
