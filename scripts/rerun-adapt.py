#!/usr/bin/env python3
"""Sails an `adapt` run folder again with today's binary and checks it gives the same results
(docs/adapt.md §Reproducing a run).

    scripts/rerun-adapt.py DIR [--out OUT] [--binary PATH] [-- EXTRA DETUNE FLAGS]

DIR is an `adapt --voyages` folder (voyages.json) or a one-voyage `adapt` folder (summary.json).
The command line is built from that file: every re-tuning setting it records (so a run made
under earlier defaults is sailed under those, not today's), the voyages' count and seed, and the
departure and oracle gains it had (`--fixed-from DIR`, or `--departure-gains` and
`--offline-gains`). The scenario is DIR/config.toml where the folder has one (written since
2026-12-24); an older folder is sailed on its built-in scenario (the one a voyage names, the
default for voyages, as every committed one was) unless EXTRA names another `--scenario`, and an
older run given `--duration` or `--dt` needs them in EXTRA. The horizons run on the backend the
file records (the CPU in f64 for a file that records none, as every such committed run was)
unless EXTRA names another.

Prints the command, then `same: DIR` when the results (timings left out) are equal, or
`DIFFERENT: DIR` with what differs; exits 1 then. What today's binary records and DIR's did not
yet (e.g. each re-tune's `horizon_violation_m`) is named and left out of the comparison.
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from untimed import untimed  # noqa: E402

# The DE settings of the departure and oracle tunes that no flag sets (NP and the operators).
OFFLINE_FIXED = {"pop": 60, "f": 0.35, "cr": 0.85, "strategy": "rand1bin", "init": "random",
                 "include_baseline": True, "stagnation_tol": 1e-6}
# What an older binary did not record read as what it was then (serde's defaults).
OLD_DEFAULTS = {"bumpless": False, "anchor_departure": False}


def refuse(folder, why):
    sys.exit(f"{folder}: {why}")


def retuning_flags(s, folder):
    """The flags of the re-tuning settings `s` (a report's `settings`)."""
    de = s["de"]
    if s.get("perturbation", 0.1) != 0.1:
        refuse(folder, f"settings.perturbation {s['perturbation']} has no flag (only 0.1)")
    flags = ["--retune-every", repr(s["retune_every_s"]), "--horizon", repr(s["horizon_s"]),
             "--pop", str(de["pop"]), "--generations", str(de["generations"]),
             "--f", repr(de["f"]), "--cr", repr(de["cr"]), "--strategy", de["strategy"],
             "--seed", str(de["seed"]), "--init", de["init"],
             "--stagnation-tol", repr(de["stagnation_tol"]),
             "--model-mismatch", repr(s["model_mismatch"])]
    if s.get("threads"):
        flags += ["--threads", str(s["threads"])]
    if de.get("stagnation") is not None:
        flags += ["--stagnation", str(de["stagnation"])]
    if de.get("target_j") is not None:
        flags += ["--target-j", repr(de["target_j"])]
    if not de["include_baseline"]:
        flags.append("--no-baseline")
    s = {**OLD_DEFAULTS, **s}
    if not s["bumpless"]:
        flags.append("--no-bumpless")
    if not s["anchor_departure"]:
        flags.append("--no-anchor-departure")
    return flags


def voyages_flags(report, folder):
    off = report["offline_de"]
    for key, want in OFFLINE_FIXED.items():
        if off.get(key) != want:
            refuse(folder, f"offline_de.{key} {off.get(key)} has no flag (only {want})")
    v = report["voyages"]
    return (["adapt", "--voyages", str(v["count"]), "--voyage-seed", str(v["seed"])]
            + retuning_flags(report["settings"], folder)
            + ["--offline-generations", str(off["generations"]), "--fixed-from", folder])


def voyage_flags(summary, folder):
    gains = lambda k: ",".join(repr(float(g)) for g in summary[k])  # noqa: E731
    flags = ["adapt"] + retuning_flags(summary["settings"], folder)
    flags += ["--departure-gains", gains("departure_gains"),
              "--offline-gains", gains("oracle_gains")]
    return flags


def names(extra, flag):
    """Whether the EXTRA flags give `flag` (as `--flag V` or `--flag=V`)."""
    return any(a == flag or a.startswith(flag + "=") for a in extra)


def backend_of(described):
    """The `--backend` of a report's description of its horizons ("cpu-f64 horizons, ...")."""
    for prefix, flag in (("cpu-f64", "cpu"), ("cpu-f32", "cpu-f32"), ("gpu", "gpu")):
        if described.startswith(prefix):
            return flag
    sys.exit(f"a backend `{described}` this script does not know: give --backend after --")


def comparable(report):
    """The report without its timings, and without the scenario's name (a config.toml's is
    the scenario's own)."""
    # The thread count shapes no result (the tests hold that), so EXTRA may set it.
    report["settings"] = {**OLD_DEFAULTS, **report["settings"], "threads": None}
    clean = untimed(report)
    clean.pop("scenario", None)
    return clean


def drop_newer_keys(old, new, path="", dropped=None):
    """`new` without the keys `old` lacks, at every depth: what a binary did not record yet
    cannot be compared. Returns the dotted names of those dropped (a list's items as `[]`)."""
    dropped = set() if dropped is None else dropped
    if isinstance(old, dict) and isinstance(new, dict):
        for key in list(new):
            if key not in old:
                dropped.add(path + key)
                del new[key]
            else:
                drop_newer_keys(old[key], new[key], f"{path}{key}.", dropped)
    elif isinstance(old, list) and isinstance(new, list):
        for was, now in zip(old, new):
            drop_newer_keys(was, now, f"{path[:-1]}[].", dropped)
    return dropped


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder")
    parser.add_argument("--out", help="the new run folder (default: one in a fresh temporary folder)")
    parser.add_argument("--binary", default="target/release/detune")
    parser.add_argument("extra", nargs="*", help="after --: more detune flags")
    args = parser.parse_args()
    folder = args.folder
    voyages = os.path.isfile(os.path.join(folder, "voyages.json"))
    name = "voyages.json" if voyages else "summary.json"
    try:
        report = json.load(open(os.path.join(folder, name)))
    except (OSError, ValueError) as e:
        refuse(folder, f"not an adapt run folder: no readable voyages.json or summary.json ({e})")
    if not voyages and "retunes" not in report:
        refuse(folder, "its summary.json is not adapt's (no re-tunes): a tune resumes with "
               "`detune tune --resume DIR`")
    if report.get("interrupted") or report.get("interrupted_at_s") is not None:
        finish = ("finish it first with `detune adapt --resume DIR`" if voyages
                  else "a stopped voyage does not resume")
        refuse(folder, f"an interrupted run: what it did not sail cannot be compared ({finish})")
    flags = voyages_flags(report, folder) if voyages else voyage_flags(report, folder)
    config = os.path.join(folder, "config.toml")
    if not names(args.extra, "--scenario"):
        # A folder from before config.toml: a voyage names its built-in, voyages sailed the default.
        if os.path.isfile(config):
            flags += ["--scenario", config]
        elif not voyages:
            flags += ["--scenario", report["scenario"]]
    extra = args.extra if names(args.extra, "--backend") \
        else ["--backend", backend_of(report.get("backend", "cpu-f64"))] + args.extra
    out = args.out or os.path.join(tempfile.mkdtemp(prefix="rerun-"), "run")
    command = [args.binary] + flags + extra + ["--out", out, "--no-plots", "--json"]
    print(" ".join(command), flush=True)
    try:
        # Its own session, so a terminal's Ctrl-C reaches it once, forwarded below.
        child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                 text=True, start_new_session=True)
    except OSError as e:
        sys.exit(f"--binary {args.binary}: cannot run it ({e})")
    try:
        _, stderr = child.communicate()
    except KeyboardInterrupt:
        # One stop request: detune writes what it sailed.
        child.send_signal(signal.SIGINT)
        child.wait()
        sys.exit(f"interrupted: {out} holds what detune sailed; nothing compared")
    if child.returncode != 0:
        sys.exit(f"FAILED (exit {child.returncode}): {folder}\n{stderr[-2000:]}")
    again = json.load(open(os.path.join(out, name)))
    a, b = comparable(report), comparable(again)
    newer = drop_newer_keys(a, b)
    if newer:
        print("recorded since the folder was written, not compared: " + ", ".join(sorted(newer)))
    if a == b:
        print(f"same: {folder}")
        return
    print(f"DIFFERENT: {folder}")
    for key in a:
        if a[key] != b.get(key):
            print(f"  {key} differs")
    if voyages:
        for was, now in zip(a["outcomes"], b["outcomes"]):
            if was != now:
                print(f"  voyage {was['index']}: J {[r['J'] for r in was['runs']]} "
                      f"-> {[r['J'] for r in now['runs']]}")
    else:
        print(f"  J {[r['J'] for r in a['runs']]} -> {[r['J'] for r in b['runs']]}")
    sys.exit(1)


if __name__ == "__main__":
    main()
