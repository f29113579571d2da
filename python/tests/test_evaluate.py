"""`Evaluator.evaluate` against the command line: the same bits as the tune evaluator, the
f64 reference of `detune simulate --json` to 1e-9, independent of batch order and threads."""

from __future__ import annotations

import json

import numpy as np
import pytest

import detune

from conftest import REPO, SHORT_S, cli_json, gains_flag, random_gains, run_cli


def test_the_same_bits_as_the_tune_evaluator(tmp_path, short, cpu):
    out = tmp_path / "run"
    done = run_cli(
        "tune", "--duration", str(SHORT_S), "--pop", "8", "--generations", "2",
        "--backend", "cpu", "--threads", "2", "--no-plots", "--out", str(out),
    )
    assert done.returncode == 0, done.stderr
    checkpoint = json.loads((out / "checkpoint.json").read_text())
    population = np.array(checkpoint["population"])
    r = cpu.evaluate(population)
    for row, cost in enumerate(checkpoint["costs"]):
        assert r["J"][row] == cost["J"], row
        assert r["violation"][row] == cost["violation"], row
        assert bool(r["feasible"][row]) == cost["feasible"], row
        for term, value in cost["terms"].items():
            assert r[f"terms_{term}"][row] == value, (row, term)


def test_agrees_with_simulate_json(short, cpu):
    gains = np.vstack([short.baseline_gains, random_gains(short, 20, seed=7)])
    r = cpu.evaluate(gains)
    worst = 0.0
    for row, g in enumerate(gains):
        ref = cli_json("simulate", "--json", "--duration", str(SHORT_S), *gains_flag(g))
        assert ref["gains"] == g.tolist()
        assert bool(r["feasible"][row]) == ref["feasible"]
        assert bool(r["runaway"][row]) == ref["runaway"]
        assert r["steps_run"][row] == ref["steps_run"]
        flat = {"J": ref["J"], **{f"terms_{k}": v for k, v in ref["terms"].items()}}
        for key, value in ref.items():
            if key in r and key not in flat and not isinstance(value, bool):
                flat[key] = value
        for key, value in flat.items():
            got = r[key][row]
            if value is None:
                assert np.isnan(got), (row, key)
                continue
            scale = max(abs(value), 1e-12)
            worst = max(worst, abs(got - value) / scale)
            assert abs(got - value) <= 1e-9 * scale, (row, key, got, value)
        assert bool(r["settled"][row]) == (ref["settling_time_s"] is not None)
    print(f"largest relative difference to simulate --json: {worst:.2e}")


def test_every_key_of_simulate_json_per_row(short, cpu):
    ref = cli_json("simulate", "--json", "--duration", str(SHORT_S))
    r = cpu.evaluate(short.baseline_gains)
    per_run = {"gains", "propeller_rps", "dt_s", "duration_s", "scenario", "ship",
               "ship_note", "propeller", "wave_frequency_rad_s", "backend", "conventions"}
    expected = {k for k in ref if k not in per_run and k != "terms"}
    expected |= {f"terms_{k}" for k in ref["terms"]}
    assert expected | {"settled"} == set(r)
    assert all(len(v) == 1 for v in r.values())


def test_independent_of_batch_order_and_threads(short):
    gains = random_gains(short, 24, seed=11)
    one = detune.Evaluator(short, backend="cpu", threads=1).evaluate(gains)
    perm = np.random.default_rng(3).permutation(len(gains))
    two = detune.Evaluator(short, backend="cpu", threads=2).evaluate(gains[perm])
    for key in one:
        a, b = one[key], two[key][np.argsort(perm)]
        assert np.array_equal(a, b, equal_nan=True), key


def test_a_zero_row_batch_and_one_vector(short, cpu):
    empty = cpu.evaluate(np.zeros((0, 6)))
    assert all(len(v) == 0 for v in empty.values())
    one = cpu.evaluate(list(short.baseline_gains))
    assert one["J"].shape == (1,)


def test_f32_backend_agrees_with_f64(short, cpu):
    gains = random_gains(short, 8, seed=5)
    f64 = cpu.evaluate(gains)
    f32 = detune.Evaluator(short, backend="cpu-f32").evaluate(gains)
    both = f64["feasible"] & f32["feasible"]
    assert both.any()
    rel = np.abs(f32["J"][both] - f64["J"][both]) / f64["J"][both]
    print(f"cpu-f32 vs cpu-f64 J: largest relative difference {rel.max():.2e}")
    # Measured 9.8e-8 on these 8 vectors; single chaotic lanes reach 1e-4 (README).
    assert rel.max() < 1e-5


