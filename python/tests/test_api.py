"""The package's surface: the version is the crates', every public function
has a docstring (fit_joint's shows the equation), the stubs name everything
the extension module defines, and the estimators behave on synthetic data
whose answer is known without the Rust code."""

import ast
import inspect
import math
import pydoc
import re
from pathlib import Path

import numpy as np
import pytest

import softshear
from softshear import _native

PACKAGE = Path(softshear.__file__).parent
REPO = Path(__file__).resolve().parents[2]


def test_version_is_the_crates():
    cargo = (REPO / "Cargo.toml").read_text()
    version = re.search(r'\[workspace\.package\][^\[]*?version = "([^"]+)"', cargo).group(1)
    assert softshear.__version__ == version


def test_help_of_fit_joint_shows_the_equation():
    text = pydoc.render_doc(softshear.fit_joint, renderer=pydoc.plaintext)
    assert "P(f, α) = f^ν exp(−|(f − b(α))/(2w)|^δ) / N" in text
    assert "b(α) = b [1 + a_b cos 2(α − θ_b)]" in text


def test_every_public_function_and_class_has_a_docstring():
    for name in softshear.__all__:
        obj = getattr(softshear, name)
        assert inspect.getdoc(obj), name


def test_stubs_name_everything_the_extension_defines():
    tree = ast.parse((PACKAGE / "_native.pyi").read_text())
    stubbed = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    defined = {n for n in dir(_native) if not n.startswith("_")}
    assert stubbed - {"F64", "U32"} == defined
    native_run = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "NativeRun")
    methods = {n.name for n in native_run.body if isinstance(n, ast.FunctionDef)}
    assert {m for m in dir(_native.NativeRun) if not m.startswith("_")} <= methods


def test_histogram_counts_what_numpy_counts():
    rng = np.random.default_rng(1)
    x = rng.exponential(size=5000)
    h = softshear.histogram(x, bins=20, range=(0.0, 4.0))
    counts, edges = np.histogram(x, bins=20, range=(0.0, 4.0))
    assert np.array_equal(h.counts, counts)
    assert np.allclose(h.edges, edges, rtol=0, atol=1e-15)
    assert h.above == int((x > 4.0).sum())
    assert np.allclose(h.density, counts / (len(x) * 0.2), rtol=1e-14)


def test_fourier_anisotropies_of_an_exact_sample():
    # Orientations with P(α) ∝ 1 + a cos 2(α − θ), by the inverse CDF on a
    # regular grid (an exact sample up to O(1/m²)), forces constant.
    a, theta, m = 0.3, 0.4, 20000
    u = (np.arange(m) + 0.5) / m * math.pi
    alpha = u.copy()
    for _ in range(60):  # Newton on F(α) = α + (a/2) sin 2(α − θ) + (a/2) sin 2θ = u
        g = alpha + 0.5 * a * (np.sin(2 * (alpha - theta)) + np.sin(2 * theta)) - u
        alpha -= g / (1 + a * np.cos(2 * (alpha - theta)))
    alpha = np.mod(alpha, math.pi)
    r = softshear.fourier_anisotropies(np.ones(m), np.zeros(m), alpha)
    assert r.fabric.amplitude == pytest.approx(a, abs=1e-6)
    assert r.fabric.phase == pytest.approx(theta, abs=1e-6)
    assert r.normal.amplitude == pytest.approx(0.0, abs=1e-9)


def test_fit_tanh_recovers_a_noiseless_curve():
    x = np.linspace(0.0, 0.03, 61)
    fit = softshear.fit_tanh(x, 0.4 * np.tanh(x / 0.005))
    assert fit.m == pytest.approx(0.4, rel=1e-8)
    assert fit.gamma0 == pytest.approx(0.005, rel=1e-8)
    assert fit.undetermined is None
    short = softshear.fit_tanh(x[:4], 0.4 * np.tanh(x[:4] / 0.005))
    assert short.undetermined is not None


def test_stretched_exp_fit_of_a_gamma_sample():
    # ν = 1, δ = 1 (b = 0): P ∝ f exp(−f/2w), a gamma distribution of shape 2.
    rng = np.random.default_rng(5)
    w = 0.25
    f = rng.gamma(2.0, 2 * w, size=20000)
    fit = softshear.fit_stretched_exp(f / f.mean())
    # b = 0 sits where ν, b and δ trade off: judge the fitted distribution.
    assert fit.goodness.ks_p_value > 1e-3
    assert fit.model_mean == pytest.approx(1.0, abs=0.02)
    assert fit.covariance.shape == (4, 4)


def test_joint_fit_round_trips_its_parameters_and_bessel_curves():
    rng = np.random.default_rng(3)
    n = 4000
    alpha = rng.uniform(0, math.pi, n)
    f = rng.gamma(3.0, 1 / 3.0, n) * (1 + 0.3 * np.cos(2 * (alpha - 1.2)))
    f /= f.mean()
    fit = softshear.fit_joint(f, alpha)
    assert fit.covariance.shape == (6, 6)
    assert 0.1 < fit.params.a_b < 0.5
    assert abs(math.remainder(fit.params.theta_b - 1.2, math.pi)) < 0.2
    again = softshear.fit_joint(f, alpha, initial=fit.params.to_dict())
    assert again.params.a_b == pytest.approx(fit.params.a_b, rel=1e-4)
    grid = np.linspace(0.05, 4, 50)
    marginal = softshear.joint_marginal_f(fit.params, fit.norm, grid)
    assert np.all(marginal > 0)
    curves = softshear.bessel_curves(fit.params, grid)
    assert curves.exact.shape == (50,)
    assert isinstance(fit.to_dict()["params"], dict)


def test_records_expose_fields_and_plain_dicts():
    fit = softshear.fit_tanh(np.linspace(0, 0.03, 20), 0.2 * np.tanh(np.linspace(0, 0.03, 20) / 0.004))
    assert "gamma0" in fit.keys() and fit["m"] == fit.m
    with pytest.raises(AttributeError, match="no field"):
        fit.nope
    assert fit == softshear.TanhFit(fit.to_dict())
