#!/usr/bin/env python3
"""A detune JSON or CSV file without what depends on timing, threads or folders, to compare two
runs.

    scripts/untimed.py FILE        prints FILE's JSON so cleaned, keys sorted; a .csv FILE
                                   without its timing columns (history.csv's phase times,
                                   gains.csv's wall_s and real_time_factor)

Imported by scripts/rerun-adapt.py; scripts/same-results.sh runs it on each file it compares.
"""
import csv
import json
import re
import sys

TIMING = re.compile(r"(wall|time_s|evaluation_time|instance_steps|real_time_factor|overhead|"
                    r"run_dir|backend|_s$)")
KEEP = {"t_s", "dt_s", "duration_s", "at_s", "settling_time_s", "settling_after_change_s",
        "first_change_s", "retune_every_s", "horizon_s", "track_bound_after_s", "changes_at_s"}


def timed(key):
    return key not in KEEP and bool(TIMING.search(key))


def untimed(value):
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if not timed(k)}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


def untimed_csv(path):
    rows = list(csv.reader(open(path, newline="")))
    kept = [i for i, name in enumerate(rows[0] if rows else []) if not timed(name)]
    return "\n".join(",".join(row[i] for i in kept) for row in rows)


if __name__ == "__main__":
    if sys.argv[1].endswith(".csv"):
        print(untimed_csv(sys.argv[1]))
    else:
        print(json.dumps(untimed(json.load(open(sys.argv[1]))), indent=1, sort_keys=True))
