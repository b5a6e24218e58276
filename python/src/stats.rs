//! forcestat's estimators on numpy arrays. Inputs are checked by forcestat
//! (a [`ContactSet`] for contact data; each estimator its own arguments);
//! results are forcestat's serde types converted to dicts (`pythonize`),
//! which the Python layer wraps in typed objects. The GIL is released
//! while an estimator runs.

use forcestat::anisotropy::{fourier_anisotropies, stress_ratio_check, tensor_anisotropies};
use forcestat::bessel::BesselForm;
use forcestat::fit_bin::{
    AngularBinFit, AngularFitOptions, BinFitOptions, fit_angular_bins_slices, fit_stretched_exp,
};
use forcestat::fit_joint::{JointEstimator, JointFitOptions, JointSample, fit_joint_sample};
use forcestat::fourier_fit::{BinParameter, fit_bin_parameter};
use forcestat::histogram::{AngularBinning, Binning, angle_histogram, histogram, joint_histogram};
use forcestat::joint::JointParams;
use forcestat::sample::ContactSet;
use forcestat::tanh_fit::fit_tanh;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Serialize;

use crate::arrays::{Array, pairs, slice, vec1};
use crate::errors::stat_error;

/// A forcestat result as a Python object.
fn out<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    Ok(pythonize::pythonize(py, value)?)
}

/// A Python value as a forcestat type (a dict this module returned, or
/// one written by hand with the same keys).
fn from_py<T: serde::de::DeserializeOwned>(what: &str, value: &Bound<'_, PyAny>) -> PyResult<T> {
    pythonize::depythonize(value).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// The contact sample of the arrays (checked by [`ContactSet::from_slices`]
/// and [`ContactSet::with_branch_vectors`]).
fn contact_set(
    f_n: &[f64],
    f_t: &[f64],
    alpha: &[f64],
    branch: Option<&PyReadonlyArray2<'_, f64>>,
) -> PyResult<ContactSet> {
    let set = ContactSet::from_slices(f_n, f_t, alpha).map_err(stat_error)?;
    match branch {
        Some(b) => set
            .with_branch_vectors(&pairs("branch", b)?)
            .map_err(stat_error),
        None => Ok(set),
    }
}

/// The binning of a force axis.
fn binning(min: f64, max: f64, bins: usize, log: bool) -> Binning {
    if log {
        Binning::Logarithmic { min, max, bins }
    } else {
        Binning::Linear { min, max, bins }
    }
}

/// `f_n/⟨f_n⟩` and `|f_t|/⟨|f_t|⟩` of a contact sample
/// ([`ContactSet::normalised_f_n`], [`ContactSet::normalised_abs_f_t`]).
#[pyfunction]
fn normalised_forces<'py>(
    py: Python<'py>,
    f_n: PyReadonlyArray1<'py, f64>,
    f_t: PyReadonlyArray1<'py, f64>,
    alpha: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Array<'py>, Array<'py>)> {
    let (a, b, c) = (
        slice("f_n", &f_n)?,
        slice("f_t", &f_t)?,
        slice("alpha", &alpha)?,
    );
    let (f, t) = py
        .detach(|| {
            let set = ContactSet::from_slices(a, b, c)?;
            Ok((set.normalised_f_n()?, set.normalised_abs_f_t()?))
        })
        .map_err(stat_error)?;
    Ok((vec1(py, f), vec1(py, t)))
}

/// Angles folded into [0, π) ([`forcestat::sample::fold_angle`]).
#[pyfunction]
fn fold_angles<'py>(
    py: Python<'py>,
    alpha: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let a = slice("alpha", &alpha)?;
    Ok(vec1(
        py,
        a.iter()
            .map(|&x| forcestat::sample::fold_angle(x))
            .collect(),
    ))
}

/// A density histogram with multinomial errors ([`histogram`]).
#[pyfunction]
#[pyo3(name = "histogram")]
#[pyo3(signature = (values, min, max, bins, log=false))]
fn histogram_py<'py>(
    py: Python<'py>,
    values: PyReadonlyArray1<'py, f64>,
    min: f64,
    max: f64,
    bins: usize,
    log: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let v = slice("values", &values)?;
    let h = py
        .detach(|| histogram(v, &binning(min, max, bins, log)))
        .map_err(stat_error)?;
    out(py, &h)
}

