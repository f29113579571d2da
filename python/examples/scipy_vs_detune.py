"""scipy's differential_evolution through detune's vectorised evaluator against detune's own
DE, at the same budget: the same population size, generations and random start (no baseline
member), on the same backend. Prints J, evaluations and time per generation of each.

    python examples/scipy_vs_detune.py --duration 1500 --pop 30 --generations 20
"""

from __future__ import annotations

import argparse
import time

from scipy.optimize import differential_evolution

import detune
from detune.adapters import ScipyObjective


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-circle")
    p.add_argument("--duration", type=float, default=None, help="run length [s]")
    p.add_argument("--pop", type=int, default=30, help="population (a multiple of 6 for scipy)")
    p.add_argument("--generations", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", default="cpu")
    a = p.parse_args()
    sc = detune.Scenario(a.scenario, duration=a.duration)
    baseline = detune.Evaluator(sc, backend="cpu").evaluate(sc.baseline_gains)["J"][0]
    print(f"{sc}: baseline J {baseline:.4f}")

    ours = detune.tune(
        sc, pop=a.pop, generations=a.generations, seed=a.seed, baseline=False,
        f=0.35, cr=0.85, backend=a.backend,
    )
    # wall_s is the DE run alone (the reference re-runs of the result are not in it).
    print(
        f"detune.tune      J {ours.J:.4f}  {ours.evaluations} evaluations  "
        f"{ours.wall_s / (ours.generations + 1):.3f} s per generation  ({ours.backend})"
    )

    f = ScipyObjective(sc, backend=a.backend)
    started = time.perf_counter()
    r = differential_evolution(
        f, f.bounds, vectorized=True, updating="deferred", popsize=max(1, a.pop // 6),
        maxiter=a.generations, mutation=0.35, recombination=0.85, init="random",
        seed=a.seed, polish=False, tol=0.0,
    )
    scipy_s = time.perf_counter() - started
    j = detune.Evaluator(sc, backend="cpu").evaluate(r.x)["J"][0]
    print(
        f"scipy DE         J {j:.4f}  {f.candidates} evaluations  "
        f"{scipy_s / f.calls:.3f} s per generation  ({f.evaluator.backend})"
    )


if __name__ == "__main__":
    main()
