"""Fixtures of the Python tests: one small run made from Python (shared by
the tests), and the `softshear` command, whose exports and analysis are the
independent outputs the bindings are compared with.

The command is $SOFTSHEAR_BIN, else target/release/softshear or
target/debug/softshear of the repository. Without it the tests that need
it are skipped, except under CI (CI set), where they fail.
"""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

import softshear

REPO = Path(__file__).resolve().parents[2]

# A few hundred disks, 11 states (γ ≤ 0.01 in steps of 10⁻³): every state
# jammed, enough contacts per angular bin for the per-bin fits, the τ/p and
# a_b tanh fits determined (the per-bin b's is not: its failure is compared).
# The analysis of these 11 states takes about 20 s.
SMALL = {"packing": {"n": 500, "seed": 7}, "shear": {"gamma_max": 0.01, "dgamma": 0.001}}


def in_ci() -> bool:
    return os.environ.get("CI", "") not in ("", "0", "false")


@pytest.fixture(scope="session")
def cli() -> str:
    candidates = [os.environ.get("SOFTSHEAR_BIN")] + [
        str(REPO / "target" / p / "softshear") for p in ("release", "debug")
    ]
    for c in candidates:
        if c and os.access(c, os.X_OK):
            return c
    found = shutil.which("softshear")
    if found:
        return found
    message = "the softshear command is not built (cargo build --bin softshear, or set SOFTSHEAR_BIN)"
    if in_ci():
        pytest.fail(message)
    pytest.skip(message)


@pytest.fixture(scope="session")
def small_run(tmp_path_factory) -> softshear.Run:
    """The small run, made from Python and analysed (summary.json)."""
    out = tmp_path_factory.mktemp("runs") / "small"
    return softshear.run(SMALL, out, progress=False)


def run_cli(cli: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([cli, *args], check=True, capture_output=True, text=True)
