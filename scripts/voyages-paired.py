#!/usr/bin/env python3
"""Paired J difference between two `adapt --voyages` runs of the same voyages (docs/adapt.md).

    scripts/voyages-paired.py A/voyages.json B/voyages.json [CONTROLLER]

CONTROLLER is the index in each voyage's `runs` (default 3, the adaptive voyage). Prints the
mean and median of J(A) - J(B) voyage by voyage, a 95 % percentile bootstrap interval of the
mean (2 000 resamples of the voyages, Python's generator seeded with 0) and how many voyages
each run wins. Negative: A is better. Then each run's re-tune wall times: the mean over voyages
of each voyage's mean re-tune, and the slowest re-tune of any voyage (one core's time).
"""
import json
import random
import sys


def costs(path, controller):
    report = json.load(open(path))
    return {o["index"]: o["runs"][controller]["J"] for o in report["outcomes"]}


def main():
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    controller = int(sys.argv[3]) if len(sys.argv) == 4 else 3
    a, b = (costs(p, controller) for p in sys.argv[1:3])
    if a.keys() != b.keys():
        sys.exit("the two runs hold different voyages")
    d = [a[i] - b[i] for i in sorted(a)]
    n = len(d)
    rng = random.Random(0)
    means = sorted(sum(rng.choice(d) for _ in d) / n for _ in range(2000))
    ordered = sorted(d)
    median = ordered[n // 2] if n % 2 else (ordered[n // 2 - 1] + ordered[n // 2]) / 2
    print(f"{n} voyages: mean {sum(d) / n:+.2f} [{means[50]:+.2f}, {means[1950]:+.2f}], "
          f"median {median:+.2f}; A better on {sum(x < 0 for x in d)}, "
          f"B better on {sum(x > 0 for x in d)}")
    for name, path in zip("AB", sys.argv[1:3]):
        outcomes = json.load(open(path))["outcomes"]
        mean = sum(o["mean_retune_s"] for o in outcomes) / len(outcomes)
        slowest = max(o["max_retune_s"] for o in outcomes)
        print(f"{name}: re-tunes {mean:.2f} s on average, slowest {slowest:.2f} s")


main()
