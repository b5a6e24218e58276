"""Every array of a state equals the CSV export of the same state
(`softshear export --format csv`) to the last bit; the run's configuration
and shear log equal the files the command writes."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import softshear
from conftest import run_cli


def read_csv(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def column(header, rows, name, kind=float):
    k = header.index(name)
    return np.array([kind(r[k]) for r in rows])


def same_bits(a, b) -> bool:
    """Equal to the last bit (so 0.0 and -0.0 differ, NaN equals NaN)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and bool(np.all(a.view(np.uint64) == b.view(np.uint64)))


@pytest.fixture(scope="module")
def exported(small_run, cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    run_cli(cli, "export", small_run.path, "--format", "csv", "--out", str(out))
    return out


def test_every_state_equals_its_csv_export(small_run, exported):
    states = small_run.load_all()
    assert len(states) == len(small_run) == 11
    for s in states:
        header, rows = read_csv(exported / f"contacts_{s.step:04d}.csv")
        c = s.contacts
        assert len(rows) == len(c) > 0
        assert same_bits(column(header, rows, "gamma"), np.full(len(c), s.gamma))
        assert np.array_equal(column(header, rows, "i", int), c.i)
        assert np.array_equal(column(header, rows, "j", int), c.j)
        for name, values in [
            ("f_n", c.f_n),
            ("f_t", c.f_t),
            ("alpha", c.alpha),
            ("l_x", c.branch[:, 0]),
            ("l_y", c.branch[:, 1]),
            ("overlap", c.overlap),
            ("xi", c.xi),
        ]:
            assert same_bits(column(header, rows, name), values), (s.step, name)
        assert np.array_equal(column(header, rows, "sliding", int).astype(bool), c.sliding)
        header, rows = read_csv(exported / f"disks_{s.step:04d}.csv")
        assert len(rows) == len(s) == 500
        assert np.array_equal(column(header, rows, "id", int), np.arange(len(s)))
        for name, values in [
            ("radius", s.radii),
            ("x", s.positions[:, 0]),
            ("y", s.positions[:, 1]),
            ("theta", s.angles),
            ("vx", s.velocities[:, 0]),
            ("vy", s.velocities[:, 1]),
            ("omega", s.angular_velocities),
            ("fx", s.forces[:, 0]),
            ("fy", s.forces[:, 1]),
            ("torque", s.torques),
        ]:
            assert same_bits(column(header, rows, name), values), (s.step, name)


def test_indexing_iteration_and_load_all_agree(small_run):
    n = len(small_run)
    last = small_run[-1]
    assert last.step == n - 1
    one_by_one = [s.contacts.f_n for s in small_run]
    together = [s.contacts.f_n for s in small_run.load_all()]
    assert all(same_bits(a, b) for a, b in zip(one_by_one, together))
    with pytest.raises(IndexError, match="not stored"):
        small_run[n]
    assert small_run[0].gamma == 0.0


def test_configuration_and_shear_log_equal_the_files(small_run):
    root = Path(small_run.path)
    assert small_run.config == json.loads((root / "config.json").read_text())
    assert small_run.config["packing"]["n"] == 500
    log = small_run.shear_log_arrays()
    header, rows = read_csv(root / "shear.csv")
    assert np.array_equal(log["step"], np.arange(len(small_run)))
    for name in ["gamma", "aspect", "pressure", "shear_stress", "stress_ratio", "z", "mean_overlap"]:
        assert same_bits(log[name], column(header, rows, name)), name
    assert list(log["jammed"]) == [r[header.index("jammed")] == "true" for r in rows]


def test_state_scalars_equal_the_shear_log(small_run):
    log = small_run.shear_log_arrays()
    for s in (small_run[0], small_run[5], small_run[-1]):
        assert s.gamma == log["gamma"][s.step]
        assert s.ly / s.lx == log["aspect"][s.step]
        assert s.record == {k: v[s.step] for k, v in log.items()}
        # The log's stress is the running system's, summed over its pairs
        # in their order then; the state's is that of the system rebuilt
        # from the snapshot (the analysis's): equal up to that summation.
        assert s.pressure == pytest.approx(log["pressure"][s.step], rel=1e-13)
        assert s.shear_stress == pytest.approx(log["shear_stress"][s.step], rel=1e-11)


def test_shear_log_frame_when_pandas_is_installed(small_run):
    pandas = pytest.importorskip("pandas")
    frame = small_run.shear_log
    assert isinstance(frame, pandas.DataFrame)
    assert len(frame) == len(small_run)
    assert same_bits(frame["gamma"].to_numpy(), small_run.shear_log_arrays()["gamma"])


def test_contact_csv_reader_reads_the_export(small_run, exported):
    s = small_run[8]
    data = softshear.read_contacts_csv(exported / "contacts_0008.csv", extra=["gamma", "nope"])
    assert same_bits(data["f_n"], s.contacts.f_n)
    assert same_bits(data["f_t"], s.contacts.f_t)
    assert same_bits(data["alpha"], s.contacts.alpha)
    assert same_bits(data["branch"], s.contacts.branch)
    assert same_bits(data["gamma"], np.full(len(s.contacts), s.gamma))
    assert data["nope"] is None