/// P(α) on `bins` bins of [0, π) from `offset` ([`angle_histogram`]).
#[pyfunction]
#[pyo3(name = "angle_histogram")]
#[pyo3(signature = (alpha, bins=12, offset=0.0))]
fn angle_histogram_py<'py>(
    py: Python<'py>,
    alpha: PyReadonlyArray1<'py, f64>,
    bins: usize,
    offset: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let a = slice("alpha", &alpha)?;
    let h = py
        .detach(|| angle_histogram(a, &AngularBinning { bins, offset }))
        .map_err(stat_error)?;
    out(py, &h)
}

/// Joint and conditional P(f, α) ([`joint_histogram`]).
#[pyfunction]
#[pyo3(name = "joint_histogram")]
#[pyo3(signature = (f, alpha, min, max, force_bins, angular_bins=12, offset=0.0, log=false))]
#[allow(clippy::too_many_arguments)]
fn joint_histogram_py<'py>(
    py: Python<'py>,
    f: PyReadonlyArray1<'py, f64>,
    alpha: PyReadonlyArray1<'py, f64>,
    min: f64,
    max: f64,
    force_bins: usize,
    angular_bins: usize,
    offset: f64,
    log: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let (f, a) = (slice("f", &f)?, slice("alpha", &alpha)?);
    let angular = AngularBinning {
        bins: angular_bins,
        offset,
    };
    let h = py
        .detach(|| joint_histogram(f, a, &binning(min, max, force_bins, log), &angular))
        .map_err(stat_error)?;
    out(py, &h)
}

/// The Fourier anisotropies a, a_n, a_t with free phases
/// ([`fourier_anisotropies`]).
#[pyfunction]
#[pyo3(name = "fourier_anisotropies")]
fn fourier_anisotropies_py<'py>(
    py: Python<'py>,
    f_n: PyReadonlyArray1<'py, f64>,
    f_t: PyReadonlyArray1<'py, f64>,
    alpha: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let set = contact_set(
        slice("f_n", &f_n)?,
        slice("f_t", &f_t)?,
        slice("alpha", &alpha)?,
        None,
    )?;
    let a = py
        .detach(|| fourier_anisotropies(&set))
        .map_err(stat_error)?;
    out(py, &a)
}

/// The signed tensor anisotropies in the principal frame of `stress` (or
/// of the contacts' own stress over `area`) and the check τ/p ≈ (a + a_n +
/// a_t)/2 ([`tensor_anisotropies`], [`stress_ratio_check`]).
#[pyfunction]
#[pyo3(name = "tensor_anisotropies")]
#[pyo3(signature = (f_n, f_t, alpha, branch, stress=None, area=None))]
fn tensor_anisotropies_py<'py>(
    py: Python<'py>,
    f_n: PyReadonlyArray1<'py, f64>,
    f_t: PyReadonlyArray1<'py, f64>,
    alpha: PyReadonlyArray1<'py, f64>,
    branch: PyReadonlyArray2<'py, f64>,
    stress: Option<[[f64; 2]; 2]>,
    area: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let set = contact_set(
        slice("f_n", &f_n)?,
        slice("f_t", &f_t)?,
        slice("alpha", &alpha)?,
        Some(&branch),
    )?;
    let stress = match (stress, area) {
        (Some(s), _) => s,
        (None, Some(area)) => set.stress_tensor(area).map_err(stat_error)?,
        (None, None) => {
            return Err(PyValueError::new_err(
                "give the stress tensor `stress` or the cell's `area` (the stress of the contacts over it)",
            ));
        }
    };
    let (tensor, check) = py
        .detach(|| {
            let t = tensor_anisotropies(&set, stress)?;
            let c = stress_ratio_check(&t, stress)?;
            Ok((t, c))
        })
        .map_err(stat_error)?;
    let d = PyDict::new(py);
    d.set_item("tensor", out(py, &tensor)?)?;
    d.set_item("check", out(py, &check)?)?;
    d.set_item("stress", stress)?;
    Ok(d.into_any())
}

/// The stress tensor σ = (1/A) Σ F ⊗ l of contact data
/// ([`ContactSet::stress_tensor`]).
#[pyfunction]
fn stress_tensor(
    py: Python<'_>,
    f_n: PyReadonlyArray1<'_, f64>,
    f_t: PyReadonlyArray1<'_, f64>,
    alpha: PyReadonlyArray1<'_, f64>,
    branch: PyReadonlyArray2<'_, f64>,
    area: f64,
) -> PyResult<[[f64; 2]; 2]> {
    let set = contact_set(
        slice("f_n", &f_n)?,
        slice("f_t", &f_t)?,
        slice("alpha", &alpha)?,
        Some(&branch),
    )?;
    py.detach(|| set.stress_tensor(area)).map_err(stat_error)
}

