"""A run started from Python and interrupted (KeyboardInterrupt from the
progress callback, or SIGINT) resumes to the same states: every state file
byte for byte that of the uninterrupted run."""

import os
import signal
import threading
from pathlib import Path

import pytest

import softshear

# 21 states of 300 disks (the simulation alone: a few seconds).
SHORT = {"packing": {"n": 300, "seed": 7}, "shear": {"gamma_max": 0.01}}


def state_bytes(path) -> dict:
    states = Path(path) / "states"
    return {p.name: p.read_bytes() for p in sorted(states.glob("state_*.bin"))}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted") / "run"
    events = []
    run = softshear.run(SHORT, out, progress=events.append, analyse=False)
    return run, events


def test_progress_reports_every_step(uninterrupted):
    run, events = uninterrupted
    kinds = [e["event"] for e in events]
    assert kinds[0] == "compression_start"
    assert kinds.count("shear_start") == 1
    shear = [e for e in events if e["event"] == "shear_state"]
    assert len(shear) == len(run) == 21  # state 0 (the compressed state) too
    assert [e["step"] for e in shear] == list(range(21))
    log = run.shear_log_arrays()
    assert [e["gamma"] for e in shear] == list(log["gamma"])
    steps = [e for e in events if e["event"] == "compression_step"]
    assert steps and all("packing_fraction" in e and "mean_overlap" in e for e in steps)


def test_keyboard_interrupt_from_the_callback_stops_and_resumes(uninterrupted, tmp_path):
    out = tmp_path / "run"

    def stop_at_state_7(event):
        if event["event"] == "shear_state" and event["step"] == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        softshear.run(SHORT, out, progress=stop_at_state_7, analyse=False)
    stored = state_bytes(out)
    assert len(stored) == 8  # states 0 … 7: the state being reported is stored
    assert not (out / "analysis").exists()
    resumed = softshear.run(SHORT, out, progress=False, analyse=False)
    assert len(resumed) == 21
    assert state_bytes(out) == state_bytes(uninterrupted[0].path)


def test_keyboard_interrupt_during_compression_resumes(uninterrupted, tmp_path):
    out = tmp_path / "run"

    def stop_in_compression(event):
        if event["event"] == "compression_step" and event["step"] == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        softshear.run(SHORT, out, progress=stop_in_compression, analyse=False)
    assert state_bytes(out) == {}
    softshear.run(SHORT, out, progress=False, analyse=False)
    assert state_bytes(out) == state_bytes(uninterrupted[0].path)


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(), reason="signals reach the main thread")
def test_sigint_stops_and_resumes(uninterrupted, tmp_path):
    out = tmp_path / "run"
    sent = []

    def interrupt_once(event):
        if event["event"] == "shear_state" and not sent:
            sent.append(event["step"])
            # A real Ctrl-C: the signal, handled by Python's default handler.
            os.kill(os.getpid(), signal.SIGINT)

    # Python's own handler (a shell may start a background job with SIGINT
    # ignored, and Python then leaves it ignored).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            softshear.run(SHORT, out, progress=interrupt_once, analyse=False)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert 0 < len(state_bytes(out)) < 21
    softshear.run(SHORT, out, progress=False, analyse=False)
    assert state_bytes(out) == state_bytes(uninterrupted[0].path)


def test_any_exception_from_the_callback_stops_the_run(tmp_path):
    class Boom(Exception):
        pass

    def boom(event):
        if event["event"] == "shear_start":
            raise Boom("from the callback")

    with pytest.raises(Boom, match="from the callback"):
        softshear.run(SHORT, tmp_path / "run", progress=boom, analyse=False)
    # Raised at the start of the shear: the run stops at the next stored
    # state, state 1.
    assert len(state_bytes(tmp_path / "run")) == 2


def test_results_do_not_depend_on_threads(uninterrupted, tmp_path):
    softshear.run(SHORT, tmp_path / "one", progress=False, analyse=False, threads=1)
    assert state_bytes(tmp_path / "one") == state_bytes(uninterrupted[0].path)


def test_tqdm_bar_when_installed(tmp_path, capsys):
    pytest.importorskip("tqdm")
    softshear.run({"packing": {"n": 100, "seed": 2}, "shear": {"gamma_max": 0.001}}, tmp_path / "r", analyse=False)
    err = capsys.readouterr().err
    assert "compression" in err and "shear" in err
