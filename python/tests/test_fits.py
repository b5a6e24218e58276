"""The estimators called from Python equal the Rust analysis of the same
run (analysis/summary.json, written by the analysis `softshear.run` ends
with) to the last bit: the τ/p and a_b tanh fits across states, through
the per-state joint fits (binned least squares started from the free MLE,
cluster-robust errors) and the per-bin fits with their Fourier fit of b(α).
"""

import json
import math
from pathlib import Path

import pytest

import softshear


@pytest.fixture(scope="module")
def summary(small_run):
    return json.loads((Path(small_run.path) / "analysis" / "summary.json").read_text())


@pytest.fixture(scope="module")
def jammed_states(small_run):
    """The states the fits across states take: the jammed ones before the
    first unjammed one."""
    jammed = small_run.shear_log_arrays()["jammed"]
    out = []
    for s in small_run:
        if not jammed[s.step]:
            break
        out.append(s)
    assert len(out) >= 10
    return out


def same(a, b) -> bool:
    """JSON values equal to the last bit (NaN as null)."""
    nan_or_null = lambda x: x is None or (isinstance(x, float) and x != x)  # noqa: E731
    if nan_or_null(a) and nan_or_null(b):
        return True
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == b and math.copysign(1, a) == math.copysign(1, b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    return a == b


def assert_same_tanh(fit: softshear.TanhFit, stored: dict):
    assert fit.undetermined is None
    mine = fit.to_dict()
    del mine["undetermined"]
    # summary.json went through JSON: compare through JSON as well.
    mine = json.loads(json.dumps(mine))
    assert same(mine, stored), (mine, stored)


def test_stress_ratio_fit_equals_summary(jammed_states, summary):
    gamma = [s.gamma for s in jammed_states]
    ratio = [s.shear_stress / s.pressure for s in jammed_states]
    assert summary["stress_ratio_fit"] is not None
    assert_same_tanh(softshear.fit_tanh(gamma, ratio), summary["stress_ratio_fit"])


def test_joint_fits_and_their_tanh_fit_equal_summary(jammed_states, summary):
    defaults = softshear.analysis_defaults()
    assert summary["ab_estimator"] == {"kind": "binned-lsq"}
    gamma, a_b = [], []
    for s in jammed_states:
        f, alpha, clusters = s.joint_input()
        assert clusters is not None and clusters.max() < defaults["error_blocks"] ** 2
        options = dict(clusters=clusters, angular_bins=defaults["angular_bins"], offset=defaults["angular_offset"])
        mle = softshear.fit_joint(f, alpha, "mle", **options)
        fit = softshear.fit_joint(f, alpha, "binned-lsq", initial=mle.params, **options)
        assert fit.estimator == {"kind": "binned-lsq"}
        gamma.append(s.gamma)
        a_b.append(fit.params.a_b)
    assert_same_tanh(softshear.fit_tanh(gamma, a_b), summary["ab_fit"])


def test_per_bin_fits_and_their_tanh_fit_equal_summary(jammed_states, summary):
    defaults = softshear.analysis_defaults()
    gamma, amplitude = [], []
    for s in jammed_states:
        f, alpha, _ = s.joint_input(0)
        bins = softshear.fit_angular_bins(f, alpha, defaults["angular_bins"], defaults["angular_offset"])
        try:
            b = softshear.fit_bin_parameter(bins, "b")
        except (ValueError, softshear.FitError):
            continue
        gamma.append(s.gamma)
        amplitude.append(b.harmonic.amplitude)
    assert_same_tanh(softshear.fit_tanh(gamma, amplitude), summary["ab_bins_fit"])


def test_joint_input_is_the_normalised_contacts(small_run):
    s = small_run[25]
    f, alpha, _ = s.joint_input()
    fn, _ = softshear.normalise(s.contacts.f_n, s.contacts.f_t, s.contacts.alpha)
    assert (f == fn).all()
    assert (alpha == softshear.fold_angles(s.contacts.alpha - math.pi / 2)).all()


def test_analyse_returns_the_summary(small_run, summary, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(small_run.path, copy)
    again = softshear.analyse(copy)
    assert same(json.loads(json.dumps(again)), summary)
