#!/usr/bin/env python3
"""A detune JSON file without what depends on timing, threads or folders, to compare two runs.

    scripts/untimed.py FILE        prints FILE's JSON so cleaned, keys sorted

Imported by scripts/rerun-adapt.py; scripts/same-results.sh runs it on each file it compares.
"""
import json
import re
import sys

TIMING = re.compile(r"(wall|time_s|evaluation_time|instance_steps|real_time_factor|overhead|"
                    r"run_dir|backend|_s$)")
KEEP = {"t_s", "dt_s", "duration_s", "at_s", "settling_time_s", "settling_after_change_s",
        "first_change_s", "retune_every_s", "horizon_s", "track_bound_after_s", "changes_at_s"}


def untimed(value):
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if k in KEEP or not TIMING.search(k)}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


if __name__ == "__main__":
    print(json.dumps(untimed(json.load(open(sys.argv[1]))), indent=1, sort_keys=True))
