"""The GIL is released while detune works, and Ctrl-C reaches the caller as
KeyboardInterrupt within a block of steps (then the next call runs normally)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import List, Tuple

import numpy as np

import detune

from conftest import random_gains, without_times


class InsideEvaluate:
    """Runs `evaluate` on a thread and lets the calling thread act while it is inside.

    With a switch interval far longer than the batch, the calling thread gets the GIL only when
    the worker gives it up itself; `inside` is set just before `evaluate` and cleared just after
    it, both with the GIL held, so seeing it set proves that evaluate released the GIL (a held
    GIL gives no sighting however long the batch runs). Nothing here is timed.
    """

    def __init__(self, ev: detune.Evaluator, gains: np.ndarray) -> None:
        self.ev, self.gains = ev, gains
        self.inside = False

    def work(self) -> None:
        self.inside = True
        self.ev.evaluate(self.gains)
        self.inside = False

    def run(self, while_inside) -> int:
        sightings = 0
        old = sys.getswitchinterval()
        sys.setswitchinterval(1000.0)
        try:
            worker = threading.Thread(target=self.work)
            worker.start()
            while worker.is_alive():
                if self.inside:
                    sightings += 1
                    while_inside()
                time.sleep(0.0005)
            worker.join()
        finally:
            sys.setswitchinterval(old)
        return sightings


def test_another_thread_runs_python_while_one_is_inside_evaluate(short):
    ev = detune.Evaluator(short, backend="cpu", threads=1)
    seen = InsideEvaluate(ev, random_gains(short, 64, seed=4)).run(lambda: None)
    assert seen > 0


def test_one_evaluator_in_two_threads_refuses_the_second(short):
    ev = detune.Evaluator(short, backend="cpu", threads=1)
    gains = random_gains(short, 64, seed=4)
    refusals: list = []

    def second_call() -> None:
        if refusals:
            return
        try:
            ev.evaluate(gains[:1])
            refusals.append("accepted")
        except RuntimeError as e:
            refusals.append(str(e))

    assert InsideEvaluate(ev, gains).run(second_call) > 0
    assert "busy in another thread" in refusals[0], refusals
    assert ev.evaluations == 64


INTERRUPTED = textwrap.dedent(
    """
    import signal, sys, time
    import numpy as np
    import detune
    # Python raises KeyboardInterrupt only where SIGINT was not ignored when it started; a
    # background job (a CI runner's) starts with it ignored, an interactive session does not.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sc = detune.Scenario("paper-circle", duration=3000)
    ev = detune.Evaluator(sc, backend="cpu", threads=1)
    gains = np.tile(sc.baseline_gains, ({rows}, 1))
    print("ready", flush=True)
    started = time.monotonic()
    try:
        {call}
        print("finished", flush=True)
    except KeyboardInterrupt:
        print("interrupted after %.2f s" % (time.monotonic() - started), flush=True)
    r = ev.evaluate(gains[:2])
    print("afterwards J", r["J"][0], flush=True)
    """
)


def interrupt(call: str, rows: int) -> str:
    script = INTERRUPTED.format(call=call, rows=rows)
    child = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None
    assert child.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=60)
    assert child.returncode == 0, err
    return out


def test_ctrl_c_interrupts_evaluate():
    # 4 096 runs of 30 000 steps on one thread: minutes unless interrupted.
    out = interrupt("ev.evaluate(gains)", rows=4096)
    assert "interrupted after" in out, out
    assert "finished" not in out
    seconds = float(out.split("interrupted after ")[1].split()[0])
    assert seconds < 10, out
    assert "afterwards J" in out


def test_ctrl_c_interrupts_tune():
    out = interrupt(
        "detune.tune(sc, pop=512, generations=50, backend='cpu', threads=1)", rows=1
    )
    assert "interrupted after" in out, out
    assert "afterwards J" in out
    print(out)


VOYAGES_INTERRUPTED = textwrap.dedent(
    """
    import json
    import detune
    sc = detune.Scenario("paper-circle", duration=200.0)
    short = dict(voyage_seed=3, retune_every=100.0, horizon=60.0, pop=6, generations=2,
                 offline_generations=2, threads=1)
    try:
        detune.voyages(sc, 6, callback=lambda o: print("voyage", o["index"], flush=True),
                       **short)
        print("finished", flush=True)
    except KeyboardInterrupt as e:
        print("partial", json.dumps(e.report), flush=True)
        print("resumed", json.dumps(detune.voyages(sc, 6, finished=e.report, **short)),
              flush=True)
    """
)


def interrupted_child(args: List[str], heard: int = 1) -> Tuple[List[str], str]:
    """Runs `args` (a Python process), sends it SIGINT once it has printed `heard` lines, and
    returns those lines and the rest of its output. A background job (a CI runner's) starts
    with SIGINT ignored, and Python then never raises KeyboardInterrupt: the child gets it
    back, as an interactive shell gives it."""
    child = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert child.stdout is not None
    first = [child.stdout.readline().strip() for _ in range(heard)]
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=120)
    return first, f"{out}\nrc {child.returncode}\n{err}"


def test_ctrl_c_in_voyages_keeps_the_finished_ones_for_finished():
    first, out = interrupted_child([sys.executable, "-c", VOYAGES_INTERRUPTED])
    assert first == ["voyage 0"] and "\nrc 0\n" in out, out
    lines = {line.split(" ", 1)[0]: line.split(" ", 1)[1] for line in out.splitlines()
             if line.startswith(("partial", "resumed"))}
    assert "finished" not in out and set(lines) == {"partial", "resumed"}, out
    partial, resumed = json.loads(lines["partial"]), json.loads(lines["resumed"])
    kept = [o["index"] for o in partial["outcomes"]]
    assert partial["interrupted"] and 0 in kept and len(kept) < 6, kept
    whole = detune.voyages(detune.Scenario("paper-circle", duration=200.0), 6, voyage_seed=3,
                           retune_every=100.0, horizon=60.0, pop=6, generations=2,
                           offline_generations=2, threads=1)
    assert without_times(resumed) == without_times(whole)



ADAPT_INTERRUPTED = textwrap.dedent(
    """
    import detune
    sc = detune.Scenario("paper-circle", duration=600.0)
    try:
        detune.adapt(sc, retune_every=50.0, horizon=60.0, pop=6, generations=2,
                     offline_generations=2, threads=1,
                     callback=lambda r: print("retune", r["t_s"], flush=True))
        print("finished", flush=True)
    except KeyboardInterrupt as e:
        s, t = e.report["summary"], e.report["trajectories"]
        print("partial", s["interrupted_at_s"], len(s["retunes"]), t["adaptive"]["t_s"][-1],
              t["baseline"]["t_s"][-1], flush=True)
    """
)


def test_ctrl_c_in_adapt_ends_the_voyage_there_and_keeps_what_it_gives():
    first, out = interrupted_child([sys.executable, "-c", ADAPT_INTERRUPTED])
    assert first == ["retune 0.0"] and "\nrc 0\n" in out, out
    partial = [line.split()[1:] for line in out.splitlines() if line.startswith("partial")]
    assert "finished" not in out and len(partial) == 1, out
    stopped_at, retunes, adaptive_end, baseline_end = map(float, partial[0])
    # The adaptive voyage ends at the re-tune the interrupt reached; the fixed controllers
    # sail the whole 600 s.
    assert 0 < stopped_at < 600 and retunes >= 1, out
    assert adaptive_end <= stopped_at and baseline_end >= 599.9, out


ADAPT_ORACLE_INTERRUPTED = textwrap.dedent(
    """
    import os, signal, threading, time
    import numpy as np
    import detune
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sc = detune.Scenario("paper-circle", duration=200.0)
    short = dict(retune_every=100.0, horizon=60.0, pop=6, generations=2,
                 offline_generations=20, threads=1)
    # One fixed tune alone (the oracle's gains given), timed, so the interrupt can aim between
    # the departure tune's end and the oracle's: at one and a half tunes.
    started = time.monotonic()
    straight = detune.adapt(sc, offline_gains=sc.baseline_gains, **short)
    one_tune = time.monotonic() - started
    for attempt in range(3):
        timer = threading.Timer(1.5 * one_tune, os.kill, (os.getpid(), signal.SIGINT))
        timer.start()
        try:
            detune.adapt(sc, **short)
            print("finished", flush=True)
            break
        except KeyboardInterrupt as e:
            kept = getattr(e, "fixed_gains", None)
            print("kept", None if kept is None else sorted(kept), flush=True)
            if kept and "departure_gains" in kept:
                tuned = np.asarray(straight["summary"]["departure_gains"])
                print("same", np.array_equal(kept["departure_gains"], tuned), flush=True)
                again = detune.adapt(sc, offline_gains=sc.baseline_gains, **kept, **short)
                print("again", again["summary"]["departure_gains"] == list(tuned), flush=True)
                break
        finally:
            timer.cancel()
    """
)


def test_ctrl_c_in_the_oracle_tune_keeps_the_departure_gains_as_keywords():
    done = subprocess.run([sys.executable, "-c", ADAPT_ORACLE_INTERRUPTED], capture_output=True,
                          text=True, timeout=600, check=False)
    out = done.stdout
    assert done.returncode == 0, done.stderr
    # Interrupted in the departure tune nothing had ended (an empty dict); in the oracle's the
    # departure tune's gains come as the keyword that gives them, the very gains it tuned.
    kept = [line for line in out.splitlines() if line.startswith("kept")]
    assert kept and all(k in ("kept []", "kept ['departure_gains']") for k in kept), out
    assert kept[-1] == "kept ['departure_gains']", out
    assert "same True" in out and "again True" in out, out


def test_the_voyages_in_stages_example_survives_ctrl_c_and_grows(tmp_path):
    example = Path(__file__).parent.parent / "examples" / "voyages_in_stages.py"
    report = tmp_path / "voyages.json"
    common = [sys.executable, str(example), "--scenario", "paper-circle", "--duration", "200",
              "--voyage-seed", "3", "--retune-every", "100", "--horizon", "60", "--pop", "6",
              "--generations", "2", "--offline-generations", "2", "--threads", "1",
              "--report", str(report)]
    first, out = interrupted_child(common + ["--voyages", "6"])
    assert first == ["voyage 0 finished"] and "\nrc 130\n" in out, out
    kept = len(json.loads(report.read_text())["outcomes"])
    assert 1 <= kept < 6 and "run again to continue" in out, out
    for count in (6, 7):
        done = subprocess.run(common + ["--voyages", str(count)], capture_output=True,
                              text=True, timeout=300, check=False)
        assert done.returncode == 0, done.stderr
        assert "better on" in done.stdout and f"of {count}" in done.stdout, done.stdout
    whole = detune.voyages(detune.Scenario("paper-circle", duration=200.0), 7, voyage_seed=3,
                           retune_every=100.0, horizon=60.0, pop=6, generations=2,
                           offline_generations=2, threads=1)
    assert without_times(json.loads(report.read_text())) == without_times(whole)


TUNE_INTERRUPTED = textwrap.dedent(
    """
    import math, sys
    import detune
    sc = detune.Scenario("paper-circle", duration=600.0)
    run = dict(pop=64, backend="cpu", threads=1, checkpoint=sys.argv[1])
    try:
        detune.tune(sc, generations=200, **run,
                    callback=lambda s: print("generation", s["generation"], s["best_J"],
                                             flush=True))
        print("finished", flush=True)
    except KeyboardInterrupt as e:
        r = e.report
        print("partial", type(r).__name__, r.generations, len(r.history["best_J"]), r.tuned_J,
              math.isfinite(r.J), len(r.best_gains), flush=True)
        print("stop", r.stop, flush=True)
        # The checkpoint holds the last generation that finished: the run goes on from it.
        more = detune.tune(sc, generations=r.generations + 1, **run)
        n = len(r.history["best_J"])
        print("continued", more.generations,
              more.history["best_J"][:n].tolist() == r.history["best_J"].tolist(), flush=True)
    """
)


def test_ctrl_c_in_tune_keeps_the_generations_that_finished(tmp_path):
    checkpoint = str(tmp_path / "tune.json")
    first, out = interrupted_child([sys.executable, "-c", TUNE_INTERRUPTED, checkpoint], heard=2)
    heard = [line.split() for line in first]
    assert [h[:2] for h in heard] == [["generation", "0"], ["generation", "1"]], heard
    assert "\nrc 0\n" in out, out
    lines = {line.split(" ", 1)[0]: line.split(" ", 1)[1] for line in out.splitlines()
             if line.startswith(("partial", "stop", "generation", "continued"))}
    assert "finished" not in out and "partial" in lines, out
    kind, generations, entries, tuned_j, finite, genes = lines["partial"].split()
    last_heard = [line.split() for line in out.splitlines() if line.startswith("generation")]
    last = last_heard[-1] if last_heard else heard[-1]
    # The result is the last generation the callback heard of, and its J is that generation's.
    assert kind == "TuneResult" and generations == last[1], out
    assert int(entries) == int(generations) + 1 and float(tuned_j) == float(last[2]), out
    assert finite == "True" and genes == "6", out
    assert lines["stop"].startswith(("interrupted: generation", "stopped on request")), out
    assert lines["continued"].split() == [str(int(generations) + 1), "True"], out
