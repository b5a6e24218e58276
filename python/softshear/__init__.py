"""softshear for Python: quasi-static DEM of sheared frictional disks in 2D
and the statistics of their contact forces.

The package is built from the same Rust code as the ``softshear`` command
(PyO3 bindings; nothing is re-implemented in Python):

* reading -- :func:`open_run` gives every stored state of a run directory as
  numpy arrays (disks and contacts), its configuration and shear log;
* running -- :func:`run` runs (or resumes) the protocol, with a progress
  callback or a tqdm bar; Ctrl-C stops it after the state being computed is
  stored, and the same call resumes;
* statistics -- forcestat's estimators on numpy arrays of any contact data
  (simulated or photoelastic): :func:`histogram`, :func:`fourier_anisotropies`,
  :func:`tensor_anisotropies`, :func:`fit_stretched_exp`,
  :func:`fit_angular_bins`, :func:`fit_bin_parameter`, :func:`fit_joint`,
  :func:`bessel_curves`, :func:`fit_tanh`, :func:`read_contacts_csv`.

Conventions (forcestat's): contact normal n = (cos α, sin α), α folded into
[0, π); tangent t = ẑ × n, f_t signed along t; the branch vector l points
from j to i; forces are normalised by the state's mean,
f_n = F_n/⟨F_n⟩; anisotropies are (amplitude ≥ 0, phase), the phase being
the direction of the maximum.

Bad input (NaN, negative forces, mismatched lengths, invalid parameters)
raises ``ValueError`` with the Rust message; a stored file that fails its
checks raises :class:`IntegrityError`.
"""

from __future__ import annotations

import json
import os
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import (
    ConfigError,
    FitError,
    IntegrityError,
    LockedError,
    SimulationError,
    SoftshearError,
)

__version__: str = _native.__version__

__all__ = [
    "AngleHistogram",
    "AngularBinFit",
    "BesselCurves",
    "ConfigError",
    "Contacts",
    "FitError",
    "FourierAnisotropies",
    "HarmonicFit",
    "Histogram",
    "IntegrityError",
    "JointFit",
    "JointHistogram",
    "LockedError",
    "Record",
    "Run",
    "SimulationError",
    "SoftshearError",
    "State",
    "StretchedExpFit",
    "TanhFit",
    "TensorAnisotropies",
    "analyse",
    "analysis_defaults",
    "angle_histogram",
    "bessel_curves",
    "fit_angular_bins",
    "fit_bin_parameter",
    "fit_joint",
    "fit_stretched_exp",
    "fit_tanh",
    "fold_angles",
    "fourier_anisotropies",
    "histogram",
    "joint_histogram",
    "joint_marginal_f",
    "normalise",
    "open_run",
    "read_contacts_csv",
    "resolve_config",
    "run",
    "stress_tensor",
    "tensor_anisotropies",
]

PathLike = Union[str, "os.PathLike[str]"]


# --------------------------------------------------------------------------
# Results


class Record:
    """A result of the Rust code: its fields as attributes, nested records
    as records, lists of numbers named in ``_arrays`` as numpy arrays.

    ``to_dict()`` gives the plain dict (lists, floats, ``None``), which
    round-trips into the functions that take a result (e.g. ``initial=`` of
    :func:`fit_joint`).
    """

    _arrays: Tuple[str, ...] = ()
    _children: Mapping[str, type] = {}

    def __init__(self, data: Mapping[str, Any]):
        self._data = dict(data)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            value = self._data[name]
        except KeyError:
            raise AttributeError(
                f"{type(self).__name__} has no field {name!r} (fields: {', '.join(self._data)})"
            ) from None
        return self._convert(name, value)

    def _convert(self, name: str, value: Any) -> Any:
        if name in self._arrays and value is not None:
            return np.asarray(value)
        if isinstance(value, dict):
            return self._children.get(name, Record)(value)
        return value

    def __getitem__(self, name: str) -> Any:
        return getattr(self, name)

    def __dir__(self) -> List[str]:
        return sorted(set(super().__dir__()) | set(self._data))

    def keys(self) -> List[str]:
        """The field names."""
        return list(self._data)

    def to_dict(self) -> Dict[str, Any]:
        """The fields as a plain dict (a deep copy)."""
        return json.loads(json.dumps(self._data))

    def __eq__(self, other: object) -> bool:
        """Equal to a record or a dict of the same fields (NaN equal to
        NaN)."""
        if isinstance(other, Record):
            other = other._data
        return isinstance(other, Mapping) and _same(self._data, dict(other))

    def __repr__(self) -> str:
        shown = []
        for k, v in self._data.items():
            if isinstance(v, (int, float, str, bool)) or v is None:
                shown.append(f"{k}={v!r}")
            elif isinstance(v, dict):
                shown.append(f"{k}={{…}}")
            else:
                shown.append(f"{k}=[…]")
        return f"{type(self).__name__}({', '.join(shown)})"