def test_an_ensemble_gives_member_arrays(short):
    ev = detune.Evaluator(short, backend="cpu", ensemble=3)
    assert ev.members == 3
    gains = random_gains(short, 4, seed=2)
    r = ev.evaluate(gains)
    assert r["member_J"].shape == (3, 4)
    assert r["member_feasible"].shape == (3, 4)
    feasible_all = r["member_feasible"].all(axis=0)
    assert np.array_equal(r["feasible"], feasible_all)
    mean = r["member_J"].mean(axis=0)
    np.testing.assert_allclose(r["J"][feasible_all], mean[feasible_all], rtol=1e-12)
    table = {"members": 3, "seed": 0}
    same = detune.Evaluator(short, backend="cpu", ensemble=table).evaluate(gains)
    assert np.array_equal(same["member_J"], r["member_J"])
    other = detune.Evaluator(short, backend="cpu", ensemble={"members": 3, "seed": 9})
    assert not np.array_equal(other.evaluate(gains)["member_J"], r["member_J"])


def test_evaluations_are_counted(short):
    ev = detune.Evaluator(short, backend="cpu")
    ev.evaluate(random_gains(short, 5, seed=1))
    ev.evaluate(random_gains(short, 3, seed=2))
    assert ev.evaluations == 8
    assert 0 < ev.last_batch_s < 60


def test_simulate_returns_the_trajectory_columns(tmp_path, short):
    out = tmp_path / "sim"
    done = run_cli("simulate", "--duration", str(SHORT_S), "--out", str(out), "--no-plots")
    assert done.returncode == 0, done.stderr
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    run = detune.simulate(short)
    assert list(run["trajectory"]) == header
    csv = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    t = run["trajectory"]
    assert len(t["t_s"]) == len(csv) == short.steps + 1
    np.testing.assert_allclose(t["ye_m"], csv[:, header.index("ye_m")], atol=1e-4)
    summary = json.loads((out / "summary.json").read_text())
    assert run["summary"]["J"] == summary["J"]


def test_random_gains_are_detunes_draws(short):
    g = detune.random_gains(short, 50, seed=3)
    assert g.shape == (50, 6)
    assert np.all(g >= short.lower) and np.all(g <= short.upper)
    assert np.all(g[:, 3] <= g[:, 4])
    assert np.array_equal(g, detune.random_gains(short, 50, seed=3))
    assert not np.array_equal(g, detune.random_gains(short, 50, seed=4))
    bench = detune.bench_gains(short, 64)
    assert np.array_equal(bench, detune.random_gains(short, 64, seed=2021 ^ 64))


def test_a_polyline_switching_ahead_scores_as_the_command_line_does(tmp_path):
    """The example route switches its legs 300 m before each waypoint (`[path] switch_ahead_m`);
    Python reads the field from the file, keeps it in to_toml, and scores as the CLI does, and
    switching at the waypoints instead scores differently (the first switch, 2.7 km along the
    first leg against the current, comes after 300 s)."""
    route_s = 600.0
    example = REPO / "examples" / "waypoints.toml"
    ahead = detune.Scenario(example, duration=route_s)
    assert "switch_ahead_m = 300.0" in ahead.to_toml()
    at_waypoints = tmp_path / "at-waypoints.toml"
    at_waypoints.write_text(
        example.read_text().replace("switch_ahead_m = 300.0", "switch_ahead_m = 0.0", 1))
    at_waypoints_sc = detune.Scenario(at_waypoints, duration=route_s)
    assert "switch_ahead_m" not in at_waypoints_sc.to_toml()
    for scenario, path in [(ahead, example), (at_waypoints_sc, at_waypoints)]:
        got = detune.Evaluator(scenario, backend="cpu").evaluate(scenario.baseline_gains)
        ref = cli_json("simulate", "--json", "--baseline", "--scenario", str(path),
                       "--duration", str(route_s))
        # The CPU backend's SIMD lanes against the scalar reference, as above.
        assert abs(got["J"][0] - ref["J"]) <= 1e-9 * ref["J"], path
    ahead_j = detune.Evaluator(ahead, backend="cpu").evaluate(ahead.baseline_gains)["J"][0]
    at_j = detune.Evaluator(at_waypoints_sc, backend="cpu").evaluate(
        at_waypoints_sc.baseline_gains)["J"][0]
    assert ahead_j != at_j
