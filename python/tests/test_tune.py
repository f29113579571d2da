"""`detune.tune` is detune's tune: the command line's result for the same options, a callback
that sees every generation and can stop the run."""

from __future__ import annotations

import json

import numpy as np
import pytest

import detune

from conftest import SHORT_S, cli_json


def test_the_same_result_as_the_command_line(tmp_path, short):
    flags = ["--pop", "10", "--generations", "3", "--seed", "5", "--backend", "cpu"]
    cli = cli_json(
        "tune", "--duration", str(SHORT_S), *flags, "--json", "--no-plots",
        "--out", str(tmp_path / "run"),
    )
    r = detune.tune(short, pop=10, generations=3, seed=5, backend="cpu")
    assert isinstance(r, detune.TuneResult)
    assert r.best_gains.tolist() == cli["gains"]
    assert r.J == cli["J"]
    assert r.tuned_J == cli["backend_J"]
    assert r.best["rms_ye_last_third_m"] == cli["rms_ye_last_third_m"]
    assert r.evaluations == cli["evaluations"]
    assert r.generations == cli["generations"]
    assert len(r.history["best_J"]) == 4
    assert r.history["best_gains"].shape == (4, 6)
    assert r.baseline["J"] == cli["baseline"]["J"]
    assert np.all(np.diff(r.history["best_J"]) <= 0)


def test_the_callback_sees_every_generation_and_can_stop(short):
    seen = []

    def callback(stats):
        seen.append(stats["generation"])
        assert stats["best_gains"].shape == (6,)
        return stats["generation"] >= 2

    r = detune.tune(short, pop=8, generations=10, backend="cpu", callback=callback)
    assert seen == [0, 1, 2]
    assert r.generations == 2
    assert r.stop == "stopped on request"


def test_an_exception_in_the_callback_stops_the_run_and_is_raised(short):
    def callback(stats):
        if stats["generation"] == 1:
            raise ZeroDivisionError("from the callback")

    with pytest.raises(ZeroDivisionError, match="from the callback"):
        detune.tune(short, pop=8, generations=10, backend="cpu", callback=callback)


def test_a_robust_tune(short):
    r = detune.tune(short, pop=8, generations=1, backend="cpu", ensemble=2)
    assert r.backend.startswith("ensemble of 2")
    assert r.evaluations == 16


def test_out_of_sample_is_the_command_lines_robust_json(tmp_path, short):
    cli = tmp_path / "run"
    cli_json("tune", "--duration", str(SHORT_S), "--pop", "8", "--generations", "1",
             "--backend", "cpu", "--ensemble", "2", "--out-of-sample", "3", "--json",
             "--no-plots", "--out", str(cli))
    r = detune.tune(short, pop=8, generations=1, backend="cpu", ensemble=2, out_of_sample=3)
    assert r.out_of_sample == json.loads((cli / "robust.json").read_text())
    assert len(r.out_of_sample["results"][0]["member_j"]) == 3
    assert len(r.out_of_sample["paired"]) == 3
    assert detune.tune(short, pop=8, generations=1, backend="cpu").out_of_sample is None
    for bad, why in ((dict(out_of_sample=3), "give ensemble="),
                     (dict(ensemble=2, out_of_sample=0), "0 is not 1 to 4096")):
        with pytest.raises(ValueError, match=f"^out_of_sample: .*{why}"):
            detune.tune(short, pop=8, generations=1, backend="cpu", **bad)


def test_the_paper_start_without_the_baseline(short):
    with_baseline = detune.tune(short, pop=8, generations=0 + 1, backend="cpu")
    without = detune.tune(short, pop=8, generations=1, backend="cpu", baseline=False)
    assert with_baseline.history["best_J"][0] <= with_baseline.baseline["J"]
    assert without.history["best_J"][0] != with_baseline.history["best_J"][0]


def test_a_checkpoint_continues_a_stopped_tune_to_the_straight_runs_result(tmp_path, short):
    run = dict(pop=8, seed=3, backend="cpu", threads=1)
    straight = detune.tune(short, generations=6, **run)
    path = tmp_path / "state.json"
    stopped = detune.tune(short, generations=6, checkpoint=path,
                          callback=lambda s: s["generation"] >= 2, **run)
    assert stopped.stop == "stopped on request" and stopped.generations == 2
    assert path.is_file()
    heard = []
    resumed = detune.tune(short, generations=6, checkpoint=path, callback=heard.append, **run)
    assert [h["generation"] for h in heard] == [3, 4, 5, 6]
    assert resumed.best_gains.tolist() == straight.best_gains.tolist()
    assert resumed.J == straight.J and resumed.evaluations == straight.evaluations
    for key in ("best_J", "evaluations", "feasible"):
        assert resumed.history[key].tolist() == straight.history[key].tolist(), key
    # A finished run extends with more generations; another DE trajectory is refused.
    longer = detune.tune(short, generations=8, checkpoint=path, **run)
    assert longer.generations == 8 and len(longer.history["best_J"]) == 9
    with pytest.raises(ValueError, match="seed"):
        detune.tune(short, generations=8, checkpoint=path, **{**run, "seed": 4})
    for bad in (tmp_path, tmp_path / "missing" / "state.json"):
        with pytest.raises(ValueError, match="^checkpoint: "):
            detune.tune(short, generations=8, checkpoint=bad, **run)
    path.write_text("{}")
    with pytest.raises(ValueError, match="not a DE checkpoint"):
        detune.tune(short, generations=8, checkpoint=path, **run)
