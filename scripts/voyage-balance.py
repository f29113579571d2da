#!/usr/bin/env python3
"""How evenly `adapt --voyages N --mpi` shares its re-tuning work (docs/cluster.md, Balance).

    scripts/voyage-balance.py VOYAGES.json [--ranks 2,4,8]

Voyage i sails on rank i mod K. Every voyage of a run re-tunes as often (one duration, one
T_r), so its re-tuning work is its mean re-tune wall time times that count. From a run's
`voyages.json` this prints the spread of the voyages' mean re-tune time and, for
each K, the busiest rank's share of that time over the mean share (1 is perfect balance; the
last rank to finish sets the wall time). The departure and oracle tunes are not in it: a run
given `--fixed-from` skips them, and their wall times are not recorded.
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
    work = [o["mean_retune_s"] for o in outcomes]
    mean = statistics.mean(work)
    print(f"{len(work)} voyages: mean re-tune {mean:.3f} s, sd {statistics.stdev(work):.3f} s "
          f"(cv {statistics.stdev(work) / mean:.3f}), range {min(work):.3f}-{max(work):.3f} s")
    for ranks in (int(k) for k in args.ranks.split(",")):
        shares = [sum(work[i] for i in range(r, len(work), ranks)) for r in range(ranks)]
        print(f"{ranks} ranks: busiest share / mean share {max(shares) / (sum(work) / ranks):.3f} "
              f"({len(range(0, len(work), ranks))} voyages on the busiest by count)")


if __name__ == "__main__":
    main()