def _same(a: Any, b: Any) -> bool:
    """Equality that counts NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _as_dict(value: Any) -> Any:
    return value.to_dict() if isinstance(value, Record) else value


class Histogram(Record):
    """A density histogram: ``edges`` (bins + 1), ``centers``, ``counts``,
    ``density`` (integrates to the fraction inside), ``sigma`` (multinomial
    standard errors), ``total``, ``below``, ``above``."""

    _arrays = ("edges", "centers", "counts", "density", "sigma")


class AngleHistogram(Record):
    """P(α) on [0, π), normalised over the full circle like the paper
    (isotropic P = 1/2π): ``binning``, ``centers``, ``counts``, ``density``,
    ``sigma``, ``total``."""

    _arrays = ("centers", "counts", "density", "sigma")


class JointHistogram(Record):
    """Joint and conditional P(f, α): ``f_edges``, ``f_centers``, and
    ``counts``, ``joint``, ``joint_sigma``, ``conditional``,
    ``conditional_sigma`` indexed ``[angular bin][force bin]``; ``per_bin``
    contacts per angular bin, ``total``."""

    _arrays = (
        "f_edges",
        "f_centers",
        "counts",
        "joint",
        "joint_sigma",
        "conditional",
        "conditional_sigma",
        "per_bin",
    )


class FourierAnisotropies(Record):
    """Fourier anisotropies with free phases: ``fabric`` (a), ``normal``
    (a_n), ``tangential`` (a_t), each with ``amplitude`` and ``phase``;
    ``normal_constant`` ⟨F_n⟩, ``tangential_constant``, ``n`` contacts."""


class TensorAnisotropies(Record):
    """Signed anisotropies of the tensor method in the principal stress
    frame: ``tensor`` (``a``, ``a_n``, ``a_t``, ``theta_sigma``), ``check``
    (``tau_over_p``, ``first_order`` = (a + a_n + a_t)/2, ``second_order``,
    ``deviation``) and the ``stress`` used."""


class StretchedExpFit(Record):
    """A fit of P(f) = f^ν exp(−|(f − b)/2w|^δ)/N: ``params`` (ν, b, w, δ),
    ``errors``, ``covariance`` (ν, b, w, δ), ``n``, ``sample_mean``,
    ``model_mean``, ``neg_log_likelihood``, ``converged``, ``goodness``
    (KS distance and p-value, χ²/dof)."""

    _arrays = ("covariance",)


class AngularBinFit(Record):
    """The fit of one angular bin: ``bin``, ``alpha_lo``, ``alpha_hi``,
    ``alpha_center``, ``n``, ``mean_f``, ``fit`` (a
    :class:`StretchedExpFit`, or ``None``) and ``failure`` (why not)."""

    _children = {"fit": StretchedExpFit}


class HarmonicFit(Record):
    """y(α) = mean [1 + amplitude cos 2(α − phase)]: ``mean``, ``harmonic``
    (``amplitude``, ``phase``), their errors, ``chi2``, ``dof``,
    ``chi2_per_dof``."""


class JointFit(Record):
    """The joint fit of Eq. (6): ``params`` (ν, b, w, δ, a_b, θ_b),
    ``errors``, ``covariance`` (6 × 6, that order), ``hessian_errors``,
    ``estimator``, ``error_model``, ``norm`` N, ``target_mean``, ``n``,
    ``neg_log_likelihood``, ``converged``, ``goodness`` (KS, χ² of the
    f-marginal), ``alpha_chi2``, ``alpha_dof``, ``implied`` (anisotropies
    implied by the model)."""

    _arrays = ("covariance",)


class TanhFit(Record):
    """y = m tanh(x/γ₀): ``m``, ``gamma0``, ``rate`` = 1/γ₀, their errors,
    ``chi2``, ``dof``, ``chi2_per_dof``, ``residual_rms``, ``converged``,
    ``saturated_points``; ``undetermined`` says why the data do not
    determine the fit (``None`` when they do)."""


class BesselCurves(Record):
    """The Bessel form (δ = 2) at forces ``f``: ``paper`` (Eq. 7 with its
    2π/N), ``paper_renormalised``, ``exact`` (the series, the exact
    α-integral), ``paper_integral_over_norm``, ``dropped_coefficient``
    C = a_b² b²/(4 w²) of the term exp(−C cos² 2α) Eq. 7 drops."""

    _arrays = ("f", "paper", "paper_renormalised", "exact")


# --------------------------------------------------------------------------
# Input conversion


def _f64(name: str, x: Any) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"`{name}` must be one-dimensional, not of shape {a.shape}")
    return a


def _pairs(name: str, x: Any) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"`{name}` must have shape (n, 2), not {a.shape}")
    return a


def _range(range: Tuple[float, float]) -> Tuple[float, float]:
    lo, hi = range
    return float(lo), float(hi)


# --------------------------------------------------------------------------
# Run directories


class Contacts:
    """The contacts of a state, one entry per touching pair (i < j), seen
    from i: ``i``, ``j`` (uint32 disk indices), ``image`` (int32 (m, 2):
    the periodic image of j), ``f_n`` (normal force k_n δ), ``f_t`` (signed
    tangential force along t = ẑ × n), ``alpha`` (orientation of the branch
    vector folded into [0, π)), ``branch`` ((m, 2): l = r_i − r_j, minimum
    image), ``overlap`` δ, ``xi`` (tangential spring ξ), ``sliding`` (bool,
    |f_t| = μ f_n), ``xi_roll``, ``rolling_torque``."""

    i: np.ndarray
    j: np.ndarray
    image: np.ndarray
    f_n: np.ndarray
    f_t: np.ndarray
    alpha: np.ndarray
    branch: np.ndarray
    overlap: np.ndarray
    xi: np.ndarray
    sliding: np.ndarray
    xi_roll: np.ndarray
    rolling_torque: np.ndarray

    def __init__(self, arrays: Mapping[str, np.ndarray]):
        self.__dict__.update(arrays)
        self._names = tuple(arrays)

    def __len__(self) -> int:
        return len(self.f_n)

    def to_dict(self) -> Dict[str, np.ndarray]:
        """The arrays by name."""
        return {k: getattr(self, k) for k in self._names}

    def __repr__(self) -> str:
        return f"Contacts({len(self)} contacts)"


class State:
    """One stored state of a run: ``step``, ``gamma`` (strain), ``cell``
    (the 2 × 2 cell matrix h = [[L_x, χ], [0, L_y]]; columns are the cell
    vectors), ``lx``, ``ly``, ``tilt``, ``area``; disk arrays ``positions``
    ((n, 2)), ``radii``, ``angles``, ``velocities``, ``angular_velocities``,
    ``forces`` ((n, 2): the elastic forces at rest, the relaxed state's),
    ``torques``; ``contacts`` (:class:`Contacts`); ``stress`` (σ = (1/A)
    Σ F ⊗ l), ``pressure``, ``shear_stress``, ``stress_ratio`` τ/p;
    ``summary`` (stress, coordination, packing fraction, mean overlap,
    sliding fraction) and ``record`` (the state's shear-log row).

    The arrays are those ``softshear export --format csv`` writes, to the
    last bit."""

    step: int
    gamma: float
    cell: np.ndarray
    positions: np.ndarray
    radii: np.ndarray
    angles: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray
    forces: np.ndarray
    torques: np.ndarray
    contacts: Contacts
    summary: Dict[str, Any]
    record: Optional[Dict[str, Any]]

    def __init__(self, run: "Run", data: Dict[str, Any]):
        self._run = run
        contacts = data.pop("contacts")
        self.__dict__.update(data)
        self.contacts = Contacts(contacts)

    @property
    def lx(self) -> float:
        """Cell width L_x."""
        return float(self.cell[0, 0])

    @property
    def ly(self) -> float:
        """Cell height L_y."""
        return float(self.cell[1, 1])

    @property
    def tilt(self) -> float:
        """Cell tilt χ (simple shear; 0 under pure shear)."""
        return float(self.cell[0, 1])

    @property
    def area(self) -> float:
        """Cell area L_x L_y."""
        return self.lx * self.ly

    @property
    def stress(self) -> np.ndarray:
        """The stress tensor [[σ_xx, σ_xy], [σ_yx, σ_yy]] (compression
        positive)."""
        return np.asarray(self.summary["stress"]["tensor"])

    @property
    def pressure(self) -> float:
        """p = (σ₁ + σ₂)/2."""
        return float(self.summary["stress"]["pressure"])

    @property
    def shear_stress(self) -> float:
        """τ = (σ₂ − σ₁)/2."""
        return float(self.summary["stress"]["shear"])

    @property
    def stress_ratio(self) -> float:
        """τ/p as the shear log stores it (0 without pressure)."""
        if self.record is not None:
            return float(self.record["stress_ratio"])
        return self.shear_stress / self.pressure if self.pressure > 0 else 0.0

    def __len__(self) -> int:
        return len(self.radii)

    def joint_input(self, blocks: Optional[int] = None) -> Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
        """The analysis's input of the joint fits of this state:
        ``(f, alpha, clusters)`` with f = f_n/⟨f_n⟩, α′ measured from the
        compression direction (y under pure shear, the major principal
        stress axis under simple shear) folded into [0, π), and the spatial
        block of each contact on a ``blocks × blocks`` grid of the cell
        (default: the analysis's 8; 0 gives ``None``), for the
        cluster-robust errors of :func:`fit_joint`."""
        if blocks is None:
            blocks = int(analysis_defaults()["error_blocks"])
        return self._run._native.joint_input(self.step, blocks)

    def __repr__(self) -> str:
        return f"State(step={self.step}, gamma={self.gamma!r}, {len(self)} disks, {len(self.contacts)} contacts)"


class Run:
    """A run directory opened by :func:`open_run`: ``len(run)`` stored
    states, ``run[k]`` (state k, loaded and checked when asked for),
    iteration over the states, :meth:`load_all` (every state, loaded in
    parallel), ``config`` (a dict: the run's configuration) and
    ``shear_log``."""

    def __init__(self, native: Any):
        self._native = native

    @property
    def path(self) -> str:
        """The run directory."""
        return self._native.root

    @property
    def config(self) -> Dict[str, Any]:
        """The configuration the states were made with (the fields of
        ``config.json``)."""
        return json.loads(self._native.config_json())

    def shear_log_arrays(self) -> Dict[str, np.ndarray]:
        """The shear log (one row per stored state: step, gamma, aspect,
        pressure, shear_stress, stress_ratio, z, ..., jammed, criterion) as
        a dict of numpy arrays."""
        rows = self._native.shear_log()
        names = list(rows[0]) if rows else []
        out = {}
        for name in names:
            values = [r[name] for r in rows]
            if all(isinstance(v, str) or v is None for v in values):
                out[name] = np.array(values, dtype=object)
            else:
                out[name] = np.array(values)
        return out

    @property
    def shear_log(self) -> Any:
        """The shear log as a pandas DataFrame when pandas is installed,
        else as a dict of numpy arrays (:meth:`shear_log_arrays`)."""
        arrays = self.shear_log_arrays()
        try:
            import pandas
        except ImportError:
            return arrays
        return pandas.DataFrame(arrays)

    def __len__(self) -> int:
        return len(self._native)

    def __getitem__(self, k: int) -> State:
        n = len(self)
        if not isinstance(k, (int, np.integer)):
            raise TypeError(f"state indices are integers, not {type(k).__name__}")
        if k < 0:
            k += n
        if not 0 <= k < n:
            raise IndexError(f"state {k} is not stored (the run has {n} states)")
        return State(self, self._native.load(int(k)))

    def __iter__(self) -> Iterator[State]:
        for k in range(len(self)):
            yield self[k]

    def load_all(self) -> List[State]:
        """Every stored state, loaded and checked in parallel (GIL
        released)."""
        return [State(self, d) for d in self._native.load_all()]

    def __repr__(self) -> str:
        return f"Run({self.path!r}, {len(self)} states)"


def open_run(path: PathLike) -> Run:
    """Opens the run directory ``path`` for reading.

    The states are checked as an analysis checks them: states 0 … k without
    gaps, all of one configuration; every state's checksum is verified when
    it is loaded. A directory that fails raises :class:`IntegrityError`
    (or ``FileNotFoundError``) with the Rust message naming the file.
    """
    return Run(_native.open_run(os.fspath(path)))


# --------------------------------------------------------------------------
# Running


def _config_args(config: Any) -> Dict[str, Any]:
    if config is None:
        return {}
    if isinstance(config, Mapping):
        try:
            text = json.dumps(config, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"configuration: {e}") from None
        return {"config_json": text}
    if isinstance(config, (str, os.PathLike)):
        return {"config_path": os.fspath(config)}
    raise TypeError(f"config must be a dict, a path or None, not {type(config).__name__}")


def resolve_config(config: Any = None) -> Dict[str, Any]:
    """The configuration ``config`` (a dict, a TOML/JSON path, or ``None``
    for the defaults) validated as ``softshear run`` validates it, with
    every default filled in. Raises :class:`ConfigError` (a ``ValueError``)
    naming the field."""
    return json.loads(_native.resolve_config(**_config_args(config)))


class _Tqdm:
    """The tqdm bars of :func:`run`: the compression (steps, with φ and the
    mean overlap), then the shear states."""

    def __init__(self, tqdm: Any):
        self.tqdm = tqdm
        self.bar = None

    def __call__(self, event: Dict[str, Any]) -> None:
        kind = event["event"]
        if kind == "compression_start":
            self.close()
            self.bar = self.tqdm(desc="compression", unit="step")
        elif kind == "compression_step" and self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(phi=f"{event['packing_fraction']:.4f}", overlap=f"{event['mean_overlap']:.2e}")
        elif kind == "shear_start":
            self.close()
            self.bar = self.tqdm(desc="shear", unit="state", total=event["total"], initial=event["done"])
        elif kind == "shear_state" and self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(gamma=f"{event['gamma']:.4f}", tau_p=f"{event['stress_ratio']:.3f}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def run(
    config: Any = None,
    out: Optional[PathLike] = None,
    *,
    progress: Union[bool, Callable[[Dict[str, Any]], Any], None] = True,
    threads: int = 0,
    analyse: bool = True,
    estimator: Optional[str] = None,
) -> Run:
    """Runs (or resumes) the protocol into ``out`` and returns the run
    (:func:`open_run`).

    ``config`` is a dict with the fields of ``config.json`` (missing keys
    take the defaults, unknown keys are an error), a TOML or JSON file, or
    ``None`` for the defaults; it is validated as ``softshear run``
    validates it. ``out`` defaults to the command's
    ``out/<protocol>_N<n>_s<seed>``. The computation runs in Rust with the
    GIL released, on ``threads`` threads (0: all cores; the results do not
    depend on it).

    ``progress``: ``True`` shows a tqdm bar when tqdm is installed; a
    callable receives a dict per event (``event`` is ``compression_start``,
    ``compression_step``, ``shear_start``, ``shear_state`` or ``integrity``,
    with the fields of the log row); ``False`` or ``None``: silent.

    Interrupting (Ctrl-C, or an exception raised by the callback) stops the
    run after the state being computed is stored and raises the exception
    (``KeyboardInterrupt``); calling ``run`` again with the same arguments
    resumes and gives exactly the states of an uninterrupted run. With a
    larger ``gamma_max`` it extends a finished run.

    With ``analyse`` (default), the finished run is analysed and its tables
    (``analysis/``, ``summary.json``), figures and report are written, as
    by the command; ``estimator`` chooses the joint fit's estimator
    (``binned-lsq``, the default, ``mle``, ``fixed-delta=<δ>`` or
    ``shared-shape``).
    """
    args = _config_args(config)
    if out is None:
        c = resolve_config(config)
        protocol = c["shear"].get("protocol", "pure-shear")
        name = protocol if isinstance(protocol, str) else next(iter(protocol))
        out = os.path.join("out", f"{name.replace('-', '_')}_N{c['packing']['n']}_s{c['packing']['seed']}")
    callback: Optional[Callable[[Dict[str, Any]], Any]]
    bars = None
    if progress is True:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            callback = None
        else:
            bars = _Tqdm(tqdm)
            callback = bars
    elif callable(progress):
        callback = progress
    else:
        callback = None
    try:
        _native.run(
            os.fspath(out),
            progress=callback,
            threads=threads,
            analyse=analyse,
            estimator=estimator,
            **args,
        )
    finally:
        if bars is not None:
            bars.close()
    return open_run(out)


def analyse(path: PathLike, estimator: Optional[str] = None, threads: int = 0) -> Dict[str, Any]:
    """Analyses the run in ``path`` (``softshear run --analyse-only``) under
    its lock, writes its tables, figures and report, and returns the summary
    (the content of ``analysis/summary.json``) as a dict."""
    return _native.analyse(os.fspath(path), estimator=estimator, threads=threads)


def analysis_defaults() -> Dict[str, Any]:
    """The analysis's options: ``angular_bins`` (12), ``angular_offset``
    (the first bin edge, −π/24 folded: bins centred on the compression
    direction), ``force_bins``, ``f_max``, ``conditional_bins``,
    ``ab_estimator``, ``error_blocks``."""
    return _native.analysis_defaults()


# --------------------------------------------------------------------------
# Statistics


def normalise(f_n: Any, f_t: Any, alpha: Any) -> Tuple[np.ndarray, np.ndarray]:
    """``(f_n/⟨f_n⟩, |f_t|/⟨|f_t|⟩)`` of a contact sample, the normalised
    forces every estimator takes (the means over the sample, summed as the
    Rust analysis sums them). The sample is checked: finite, f_n ≥ 0,
    equal lengths."""
    return _native.normalised_forces(_f64("f_n", f_n), _f64("f_t", f_t), _f64("alpha", alpha))


def fold_angles(alpha: Any) -> np.ndarray:
    """Angles folded into [0, π) (a contact seen from the other disk has
    α + π)."""
    return _native.fold_angles(_f64("alpha", alpha))


def histogram(values: Any, bins: int = 40, range: Tuple[float, float] = (0.0, 5.0), log: bool = False) -> Histogram:
    """Density histogram of ``values`` on ``bins`` bins over ``range``
    (equal in ln f with ``log``), with multinomial errors

        P_k = c_k/(N Δ_k),   σ_k = √(c_k (1 − c_k/N))/(N Δ_k),

    e.g. P(f_n) of normalised forces (:func:`normalise`)."""
    lo, hi = _range(range)
    return Histogram(_native.histogram(_f64("values", values), lo, hi, bins, log))


def angle_histogram(alpha: Any, bins: int = 12, offset: float = 0.0) -> AngleHistogram:
    """P(α) on ``bins`` bins of [0, π) starting at ``offset`` (bin k covers
    [offset + kπ/bins, offset + (k+1)π/bins) mod π), normalised over the
    full circle: P = c_k/(2 N Δ)."""
    return AngleHistogram(_native.angle_histogram(_f64("alpha", alpha), bins, offset))


def joint_histogram(
    f: Any,
    alpha: Any,
    force_bins: int = 25,
    range: Tuple[float, float] = (0.0, 5.0),
    angular_bins: int = 12,
    offset: float = 0.0,
    log: bool = False,
) -> JointHistogram:
    """The joint P(f, α) and the conditional P(f | α_k) (each angular bin
    normalised on its own) with multinomial errors."""
    lo, hi = _range(range)
    return JointHistogram(
        _native.joint_histogram(_f64("f", f), _f64("alpha", alpha), lo, hi, force_bins, angular_bins, offset, log)
    )


def fourier_anisotropies(f_n: Any, f_t: Any, alpha: Any) -> FourierAnisotropies:
    """The anisotropies of the fabric and the mean forces with free phases,

        P(α) = [1 + a cos 2(α − θ_a)]/2π,
        f̄_n(α) = ⟨F_n⟩ [1 + a_n cos 2(α − θ_n)],
        f̄_t(α) = −⟨F_n⟩ a_t sin 2(α − θ_t),

    from the contacts' Fourier moments."""
    return FourierAnisotropies(
        _native.fourier_anisotropies(_f64("f_n", f_n), _f64("f_t", f_t), _f64("alpha", alpha))
    )


def tensor_anisotropies(
    f_n: Any,
    f_t: Any,
    alpha: Any,
    branch: Any,
    stress: Any = None,
    area: Optional[float] = None,
) -> TensorAnisotropies:
    """The signed anisotropies a, a_n, a_t of the tensor method in the
    principal frame of ``stress`` (a 2 × 2 tensor; or the contacts' own
    stress σ = (1/A) Σ F ⊗ l over ``area``), and the check
    τ/p ≈ (a + a_n + a_t)/2."""
    s = None if stress is None else [[float(x) for x in row] for row in np.asarray(stress, dtype=np.float64)]
    return TensorAnisotropies(
        _native.tensor_anisotropies(
            _f64("f_n", f_n), _f64("f_t", f_t), _f64("alpha", alpha), _pairs("branch", branch), s, area
        )
    )


def stress_tensor(f_n: Any, f_t: Any, alpha: Any, branch: Any, area: float) -> np.ndarray:
    """σ_ab = (1/A) Σ_c F_a l_b with F = f_n n + f_t t, compression
    positive."""
    return np.asarray(
        _native.stress_tensor(_f64("f_n", f_n), _f64("f_t", f_t), _f64("alpha", alpha), _pairs("branch", branch), area)
    )


def fit_stretched_exp(samples: Any, max_iters: int = 200, min_samples: int = 50) -> StretchedExpFit:
    """Maximum-likelihood fit of the stretched exponential

        P(f) = f^ν exp(−|(f − b)/(2w)|^δ) / N(ν, b, w, δ)

    to ``samples`` (normalised forces; f ≤ 0 left out), with errors from
    the inverse Hessian and the goodness of fit. Raises :class:`FitError`
    when the fit fails."""
    return StretchedExpFit(_native.fit_stretched_exp(_f64("samples", samples), max_iters, min_samples))


def fit_angular_bins(
    f: Any, alpha: Any, bins: int = 12, offset: float = 0.0, max_iters: int = 200, min_samples: int = 50
) -> List[AngularBinFit]:
    """The stretched-exponential fit (:func:`fit_stretched_exp`) of
    P(f | α_k) in each of ``bins`` angular bins from ``offset``; ``f``
    normalised (:func:`normalise`). A bin whose fit fails keeps its
    ``failure``; the others are fitted."""
    return [
        AngularBinFit(b)
        for b in _native.fit_angular_bins(_f64("f", f), _f64("alpha", alpha), bins, offset, max_iters, min_samples)
    ]


def fit_bin_parameter(bins: Sequence[Union[AngularBinFit, Mapping[str, Any]]], which: str = "b") -> HarmonicFit:
    """Fourier fit across the angular bins of one per-bin parameter
    (``nu``, ``b``, ``w`` or ``delta``), e.g. Eq. (5),

        b(α) = b₀ [1 + a_b cos 2(α − θ_b)],

    weighted by the per-bin errors, with the bin width's smoothing
    undone."""
    return HarmonicFit(_native.fit_bin_parameter([_as_dict(b) for b in bins], which))


def fit_joint(
    f: Any,
    alpha: Any,
    estimator: str = "mle",
    clusters: Any = None,
    initial: Any = None,
    angular_bins: int = 12,
    offset: float = 0.0,
    target_mean: Optional[float] = None,
    max_iters: int = 300,
) -> JointFit:
    """The joint fit of Eq. (6) to normalised forces ``f`` and
    orientations ``alpha``:

        P(f, α) = f^ν exp(−|(f − b(α))/(2w)|^δ) / N,
        b(α) = b [1 + a_b cos 2(α − θ_b)],

    normalised, ∬ P df dα = 1, with its first moment imposed,
    ∬ f P df dα = ⟨f⟩ (``target_mean``; default the sample mean).

    ``estimator``: ``mle`` (unbinned maximum likelihood, every parameter
    free), ``fixed-delta=<δ>``, or ``binned-lsq`` (least squares on the
    binned P(f, α), started from ``initial`` or the free MLE). Errors are
    sandwich (cluster-robust) errors; ``clusters`` (uint32, one label per
    contact, e.g. spatial blocks from :meth:`State.joint_input`) counts each
    cluster's contacts as one. ``angular_bins`` and ``offset`` set the bins
    of the α-marginal χ² (and of the binned estimator). ``initial`` is a
    dict or record of ν, b, w, δ, a_b, θ_b (e.g. another fit's ``params``).
    """
    c = None if clusters is None else np.ascontiguousarray(clusters, dtype=np.uint32)
    return JointFit(
        _native.fit_joint(
            _f64("f", f),
            _f64("alpha", alpha),
            estimator,
            c,
            _as_dict(initial),
            angular_bins,
            offset,
            target_mean,
            max_iters,
        )
    )


def joint_marginal_f(params: Any, norm: float, f: Any) -> np.ndarray:
    """The joint model's force distribution P(f) = ∫₀^{2π} P(f, α) dα
    (numerical integration over α) at forces ``f``; ``params`` and ``norm``
    from a :class:`JointFit` (``fit.params``, ``fit.norm``)."""
    return _native.joint_marginal_f(_as_dict(params), norm, _f64("f", f))


def bessel_curves(params: Any, f: Any) -> BesselCurves:
    """The Bessel-I₀ form of the α-integral for δ = 2 (the paper's Eq. 7),

        P(f) ≈ (2π/N) f^ν exp(−(f − b)²/(4w²) − C/2) I₀(…),

    its exact series, and the term exp(−C cos² 2α), C = a_b² b²/(4w²),
    that Eq. 7 drops, at forces ``f``; ``params`` of a joint fit."""
    return BesselCurves(_native.bessel_curves(_as_dict(params), _f64("f", f)))


def fit_tanh(x: Any, y: Any, sigma: Any = None) -> TanhFit:
    """Least-squares fit of

        y = m tanh(x/γ₀)

    across states (e.g. τ/p(γ), a_b(γ) = m tanh(nγ) with n = 1/γ₀), weighted
    by ``sigma`` when given. ``undetermined`` says why the data do not
    determine it (no saturation within the data, a rise faster than the
    first step), ``None`` when they do."""
    s = None if sigma is None else _f64("sigma", sigma)
    fit, why = _native.fit_tanh(_f64("x", x), _f64("y", y), s)
    fit["undetermined"] = why
    return TanhFit(fit)


def read_contacts_csv(path: PathLike, extra: Sequence[str] = ()) -> Dict[str, Optional[np.ndarray]]:
    """Reads a contact CSV: columns ``f_n``, ``f_t``, ``alpha`` (radians;
    or ``alpha_deg``) and optionally ``l_x``, ``l_y`` (the branch vector);
    any of ``,`` ``;`` tab as delimiter, quoted fields, ``#`` comments.
    Returns ``f_n``, ``f_t``, ``alpha`` (folded into [0, π)), ``branch``
    ((n, 2) or ``None``) and the optional numeric columns ``extra`` (``None``
    when absent). Bad rows raise ``ValueError`` naming the line and
    field."""
    return _native.read_contacts_csv(os.fspath(path), list(extra))
