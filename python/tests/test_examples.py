"""Every script in python/examples runs as its docstring says, on short runs, and prints what
the library computes (voyages_in_stages.py is exercised with Ctrl-C in test_concurrency.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import List

import detune
from conftest import optional

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, args: List[str], cwd: Path) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                          text=True, timeout=600, check=False, cwd=cwd)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_every_example_is_tested_here():
    tested = {"plot_trajectory.py", "scipy_vs_detune.py", "robust_tune.py",
              "voyages_in_stages.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_plot_trajectory_draws_the_tuned_and_the_baseline_runs(tmp_path):
    optional("matplotlib")
    out = run_example("plot_trajectory.py", ["--pop", "8", "--generations", "2", "--backend",
                                             "cpu", "--out", "tuned.png"], tmp_path)
    assert "figure tuned.png" in out, out
    figure = (tmp_path / "tuned.png").read_bytes()
    assert figure.startswith(b"\x89PNG\r\n\x1a\n") and len(figure) > 20_000


def test_scipy_vs_detune_reports_both_optimisers_at_the_same_budget(tmp_path):
    optional("scipy")
    out = run_example("scipy_vs_detune.py", ["--duration", "100", "--pop", "12",
                                             "--generations", "3"], tmp_path)
    lines = {line.split()[0]: line.split() for line in out.splitlines()
             if line.startswith(("detune.tune", "scipy"))}
    assert set(lines) == {"detune.tune", "scipy"}, out
    # NP 12 x (1 + 3 generations) candidates each; J is finite and below the baseline's.
    baseline = float(out.split("baseline J ")[1].split()[0])
    for words in lines.values():
        j = float(words[words.index("J") + 1])
        assert 0 < j <= baseline, out
        assert words[words.index("evaluations") - 1] == "48", out


def test_robust_tune_prints_the_out_of_sample_verdict_the_library_gives(tmp_path):
    args = ["--duration", "200", "--members", "4", "--out-of-sample", "8", "--pop", "8",
            "--generations", "3", "--backend", "cpu"]
    out = run_example("robust_tune.py", args, tmp_path)
    direct = detune.tune(detune.Scenario("paper-circle", duration=200.0), pop=8, generations=3,
                         seed=0, ensemble=4, ensemble_statistic="mean", out_of_sample=8,
                         backend="cpu")
    assert direct.out_of_sample is not None
    for row in direct.out_of_sample["results"]:
        printed = [line.split() for line in out.splitlines() if line.startswith(row["label"])]
        assert len(printed) == 1, out
        assert printed[0][1] == f"{row['J']['mean']:.3f}", out
        assert printed[0][2] == f"{row['J']['worst_decile_mean']:.3f}", out
    assert out.count(" of 8") == 3, out
