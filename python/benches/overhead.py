"""What calling detune from Python costs, measured in one run on one machine.

1. `Evaluator.evaluate` at N candidates against `detune bench` at the same NP and backend:
   the Python overhead (array conversion, result arrays, the GIL hand-off) as a fraction.
2. scipy's differential_evolution through the vectorised adapter (one batch per generation)
   against the same DE scoring each candidate with a `detune simulate --json` process (what
   a Python user without the package does): time per generation.

    python benches/overhead.py --detune-bin target/release/detune --pop 1024 --reps 5
"""

from __future__ import annotations

import argparse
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


def random_gains(sc: detune.Scenario, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    g = sc.lower + rng.random((n, 6)) * (sc.upper - sc.lower)
    g[:, 3], g[:, 4] = np.minimum(g[:, 3], g[:, 4]), np.maximum(g[:, 3], g[:, 4])
    return g


def python_evaluate(sc: detune.Scenario, backend: str, pop: int, reps: int) -> float:
    ev = detune.Evaluator(sc, backend=backend)
    gains = random_gains(sc, pop, seed=1)
    ev.evaluate(gains)  # warm-up, as bench's
    times = []
    for _ in range(reps):
        started = time.perf_counter()
        ev.evaluate(gains)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def cli_bench(binary: str, backend: str, pop: int, duration: float, reps: int) -> float:
    done = subprocess.run(
        [binary, "bench", "--backend", backend, "--pop", str(pop), "--duration", str(duration),
         "--reps", str(reps), "--ensemble", "none", "--json"],
        capture_output=True, text=True, check=True,
    )
    report = json.loads(done.stdout)
    rows = [r for r in report["rows"] if r["pop"] == pop and r.get("threads") != 1]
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

    py = python_evaluate(sc, a.backend, a.pop, a.reps)
    cli = cli_bench(a.detune_bin, a.backend, a.pop, a.duration, a.reps)
    print(f"\n1. one generation of NP {a.pop} on {a.backend} (median of {a.reps}):")
    print(f"   detune bench            {cli:.4f} s")
    print(f"   Python Evaluator        {py:.4f} s")
    print(f"   Python overhead         {100 * (py / cli - 1):+.2f} %")

    members = 6 * a.scipy_popsize
    f = ScipyObjective(sc, backend=a.backend)
    started = time.perf_counter()
    differential_evolution(f, f.bounds, vectorized=True, updating="deferred",
                           popsize=a.scipy_popsize, maxiter=a.scipy_generations, seed=0,
                           polish=False, tol=0.0)
    adapter = (time.perf_counter() - started) / f.calls
    processes = 0
    started = time.perf_counter()
    result = differential_evolution(lambda x: simulate_process(a.detune_bin, a.duration, x),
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
