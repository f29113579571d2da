"""The optimiser adapters: scipy's vectorised differential_evolution and a pygmo problem with
batch_fitness, both through one detune batch per generation, ranked in Deb's order."""

from __future__ import annotations

import numpy as np
import pytest

import detune
from detune.adapters import INFEASIBLE_OFFSET, PygmoProblem, ScipyObjective, deb_scalar, ordered

from conftest import optional, random_gains


def test_deb_scalar_keeps_debs_order():
    results = {
        "J": np.array([300.0, 200.0, 5.0, 7.0]),
        "feasible": np.array([True, True, False, False]),
        "violation": np.array([0.0, 0.0, 40.0, 3.0]),
    }
    s = deb_scalar(results)
    assert list(np.argsort(s)) == [1, 0, 3, 2]
    assert s[3] == INFEASIBLE_OFFSET + 3.0
    with pytest.raises(RuntimeError, match="larger infeasible_offset"):
        deb_scalar(results, infeasible_offset=250.0)


def test_ordered_swaps_k3_and_k4_only_where_k3_is_larger():
    g = np.array([[1, 2, 3, 0.5, 0.1, 6], [1, 2, 3, 0.1, 0.5, 6]])
    o = ordered(g)
    assert o[0].tolist() == [1, 2, 3, 0.1, 0.5, 6]
    assert o[1].tolist() == g[1].tolist()
    assert g[0, 3] == 0.5  # the caller's array is left alone


def test_the_scipy_objective_takes_scipys_layout(short, cpu):
    f = ScipyObjective(short, cpu)
    gains = random_gains(short, 5, seed=3)
    columns = f(gains.T)
    assert columns.shape == (5,)
    direct = deb_scalar(cpu.evaluate(gains))
    assert np.array_equal(columns, direct)
    assert f(gains[0]) == direct[0]
    assert f.bounds == list(zip(short.lower.tolist(), short.upper.tolist()))
    with pytest.raises(ValueError, match=r"x: shape"):
        f(np.zeros((5, 6)))


def test_scipy_de_from_a_random_start_beats_the_baseline():
    scipy_optimize = optional("scipy.optimize")
    sc = detune.Scenario("paper-circle", duration=600)
    f = ScipyObjective(sc, backend="cpu")
    baseline = f(sc.baseline_gains)
    r = scipy_optimize.differential_evolution(
        f, f.bounds, vectorized=True, updating="deferred", popsize=5, maxiter=10, seed=1,
        polish=False,
    )
    print(f"scipy DE: J {r.fun:.4f} against the baseline's {baseline:.4f} "
          f"in {f.calls} batches, {f.candidates} candidates")
    assert r.fun < baseline
    # One call for the baseline above; scipy counts vectorised calls as nfev.
    assert f.calls == r.nfev + 1
    assert f.candidates == 1 + 30 * (r.nit + 1)


def test_pygmo_scores_a_population_in_one_batch(short):
    pg = optional("pygmo")
    udp = PygmoProblem(short, backend="cpu")
    prob = pg.problem(udp)
    assert prob.has_batch_fitness()
    pop = pg.population(prob, size=12, b=pg.bfe(), seed=1)
    calls = udp.objective.calls
    assert calls == 1
    uda = pg.pso_gen(gen=3)
    uda.set_bfe(pg.bfe())
    pop = pg.algorithm(uda).evolve(pop)
    assert udp.objective.calls == calls + 3
    x = np.array(pop.champion_x)
    assert pop.champion_f[0] == deb_scalar(
        detune.Evaluator(short, backend="cpu").evaluate(ordered(x))
    )[0]
