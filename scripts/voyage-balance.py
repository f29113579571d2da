#!/usr/bin/env python3
"""How evenly `adapt --voyages N --mpi` shares its re-tuning work (docs/cluster.md, Balance).

    scripts/voyage-balance.py VOYAGES.json [--ranks 2,4,8]

Voyage i sails on rank i mod K. From a run's `voyages.json` this prints the spread of the
voyages' work and, for each K, the busiest rank's share of it over the mean share (1 is perfect
balance; the last rank to finish sets the wall time). The work is each voyage's whole wall time
(`sail_s`: fixed tunes unless given, re-tunes, closed loops) where the report records it (since
2026-12-24), else its mean re-tune wall time (every voyage of a run re-tunes as often), which
leaves the fixed tunes out.
"""

import argparse
import json
import statistics


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("path")
    parser.add_argument("--ranks", default="2,4,8")
    args = parser.parse_args()
    outcomes = json.load(open(args.path))["outcomes"]
    outcomes.sort(key=lambda o: o["index"])
    whole = all(o.get("sail_s", 0) > 0 for o in outcomes)
    work = [o["sail_s"] if whole else o["mean_retune_s"] for o in outcomes]
    what = "whole voyage (sail_s)" if whole else "mean re-tune (no sail_s recorded)"
    mean = statistics.mean(work)
    print(f"{len(work)} voyages, {what}: mean {mean:.3f} s, sd {statistics.stdev(work):.3f} s "
          f"(cv {statistics.stdev(work) / mean:.3f}), range {min(work):.3f}-{max(work):.3f} s")
    for ranks in (int(k) for k in args.ranks.split(",")):
        shares = [sum(work[i] for i in range(r, len(work), ranks)) for r in range(ranks)]
        print(f"{ranks} ranks: busiest share / mean share {max(shares) / (sum(work) / ranks):.3f} "
              f"({len(range(0, len(work), ranks))} voyages on the busiest by count)")


if __name__ == "__main__":
    main()
