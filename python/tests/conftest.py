"""Shared fixtures: short scenarios (the dev-profile build is slow) and the command line
binary the Python results are compared with."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
from pathlib import Path
from typing import Any, Dict, List

import numpy as np
import pytest

import detune

REPO = Path(__file__).resolve().parents[2]

#: A run long enough to settle and to count track-bound violations (t_D is clamped to it).
SHORT_S = 300.0


def optional(module: str) -> Any:
    """An optional test dependency; `.ci/run` installs them all and sets
    DETUNE_REQUIRE_OPTIONAL=1, so a missing one fails there instead of skipping."""
    if os.environ.get("DETUNE_REQUIRE_OPTIONAL") == "1":
        return importlib.import_module(module)
    return pytest.importorskip(module)


def detune_bin() -> Path:
    """The `detune` binary: $DETUNE_BIN, else the workspace's debug build. A missing binary
    fails the comparison tests (build it with `cargo build`); they are never skipped."""
    given = os.environ.get("DETUNE_BIN")
    path = Path(given) if given else REPO / "target" / "debug" / "detune"
    if not path.is_file():
        pytest.fail(f"no detune binary at {path}: run `cargo build` or set DETUNE_BIN")
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(detune_bin()), *args], capture_output=True, text=True, check=False
    )


def cli_json(*args: str) -> Dict[str, Any]:
    done = run_cli(*args)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def random_gains(scenario: detune.Scenario, n: int, seed: int) -> np.ndarray:
    """`n` gain vectors drawn uniformly in the scenario's search box, k3 <= k4."""
    rng = np.random.default_rng(seed)
    lo, hi = scenario.lower, scenario.upper
    g = lo + rng.random((n, detune.GENES)) * (hi - lo)
    k3, k4 = np.minimum(g[:, 3], g[:, 4]), np.maximum(g[:, 3], g[:, 4])
    g[:, 3], g[:, 4] = k3, k4
    return g


def gains_flag(row: np.ndarray) -> List[str]:
    return ["--gains", ",".join(repr(float(k)) for k in row)]


@pytest.fixture(scope="session")
def short() -> detune.Scenario:
    return detune.Scenario("paper-circle", duration=SHORT_S)


@pytest.fixture(scope="session")
def cpu(short: detune.Scenario) -> detune.Evaluator:
    return detune.Evaluator(short, backend="cpu", threads=2)


def without_times(report: Dict[str, Any]) -> Dict[str, Any]:
    """A voyages report without the wall times, which differ between any two runs."""
    out = dict(report)
    out["outcomes"] = [{k: v for k, v in o.items()
                        if k not in ("mean_retune_s", "max_retune_s", "sail_s")}
                       for o in report["outcomes"]]
    return out
