"""Drawn voyages that survive Ctrl-C and grow: the report is kept in a JSON file, and each run
continues from it, sailing only the voyages it lacks.

    python examples/voyages_in_stages.py --voyages 8 --report voyages.json    # Ctrl-C at will
    python examples/voyages_in_stages.py --voyages 8 --report voyages.json    # finishes them
    python examples/voyages_in_stages.py --voyages 16 --report voyages.json   # 8 more

Every run must be given the same settings (the voyages' seed, the re-tuning options); a report
of other settings is refused with the setting that differs. The result equals one run of as
many voyages, the wall times aside.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any, Dict, Optional

import detune


def save(report: Dict[str, Any], path: Path) -> None:
    """Writes the report whole or not at all, so a second Ctrl-C cannot leave half a file."""
    partial = path.with_name(path.name + ".part")
    partial.write_text(json.dumps(report, indent=1))
    os.replace(partial, path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-circle-changing")
    p.add_argument("--voyages", type=int, default=8)
    p.add_argument("--voyage-seed", type=int, default=1)
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--retune-every", type=float, default=None)
    p.add_argument("--horizon", type=float, default=None)
    p.add_argument("--pop", type=int, default=None)
    p.add_argument("--generations", type=int, default=None)
    p.add_argument("--offline-generations", type=int, default=None)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--report", type=Path, default=Path("voyages.json"))
    a = p.parse_args()
    sc = (detune.Scenario(a.scenario) if a.duration is None
          else detune.Scenario(a.scenario, duration=a.duration))
    finished: Optional[Dict[str, Any]] = (
        json.loads(a.report.read_text()) if a.report.is_file() else None)
    if finished is not None:
        print(f"{len(finished['outcomes'])} voyages already in {a.report}")
    try:
        report = detune.voyages(
            sc, a.voyages, voyage_seed=a.voyage_seed, retune_every=a.retune_every,
            horizon=a.horizon, pop=a.pop, generations=a.generations,
            offline_generations=a.offline_generations, threads=a.threads, finished=finished,
            callback=lambda o: print(f"voyage {o['index']} finished", flush=True))
    except ValueError as e:
        # Most often a report of other settings: say so without a traceback.
        raise SystemExit(f"error: {e}\n(the report is {a.report}: give the settings it was "
                         "sailed with, or another --report)")
    except KeyboardInterrupt as e:
        kept = getattr(e, "report", None)
        if kept is not None:
            save(kept, a.report)
            print(f"interrupted: {len(kept['outcomes'])} voyages kept in {a.report}; run again "
                  "to continue")
        raise SystemExit(130)
    save(report, a.report)
    for d in report["paired"]:
        print(f"{d['controller']} - {d['versus']}: mean J {d['mean']:+.2f} "
              f"[{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}], better on {d['wins']} of "
              f"{len(report['outcomes'])}")


if __name__ == "__main__":
    main()
