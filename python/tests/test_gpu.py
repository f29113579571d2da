"""The package's default build has the GPU backend: the WGSL kernel agrees with the CPU's f32
lanes (on lavapipe in CI, where DETUNE_REQUIRE_GPU=1 makes a missing adapter a failure)."""

from __future__ import annotations

import os

import numpy as np
import pytest

import detune

from conftest import random_gains


def gpu_evaluator(scenario: detune.Scenario, **kwargs) -> detune.Evaluator:
    try:
        return detune.Evaluator(scenario, backend="gpu", **kwargs)
    except RuntimeError as e:
        if os.environ.get("DETUNE_REQUIRE_GPU") == "1":
            raise
        pytest.skip(f"no GPU adapter: {e}")


def test_the_gpu_agrees_with_the_cpu_f32_lanes(short):
    gpu = gpu_evaluator(short)
    assert gpu.backend.startswith("gpu")
    gains = np.vstack([short.baseline_gains, random_gains(short, 15, seed=21)])
    g = gpu.evaluate(gains)
    c = detune.Evaluator(short, backend="cpu-f32").evaluate(gains)
    assert np.array_equal(g["feasible"], c["feasible"])
    ok = g["feasible"]
    rel = np.abs(g["J"][ok] - c["J"][ok]) / c["J"][ok]
    print(f"gpu vs cpu-f32 J: largest relative difference {rel.max():.2e} ({gpu.backend})")
    assert rel.max() < 1e-4


def test_a_gpu_ensemble_gives_member_arrays(short):
    gpu = gpu_evaluator(short, ensemble=2)
    r = gpu.evaluate(random_gains(short, 3, seed=1))
    assert r["member_J"].shape == (2, 3)


def test_voyages_batch_their_horizons_on_the_gpu():
    gpu_evaluator(detune.Scenario("paper-circle", duration=200.0))  # skips without an adapter
    voyage = detune.Scenario("paper-circle", duration=200.0)
    short = dict(retune_every=100.0, horizon=60.0, pop=6, generations=2,
                 offline_generations=2, threads=1)
    v = detune.voyages(voyage, 2, backend="gpu", **short)
    assert v["backend"].startswith("gpu horizons of every voyage in one batch"), v["backend"]
    assert len(v["outcomes"]) == 2
    a = detune.adapt(voyage, backend="gpu", **short)
    assert a["summary"]["backend"].startswith("gpu horizon"), a["summary"]["backend"]
    assert a["trajectories"]["adaptive"]["t_s"].shape == (voyage.steps + 1,)
