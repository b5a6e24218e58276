"""The estimators called from Python equal the Rust analysis of the same
run to the last bit: per state, the tables of analysis/ (the joint fit by
binned least squares started from the free MLE with cluster-robust errors,
the free MLE, the Fourier fit of the per-bin b, the Fourier and tensor
anisotropies); across states, the tanh fits of summary.json, or the reason
it gives for a fit the data do not determine."""

import csv
import json
import math
import shutil
from pathlib import Path

import pytest

import softshear


def table(run, name):
    with open(Path(run.path) / "analysis" / name, newline="") as f:
        rows = list(csv.DictReader(f))
    return {int(float(r["step"])): {k: float(v) for k, v in r.items()} for r in rows}


def bits(x: float, y: float) -> bool:
    """Equal to the last bit, NaN equal to NaN."""
    return (x != x and y != y) or (x == y and math.copysign(1, x) == math.copysign(1, y))


def same(a, b) -> bool:
    """JSON values equal to the last bit (NaN as null)."""
    nan_or_null = lambda x: x is None or (isinstance(x, float) and x != x)  # noqa: E731
    if nan_or_null(a) and nan_or_null(b):
        return True
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return bits(a, b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    return a == b


@pytest.fixture(scope="module")
def summary(small_run):
    return json.loads((Path(small_run.path) / "analysis" / "summary.json").read_text())


@pytest.fixture(scope="module")
def jammed_states(small_run):
    """The states the fits across states take: the jammed ones before the
    first unjammed one (all of the small run's)."""
    jammed = small_run.shear_log_arrays()["jammed"]
    states = small_run.load_all()
    out = []
    for s in states:
        if not jammed[s.step]:
            break
        out.append(s)
    assert len(out) == len(states)
    return out


@pytest.fixture(scope="module")
def refits(jammed_states):
    """Every state fitted from Python as the analysis fits it."""
    d = softshear.analysis_defaults()
    out = []
    for s in jammed_states:
        f, alpha, clusters = s.joint_input()
        assert clusters is not None and clusters.max() < d["error_blocks"] ** 2
        options = dict(clusters=clusters, angular_bins=d["angular_bins"], offset=d["angular_offset"])
        mle = softshear.fit_joint(f, alpha, "mle", **options)
        binned = softshear.fit_joint(f, alpha, "binned-lsq", initial=mle.params, **options)
        bins = softshear.fit_angular_bins(f, alpha, d["angular_bins"], d["angular_offset"])
        try:
            b = softshear.fit_bin_parameter(bins, "b")
        except (ValueError, softshear.FitError):
            b = None
        out.append((s, mle, binned, bins, b))
    return out


def check_tanh(what, x, y, summary, key):
    """The tanh fit of (x, y) against summary[key]: equal, or both absent
    for the same reason."""
    try:
        fit = softshear.fit_tanh(x, y)
        reason = fit.undetermined
    except (ValueError, softshear.FitError) as e:
        fit, reason = None, str(e)
    if summary[key] is None:
        assert reason is not None
        assert f"{what} tanh fit: {reason}" in summary["fit_failures"], (reason, summary["fit_failures"])
        return False
    assert reason is None
    mine = fit.to_dict()
    del mine["undetermined"]
    assert same(json.loads(json.dumps(mine)), summary[key]), (mine, summary[key])
    return True


def test_joint_fits_equal_the_analysis_tables(small_run, refits, summary):
    assert summary["ab_estimator"] == {"kind": "binned-least-squares"}
    rows = table(small_run, "fig5_params_vs_gamma.csv")
    assert sorted(rows) == [s.step for s, *_ in refits]
    for s, mle, binned, _, b in refits:
        row = rows[s.step]
        assert bits(row["gamma"], s.gamma)
        assert binned.estimator == {"kind": "binned-least-squares"}
        for name in ["nu", "b", "w", "delta", "a_b"]:
            assert bits(row[name], getattr(binned.params, name)), (s.step, name)
            assert bits(row[f"{name}_err"], getattr(binned.errors, name)), (s.step, name)
        assert bits(row["theta_b_deg"], math.degrees(binned.params.theta_b))
        assert bits(row["ks_distance"], binned.goodness.ks_distance)
        assert bits(row["a_b_mle"], mle.params.a_b)
        assert bits(row["a_b_mle_err"], mle.errors.a_b)
        if b is None:
            assert math.isnan(row["a_b_bins"])
        else:
            assert bits(row["a_b_bins"], b.harmonic.amplitude)
            assert bits(row["a_b_bins_err"], b.amplitude_err)


def test_anisotropies_equal_the_analysis_tables(small_run, jammed_states):
    rows = table(small_run, "fig1_anisotropies.csv")
    for s in jammed_states:
        c, row = s.contacts, rows[s.step]
        fourier = softshear.fourier_anisotropies(c.f_n, c.f_t, c.alpha)
        assert bits(row["fourier_a"], fourier.fabric.amplitude)
        assert bits(row["fourier_a_n"], fourier.normal.amplitude)
        assert bits(row["fourier_a_t"], fourier.tangential.amplitude)
        tensor = softshear.tensor_anisotropies(c.f_n, c.f_t, c.alpha, c.branch, stress=s.stress)
        assert bits(row["a"], tensor.tensor.a)
        assert bits(row["a_n"], tensor.tensor.a_n)
        assert bits(row["a_t"], tensor.tensor.a_t)
        assert bits(row["half_sum"], tensor.check.first_order)
        assert bits(row["stress_ratio"], s.shear_stress / s.pressure)


def test_tanh_fits_across_states_equal_the_summary(refits, summary):
    gamma = [s.gamma for s, *_ in refits]
    determined = [
        check_tanh("τ/p", gamma, [s.shear_stress / s.pressure for s, *_ in refits], summary, "stress_ratio_fit"),
        check_tanh("a_b", gamma, [binned.params.a_b for _, _, binned, _, _ in refits], summary, "ab_fit"),
        check_tanh("a_b (free MLE)", gamma, [mle.params.a_b for _, mle, _, _, _ in refits], summary, "ab_mle_fit"),
    ]
    with_b = [(s.gamma, b.harmonic.amplitude) for s, _, _, _, b in refits if b is not None]
    determined.append(check_tanh("a_b (per-bin b)", *zip(*with_b), summary, "ab_bins_fit"))
    # The small run is chosen so that both kinds are compared.
    assert determined[0] and determined[1] and not all(determined)


def test_joint_input_is_the_normalised_contacts(small_run):
    s = small_run[5]
    f, alpha, _ = s.joint_input()
    fn, _ = softshear.normalise(s.contacts.f_n, s.contacts.f_t, s.contacts.alpha)
    assert (f == fn).all()
    assert (alpha == softshear.fold_angles(s.contacts.alpha - math.pi / 2)).all()


def test_analyse_returns_the_summary_it_writes(tmp_path):
    out = tmp_path / "tiny"
    softshear.run({"packing": {"n": 200, "seed": 4}, "shear": {"gamma_max": 0.002}}, out, progress=False, analyse=False)
    assert not (out / "analysis").exists()
    returned = softshear.analyse(out)
    written = json.loads((out / "analysis" / "summary.json").read_text())
    assert same(json.loads(json.dumps(returned)), written)
    assert written["states"] == 5
    assert (out / "report.md").exists()
