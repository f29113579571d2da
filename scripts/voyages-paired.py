#!/usr/bin/env python3
"""Paired J difference between two `adapt --voyages` runs of the same voyages (docs/adapt.md).

    scripts/voyages-paired.py A/voyages.json B/voyages.json [A2/voyages.json B2/voyages.json ...]
                              [--controller N] [--versus M] [--voyages FROM:TO] [--except I,J]

Each pair of files is two runs of the same voyages; several pairs (e.g. two fresh sets drawn
with different seeds) are pooled voyage by voyage. `--controller` is the index in each voyage's
`runs` (default 3, the adaptive voyage) and `--versus` the index on B's side (default the same;
e.g. A = B with `--versus 1` pairs the adaptive voyage with the departure-tuned gains);
`--voyages FROM:TO` keeps the voyages of index FROM to TO - 1 (e.g. those a resumed run added),
and `--except I,J` leaves those voyages out (e.g. to see how much one voyage carries the mean).
Prints the mean and median of J(A) - J(B) voyage by
voyage, a 95 % percentile bootstrap interval of the mean (2 000 resamples of the voyages,
Python's generator seeded with 0) and how many voyages each side wins. Negative: A is better.
Then each file's re-tune wall times: the mean over voyages of each voyage's mean re-tune, and
the slowest re-tune of any voyage (one core's time).
"""
import argparse
import json
import random


def costs(path, controller, kept):
    report = json.load(open(path))
    return {o["index"]: o["runs"][controller]["J"] for o in report["outcomes"]
            if kept(o["index"])}


def index_range(text):
    start, _, stop = text.partition(":")
    try:
        return range(int(start or 0), int(stop) if stop else 2**63)
    except ValueError:
        raise argparse.ArgumentTypeError(f"FROM:TO, two whole numbers (not {text!r})")


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("paths", nargs="+")
    parser.add_argument("--controller", type=int, default=3)
    parser.add_argument("--versus", type=int)
    parser.add_argument("--voyages", type=index_range, default=range(0, 2**63))
    parser.add_argument("--except", dest="left_out", default="",
                        type=lambda t: {int(i) for i in t.split(",") if i})
    args = parser.parse_args()
    def kept(index):
        return index in args.voyages and index not in args.left_out

    if len(args.paths) % 2:
        parser.error("the files come in pairs: A B [A2 B2 ...]")
    d = []
    for a_path, b_path in zip(args.paths[::2], args.paths[1::2]):
        versus = args.controller if args.versus is None else args.versus
        a = costs(a_path, args.controller, kept)
        b = costs(b_path, versus, kept)
        if a.keys() != b.keys():
            parser.error(f"{a_path} and {b_path} hold different voyages")
        d += [a[i] - b[i] for i in sorted(a)]
    n = len(d)
    if n == 0:
        parser.error("no voyage is left by --voyages and --except")
    rng = random.Random(0)
    means = sorted(sum(rng.choice(d) for _ in d) / n for _ in range(2000))
    ordered = sorted(d)
    median = ordered[n // 2] if n % 2 else (ordered[n // 2 - 1] + ordered[n // 2]) / 2
    print(f"{n} voyages: mean {sum(d) / n:+.2f} [{means[50]:+.2f}, {means[1950]:+.2f}], "
          f"median {median:+.2f}; A better on {sum(x < 0 for x in d)}, "
          f"B better on {sum(x > 0 for x in d)}")
    for i, path in enumerate(args.paths):
        outcomes = [o for o in json.load(open(path))["outcomes"] if kept(o["index"])]
        mean = sum(o["mean_retune_s"] for o in outcomes) / len(outcomes)
        slowest = max(o["max_retune_s"] for o in outcomes)
        print(f"{'AB'[i % 2]}{i // 2 + 1 if len(args.paths) > 2 else ''} ({path}): re-tunes "
              f"{mean:.2f} s on average, slowest {slowest:.2f} s")


main()
