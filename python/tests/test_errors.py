"""Errors: bad input raises ValueError with the Rust message, a bad
configuration ConfigError (a ValueError) naming the field, a stored file
that fails its checks IntegrityError naming the file."""

import shutil
from pathlib import Path

import numpy as np
import pytest

import softshear

F = np.array([1.0, 2.0, 0.5, 1.5])
T = np.array([0.1, -0.2, 0.05, 0.0])
A = np.array([0.1, 1.0, 2.0, 3.0])


def test_nan_force_is_a_value_error_naming_the_contact():
    f = F.copy()
    f[2] = np.nan
    with pytest.raises(ValueError, match=r"contact 2: field `f_n` = NaN is invalid"):
        softshear.fourier_anisotropies(f, T, A)
    with pytest.raises(ValueError, match=r"contact 2: field `f_n`"):
        softshear.normalise(f, T, A)


def test_negative_force_is_a_value_error():
    f = F.copy()
    f[1] = -1.0
    with pytest.raises(ValueError, match=r"contact 1: field `f_n` = -1 is invalid"):
        softshear.fourier_anisotropies(f, T, A)


def test_mismatched_lengths_are_a_value_error():
    with pytest.raises(ValueError, match=r"has length 3, expected 4"):
        softshear.fourier_anisotropies(F, T, A[:3])
    with pytest.raises(ValueError, match=r"length"):
        softshear.fit_joint(F, A[:3])
    with pytest.raises(ValueError, match=r"length"):
        softshear.fit_tanh([0.0, 0.1], [0.0])


def test_bad_parameters_are_value_errors():
    with pytest.raises(ValueError, match=r"unknown estimator"):
        softshear.fit_joint(F, A, estimator="least-squares")
    with pytest.raises(ValueError, match=r"fixed δ must be finite and > 1"):
        softshear.fit_joint(F, A, estimator="fixed-delta=0.5")
    with pytest.raises(ValueError, match=r"need at least one bin"):
        softshear.histogram(F, bins=0)
    with pytest.raises(ValueError, match=r"one-dimensional"):
        softshear.histogram(np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        softshear.stress_tensor(F, T, A, np.ones((4, 3)), 10.0)
    with pytest.raises(ValueError, match=r"expected \"nu\", \"b\", \"w\" or \"delta\""):
        softshear.fit_bin_parameter([], "a")
    with pytest.raises(ValueError, match=r"need at least"):
        softshear.fit_stretched_exp(F)


def test_bad_configuration_is_a_config_error_naming_the_field(tmp_path):
    with pytest.raises(softshear.ConfigError, match=r"unknown field `N`"):
        softshear.run({"packing": {"N": 300}}, tmp_path / "a", progress=False)
    with pytest.raises(ValueError, match=r"`mu`"):
        softshear.resolve_config({"contact": {"mu": -1.0}})
    with pytest.raises(softshear.ConfigError):
        softshear.resolve_config({"contact": {"mu": float("nan")}})
    path = tmp_path / "c.toml"
    path.write_text("[packing]\nn = 'many'\n")
    with pytest.raises(softshear.ConfigError, match=r"c\.toml"):
        softshear.run(path, tmp_path / "b", progress=False)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    assert softshear.resolve_config({"packing": {"n": 500}})["packing"]["n"] == 500


def test_a_run_of_another_configuration_is_refused(small_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(small_run.path, copy)
    config = small_run.config
    config["contact"]["mu"] = 0.3
    with pytest.raises(softshear.ConfigError, match=r"different configuration"):
        softshear.run(config, copy, progress=False)


def test_corrupt_state_is_an_integrity_error(small_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(small_run.path, copy)
    state = copy / "states" / "state_0005.bin"
    data = bytearray(state.read_bytes())
    data[len(data) // 2] ^= 0x40
    state.write_bytes(bytes(data))
    run = softshear.open_run(copy)
    run[4]
    with pytest.raises(softshear.IntegrityError, match=r"state_0005\.bin.*checksum"):
        run[5]
    with pytest.raises(softshear.IntegrityError, match=r"state_0005\.bin"):
        run.load_all()


def test_foreign_and_missing_states_are_integrity_errors(small_run, tmp_path):
    other = softshear.run(
        {"packing": {"n": 100, "seed": 3}, "shear": {"gamma_max": 0.001}}, tmp_path / "other", progress=False, analyse=False
    )
    copy = tmp_path / "copy"
    shutil.copytree(small_run.path, copy)
    shutil.copy(Path(other.path) / "states" / "state_0001.bin", copy / "states" / "state_0001.bin")
    with pytest.raises(softshear.IntegrityError, match=r"state_0001\.bin.*another configuration"):
        softshear.open_run(copy)
    (copy / "states" / "state_0001.bin").unlink()
    with pytest.raises(softshear.IntegrityError, match=r"state_0001\.bin.*missing"):
        softshear.open_run(copy)
    with pytest.raises(softshear.SoftshearError):
        softshear.open_run(tmp_path / "nothing")


def test_exceptions_derive_as_documented():
    assert issubclass(softshear.IntegrityError, softshear.SoftshearError)
    assert issubclass(softshear.LockedError, softshear.SoftshearError)
    assert issubclass(softshear.FitError, softshear.SoftshearError)
    assert issubclass(softshear.ConfigError, ValueError)
