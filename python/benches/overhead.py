"""What calling detune from Python costs, measured in one run on one machine.

1. `Evaluator.evaluate` at N candidates against `detune bench` at the same NP and backend:
   the Python overhead (array conversion, result arrays, the GIL hand-off) as a fraction.
2. scipy's differential_evolution through the vectorised adapter (one batch per generation)
   against the same DE scoring each candidate with a `detune simulate --json` process (what
   a Python user without the package does): time per generation.

    python python/benches/overhead.py --detune-bin target/release/detune --pop 1024 --reps 7
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

import detune
from detune.adapters import ScipyObjective, deb_scalar


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def python_evaluate(ev: detune.Evaluator, gains: np.ndarray) -> tuple:
    """One timed call: (wall time of `evaluate`, the backend's own time inside it)."""
    started = time.perf_counter()
    ev.evaluate(gains)
    return time.perf_counter() - started, ev.last_batch_s


def cli_bench(binary: str, backend: str, pop: int, duration: float) -> float:
    """One generation timed by `detune bench` (after its own warm-up), in a fresh process."""
    done = subprocess.run(
        [binary, "bench", "--backend", backend, "--pop", str(pop), "--duration", str(duration),
         "--reps", "1", "--threads", str(os.cpu_count()), "--ensemble", "none", "--json"],
        capture_output=True, text=True, check=True,
    )
    report = json.loads(done.stdout)
    rows = [r for r in report["rows"] if r["pop"] == pop and r["threads"] == os.cpu_count()]
    return rows[0]["generation_s"]


def simulate_process(binary: str, duration: float, gains: np.ndarray) -> float:
    done = subprocess.run(
        [binary, "simulate", "--json", "--duration", str(duration), "--gains",
         ",".join(repr(float(k)) for k in gains)],
        capture_output=True, text=True, check=True,
    )
    r = json.loads(done.stdout)
    return float(deb_scalar({"J": np.array([r["J"]]), "feasible": np.array([r["feasible"]]),
                             "violation": np.array([r["violation"]])})[0])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--detune-bin", default=os.environ.get("DETUNE_BIN", "target/release/detune"))
    p.add_argument("--backend", default="cpu-f64")
    p.add_argument("--pop", type=int, default=1024)
    p.add_argument("--duration", type=float, default=1500.0)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--scipy-popsize", type=int, default=5, help="scipy popsize (x 6 members)")
    p.add_argument("--scipy-generations", type=int, default=2)
    a = p.parse_args()
    sc = detune.Scenario("paper-circle", duration=a.duration)
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores; {time.strftime('%Y-%m-%d')}")
    print(f"scenario: {sc}")

    # Rounds alternate the two so that the machine's drift (a noisy shared host) falls on
    # both alike; the in-process overhead compares each call with its own backend time.
    ev = detune.Evaluator(sc, backend=a.backend)
    gains = detune.bench_gains(sc, a.pop)  # the very batch `detune bench` times
    ev.evaluate(gains)  # warm-up, as bench's
    py, inner, cli = [], [], []
    for _ in range(a.reps):
        wall, batch = python_evaluate(ev, gains)
        py.append(wall)
        inner.append(batch)
        cli.append(cli_bench(a.detune_bin, a.backend, a.pop, a.duration))
    overhead = [w / b - 1 for w, b in zip(py, inner)]
    med = statistics.median
    print(f"\n1. one generation of NP {a.pop} on {ev.backend}, {a.reps} alternating rounds "
          f"(median, min):")
    print(f"   detune bench                {med(cli):.4f} s  {min(cli):.4f} s")
    print(f"   Python Evaluator.evaluate   {med(py):.4f} s  {min(py):.4f} s")
    print(f"   ratio Python / bench        {med(py) / med(cli):.4f}    {min(py) / min(cli):.4f}")
    print(f"   in-process overhead of evaluate over its backend time: median "
          f"{100 * med(overhead):.3f} %, largest {100 * max(overhead):.3f} %")

    members = 6 * a.scipy_popsize
    f = ScipyObjective(sc, backend=a.backend)
    started = time.perf_counter()
    differential_evolution(f, f.bounds, vectorized=True, updating="deferred",
                           popsize=a.scipy_popsize, maxiter=a.scipy_generations, seed=0,
                           polish=False, tol=0.0)
    adapter = (time.perf_counter() - started) / f.calls
    started = time.perf_counter()
    result = differential_evolution(functools.partial(simulate_process, a.detune_bin, a.duration),
                                    f.bounds, updating="deferred", popsize=a.scipy_popsize,
                                    maxiter=a.scipy_generations, seed=0, polish=False, tol=0.0,
                                    workers=os.cpu_count() or 1)
    processes = (time.perf_counter() - started) / (result.nit + 1)
    print(f"\n2. scipy DE, {members} members, {a.scipy_generations} generations "
          f"({a.duration:g} s runs), time per generation:")
    print(f"   through the adapter (one batch)             {adapter:.4f} s")
    print(f"   through `detune simulate` processes "
          f"({os.cpu_count()} workers) {processes:.4f} s")
    print(f"   ratio                                       {processes / adapter:.1f}x")


if __name__ == "__main__":
    main()