/// The options of a per-bin fit.
fn bin_fit_options(max_iters: u64, min_samples: usize) -> BinFitOptions {
    BinFitOptions {
        max_iters,
        min_samples,
        ..Default::default()
    }
}

/// The MLE of P(f) = f^ν exp(−|(f − b)/2w|^δ)/N on `samples`
/// ([`fit_stretched_exp`]).
#[pyfunction]
#[pyo3(name = "fit_stretched_exp")]
#[pyo3(signature = (samples, max_iters=200, min_samples=50))]
fn fit_stretched_exp_py<'py>(
    py: Python<'py>,
    samples: PyReadonlyArray1<'py, f64>,
    max_iters: u64,
    min_samples: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let s = slice("samples", &samples)?;
    let fit = py
        .detach(|| fit_stretched_exp(s, &bin_fit_options(max_iters, min_samples)))
        .map_err(stat_error)?;
    out(py, &fit)
}

/// The per-bin fits of P(f|α_k) ([`fit_angular_bins_slices`]).
#[pyfunction]
#[pyo3(signature = (f, alpha, bins=12, offset=0.0, max_iters=200, min_samples=50))]
fn fit_angular_bins<'py>(
    py: Python<'py>,
    f: PyReadonlyArray1<'py, f64>,
    alpha: PyReadonlyArray1<'py, f64>,
    bins: usize,
    offset: f64,
    max_iters: u64,
    min_samples: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let (f, a) = (slice("f", &f)?, slice("alpha", &alpha)?);
    let options = AngularFitOptions {
        binning: AngularBinning { bins, offset },
        fit: bin_fit_options(max_iters, min_samples),
    };
    let fits = py
        .detach(|| fit_angular_bins_slices(f, a, &options))
        .map_err(stat_error)?;
    out(py, &fits)
}

/// The Fourier fit of one parameter of the per-bin fits across α
/// ([`fit_bin_parameter`]); `which` is `nu`, `b`, `w` or `delta`.
#[pyfunction]
#[pyo3(name = "fit_bin_parameter")]
fn fit_bin_parameter_py<'py>(
    py: Python<'py>,
    bins: &Bound<'py, PyAny>,
    which: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let bins: Vec<AngularBinFit> = from_py("bins", bins)?;
    let which = match which {
        "nu" => BinParameter::Nu,
        "b" => BinParameter::B,
        "w" => BinParameter::W,
        "delta" => BinParameter::Delta,
        other => {
            return Err(PyValueError::new_err(format!(
                "`which` = {other:?}: expected \"nu\", \"b\", \"w\" or \"delta\""
            )));
        }
    };
    let fit = py
        .detach(|| fit_bin_parameter(&bins, which))
        .map_err(stat_error)?;
    out(py, &fit)
}

/// The joint fit of P(f, α) by `estimator` (`mle`, `fixed-delta=<δ>`,
/// `binned-lsq`; [`fit_joint_sample`]) with cluster-robust errors over
/// `clusters` when given.
#[pyfunction]
#[pyo3(signature = (f, alpha, estimator="mle", clusters=None, initial=None, angular_bins=12, offset=0.0, target_mean=None, max_iters=300))]
#[allow(clippy::too_many_arguments)]
fn fit_joint<'py>(
    py: Python<'py>,
    f: PyReadonlyArray1<'py, f64>,
    alpha: PyReadonlyArray1<'py, f64>,
    estimator: &str,
    clusters: Option<PyReadonlyArray1<'py, u32>>,
    initial: Option<&Bound<'py, PyAny>>,
    angular_bins: usize,
    offset: f64,
    target_mean: Option<f64>,
    max_iters: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let estimator: JointEstimator = estimator.parse().map_err(stat_error)?;
    let initial: Option<JointParams> = initial.map(|p| from_py("initial", p)).transpose()?;
    let (f, a) = (slice("f", &f)?, slice("alpha", &alpha)?);
    let clusters = match &clusters {
        Some(c) => Some(
            c.as_slice()
                .map_err(|_| PyValueError::new_err("`clusters` must be a contiguous 1-D array"))?,
        ),
        None => None,
    };
    let options = JointFitOptions {
        initial,
        alpha_binning: AngularBinning {
            bins: angular_bins,
            offset,
        },
        target_mean,
        max_iters,
        ..Default::default()
    };
    let sample = JointSample {
        f,
        alpha: a,
        clusters,
    };
    let fit = py
        .detach(|| fit_joint_sample(&sample, estimator, &options))
        .map_err(stat_error)?;
    out(py, &fit)
}

