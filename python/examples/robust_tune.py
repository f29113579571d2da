"""A robust tune over an ensemble of seas against the single-sea tune and the baseline, judged
on fresh seas that neither tune saw: each controller's mean and worst-decile J, and the
paired differences sea by sea with their 95 % bootstrap intervals (what `detune tune
--ensemble N --out-of-sample M` writes to robust.json).

    python examples/robust_tune.py --members 16 --out-of-sample 64 --generations 20
"""

from __future__ import annotations

import argparse
from typing import Any, Dict

import detune


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-circle")
    p.add_argument("--duration", type=float, default=None, help="run length [s]")
    p.add_argument("--members", type=int, default=16, help="seas each candidate is scored on")
    p.add_argument("--statistic", default="mean", help="mean, worst or worst-decile")
    p.add_argument("--out-of-sample", type=int, default=64, help="fresh seas for the verdict")
    p.add_argument("--pop", type=int, default=30)
    p.add_argument("--generations", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", default="auto")
    a = p.parse_args()
    sc = detune.Scenario(a.scenario, duration=a.duration)
    r = detune.tune(sc, pop=a.pop, generations=a.generations, seed=a.seed,
                    ensemble=a.members, ensemble_statistic=a.statistic,
                    out_of_sample=a.out_of_sample, backend=a.backend)
    verdict: Dict[str, Any] = r.out_of_sample or {}
    print(f"{sc!r}: tuned on {verdict['tuning_members']} seas ({a.statistic}), judged on "
          f"{verdict['out_of_sample_members']} fresh ones, {r.generations} generations on "
          f"{r.backend} in {r.wall_s:.1f} s")
    print(f"{'gains':24} {'mean J':>9} {'worst-10% J':>12} {'feasible':>9}")
    for row in verdict["results"]:
        j = row["J"]
        print(f"{row['label']:24} {j['mean']:9.3f} {j['worst_decile_mean']:12.3f} "
              f"{100 * row['feasible_fraction']:8.1f}%")
    print("paired J differences (negative: the first is better):")
    for d in verdict["paired"]:
        lo, hi = d["ci95"]
        print(f"  {d['controller']} - {d['versus']}: mean {d['mean']:.3f} [{lo:.3f}, {hi:.3f}], "
              f"better on {d['wins']}, worse on {d['losses']} of "
              f"{verdict['out_of_sample_members']}")


if __name__ == "__main__":
    main()
