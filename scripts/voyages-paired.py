#!/usr/bin/env python3
"""Paired J difference between two `adapt --voyages` runs of the same voyages (docs/adapt.md).

    scripts/voyages-paired.py A/voyages.json B/voyages.json [A2/voyages.json B2/voyages.json ...]
                              [--controller N] [--versus M]

Each pair of files is two runs of the same voyages; several pairs (e.g. two fresh sets drawn
with different seeds) are pooled voyage by voyage. `--controller` is the index in each voyage's
`runs` (default 3, the adaptive voyage) and `--versus` the index on B's side (default the same;
e.g. A = B with `--versus 1` pairs the adaptive voyage with the departure-tuned gains). Prints the mean and median of J(A) - J(B) voyage by
voyage, a 95 % percentile bootstrap interval of the mean (2 000 resamples of the voyages,
Python's generator seeded with 0) and how many voyages each side wins. Negative: A is better.
Then each file's re-tune wall times: the mean over voyages of each voyage's mean re-tune, and
the slowest re-tune of any voyage (one core's time).
"""
import argparse
import json
import random


def costs(path, controller):
    report = json.load(open(path))
    return {o["index"]: o["runs"][controller]["J"] for o in report["outcomes"]}


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("paths", nargs="+")
    parser.add_argument("--controller", type=int, default=3)
    parser.add_argument("--versus", type=int)
    args = parser.parse_args()
    if len(args.paths) % 2:
        parser.error("the files come in pairs: A B [A2 B2 ...]")
    d = []
    for a_path, b_path in zip(args.paths[::2], args.paths[1::2]):
        versus = args.controller if args.versus is None else args.versus
        a, b = costs(a_path, args.controller), costs(b_path, versus)
        if a.keys() != b.keys():
            parser.error(f"{a_path} and {b_path} hold different voyages")
        d += [a[i] - b[i] for i in sorted(a)]
    n = len(d)
    rng = random.Random(0)
    means = sorted(sum(rng.choice(d) for _ in d) / n for _ in range(2000))
    ordered = sorted(d)
    median = ordered[n // 2] if n % 2 else (ordered[n // 2 - 1] + ordered[n // 2]) / 2
    print(f"{n} voyages: mean {sum(d) / n:+.2f} [{means[50]:+.2f}, {means[1950]:+.2f}], "
          f"median {median:+.2f}; A better on {sum(x < 0 for x in d)}, "
          f"B better on {sum(x > 0 for x in d)}")
    for i, path in enumerate(args.paths):
        outcomes = json.load(open(path))["outcomes"]
        mean = sum(o["mean_retune_s"] for o in outcomes) / len(outcomes)
        slowest = max(o["max_retune_s"] for o in outcomes)
        print(f"{'AB'[i % 2]}{i // 2 + 1 if len(args.paths) > 2 else ''} ({path}): re-tunes "
              f"{mean:.2f} s on average, slowest {slowest:.2f} s")


main()