/// The joint model's f-marginal ∫ P(f, α) dα at `f`
/// ([`JointParams::marginal_f`]; `norm` from the fit).
#[pyfunction]
fn joint_marginal_f<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    norm: f64,
    f: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p: JointParams = from_py("params", params)?;
    p.validate().map_err(stat_error)?;
    let f = slice("f", &f)?;
    let v: Vec<f64> = py.detach(|| f.iter().map(|&x| p.marginal_f(x, norm)).collect());
    Ok(vec1(py, v))
}

/// The Bessel form (δ = 2) of joint parameters at forces `f`
/// ([`BesselForm::curves`]).
#[pyfunction]
fn bessel_curves<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    f: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let p: JointParams = from_py("params", params)?;
    p.validate().map_err(stat_error)?;
    let f = slice("f", &f)?;
    let curves = py
        .detach(|| BesselForm::from_joint(&p).curves(f))
        .map_err(stat_error)?;
    out(py, &curves)
}

/// y = m tanh(x/γ₀) by least squares ([`fit_tanh`]), and why the data do
/// not determine it (`None` if they do).
#[pyfunction]
#[pyo3(name = "fit_tanh")]
#[pyo3(signature = (x, y, sigma=None))]
fn fit_tanh_py<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    y: PyReadonlyArray1<'py, f64>,
    sigma: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<(Bound<'py, PyAny>, Option<String>)> {
    let (x, y) = (slice("x", &x)?, slice("y", &y)?);
    let sigma = sigma.as_ref().map(|s| slice("sigma", s)).transpose()?;
    let fit = py.detach(|| fit_tanh(x, y, sigma)).map_err(stat_error)?;
    let undetermined = fit.determined().err();
    Ok((out(py, &fit)?, undetermined))
}

/// A contact CSV (`f_n, f_t, alpha[, l_x, l_y]`, any delimiter, comments;
/// [`forcestat::csv::read_csv_file`]) as arrays, with the optional
/// numeric columns `extra`.
#[pyfunction]
#[pyo3(signature = (path, extra=Vec::new()))]
fn read_contacts_csv<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    extra: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let names: Vec<&str> = extra.iter().map(String::as_str).collect();
    let (set, extras) = py
        .detach(|| {
            let file =
                std::fs::File::open(&path).map_err(|source| forcestat::ForcestatError::Io {
                    path: path.display().to_string(),
                    source,
                })?;
            forcestat::csv::read_csv_with(std::io::BufReader::new(file), &names)
        })
        .map_err(|e| match e {
            forcestat::ForcestatError::Csv { .. } => {
                PyValueError::new_err(format!("{}: {e}", path.display()))
            }
            e => stat_error(e),
        })?;
    let d = PyDict::new(py);
    d.set_item("f_n", vec1(py, set.f_n().to_vec()))?;
    d.set_item("f_t", vec1(py, set.f_t().to_vec()))?;
    d.set_item("alpha", vec1(py, set.alpha().to_vec()))?;
    match set.branch() {
        Some(b) => d.set_item(
            "branch",
            crate::arrays::rows(py, b.iter().flatten().copied().collect(), 2)?,
        )?,
        None => d.set_item("branch", py.None())?,
    }
    for (name, column) in extra.iter().zip(extras) {
        d.set_item(name, column.map(|c| vec1(py, c)))?;
    }
    Ok(d)
}

/// Adds the estimators (under forcestat's names: the `_py` suffixes are
/// dropped).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(normalised_forces, m)?)?;
    m.add_function(wrap_pyfunction!(fold_angles, m)?)?;
    m.add_function(wrap_pyfunction!(histogram_py, m)?)?;
    m.add_function(wrap_pyfunction!(angle_histogram_py, m)?)?;
    m.add_function(wrap_pyfunction!(joint_histogram_py, m)?)?;
    m.add_function(wrap_pyfunction!(fourier_anisotropies_py, m)?)?;
    m.add_function(wrap_pyfunction!(tensor_anisotropies_py, m)?)?;
    m.add_function(wrap_pyfunction!(stress_tensor, m)?)?;
    m.add_function(wrap_pyfunction!(fit_stretched_exp_py, m)?)?;
    m.add_function(wrap_pyfunction!(fit_angular_bins, m)?)?;
    m.add_function(wrap_pyfunction!(fit_bin_parameter_py, m)?)?;
    m.add_function(wrap_pyfunction!(fit_joint, m)?)?;
    m.add_function(wrap_pyfunction!(joint_marginal_f, m)?)?;
    m.add_function(wrap_pyfunction!(bessel_curves, m)?)?;
    m.add_function(wrap_pyfunction!(fit_tanh_py, m)?)?;
    m.add_function(wrap_pyfunction!(read_contacts_csv, m)?)?;
    Ok(())
}
