"""detune's evaluator inside other optimisers: scipy's ``differential_evolution`` (vectorised)
and pygmo (a user-defined problem with ``batch_fitness``).

Both minimise one number per candidate. detune ranks candidates by Deb's rules (any feasible
candidate beats any infeasible one; feasible ones by J; infeasible ones by their constraint
violation), which :func:`deb_scalar` turns into one number: J when the run is feasible,
``infeasible_offset + violation`` when it is not. The order is Deb's as long as every feasible
J stays below the offset; a feasible J at or above it raises ``RuntimeError`` instead of being
ranked wrongly (raise the offset then).

Neither optimiser knows the ordered pair k3 <= k4 the ISMC needs: a candidate with k3 > k4 is
scored with the two swapped, the repair detune's own DE applies (the scenario's search box
keeps the swapped pair inside it).
"""

from __future__ import annotations

import copy
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from ._detune import GENES, Evaluator, Scenario

__all__ = [
    "INFEASIBLE_OFFSET",
    "deb_scalar",
    "ordered",
    "ScipyObjective",
    "PygmoProblem",
]

#: What an infeasible run scores before its violation is added. Feasible runs of the paper's
#: scenarios have J of order 10^2 to 10^4.
INFEASIBLE_OFFSET = 1.0e9


def deb_scalar(
    results: Mapping[str, npt.NDArray[Any]], infeasible_offset: float = INFEASIBLE_OFFSET
) -> npt.NDArray[np.float64]:
    """One number per row of ``Evaluator.evaluate``'s results, in Deb's order (module doc)."""
    j = np.asarray(results["J"], dtype=np.float64)
    feasible = np.asarray(results["feasible"], dtype=bool)
    violation = np.asarray(results["violation"], dtype=np.float64)
    if np.any(j[feasible] >= infeasible_offset):
        raise RuntimeError(
            f"a feasible run has J = {j[feasible].max():.6g} >= infeasible_offset = "
            f"{infeasible_offset:g}: Deb's order needs a larger infeasible_offset"
        )
    return np.where(feasible, j, infeasible_offset + violation)


def ordered(gains: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``gains`` (shape ``(N, 6)``) with k3 and k4 swapped in every row where k3 > k4."""
    g = np.array(gains, dtype=np.float64, ndmin=2)
    swap = g[:, 3] > g[:, 4]
    g[swap, 3], g[swap, 4] = g[swap, 4].copy(), g[swap, 3].copy()
    return g


def _evaluator(
    scenario: Scenario,
    evaluator: Optional[Evaluator],
    backend: str,
    threads: Optional[int],
    ensemble: Union[None, int, Mapping[str, Any]],
) -> Evaluator:
    if evaluator is not None:
        return evaluator
    return Evaluator(scenario, backend=backend, threads=threads, ensemble=ensemble)


class ScipyObjective:
    """The objective for ``scipy.optimize.differential_evolution(f, f.bounds,
    vectorized=True)``: scipy passes the population as an ``(6, S)`` array (one column per
    candidate) and gets ``S`` numbers back in one batch on detune's backend. A single ``(6,)``
    vector (what ``polish`` and non-vectorised callers pass) gives one float.

    ``f.bounds`` is the scenario's search box as ``(low, high)`` pairs; ``f.calls`` and
    ``f.candidates`` count batches and candidates.
    """

    def __init__(
        self,
        scenario: Scenario,
        evaluator: Optional[Evaluator] = None,
        *,
        backend: str = "auto",
        threads: Optional[int] = None,
        ensemble: Union[None, int, Mapping[str, Any]] = None,
        infeasible_offset: float = INFEASIBLE_OFFSET,
    ) -> None:
        self.scenario = scenario
        self.evaluator = _evaluator(scenario, evaluator, backend, threads, ensemble)
        self.infeasible_offset = float(infeasible_offset)
        self.bounds: List[Tuple[float, float]] = list(
            zip(scenario.lower.tolist(), scenario.upper.tolist())
        )
        self.calls = 0
        self.candidates = 0

    def __call__(self, x: npt.ArrayLike) -> Union[float, npt.NDArray[np.float64]]:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1:
            return float(self.scores(x.reshape(1, GENES))[0])
        if x.ndim != 2 or x.shape[0] != GENES:
            raise ValueError(f"x: shape {x.shape} is not ({GENES}, S) or ({GENES},)")
        return self.scores(x.T)

    def scores(self, rows: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Deb scalars of an ``(N, 6)`` batch of gains."""
        results = self.evaluator.evaluate(ordered(rows))
        self.calls += 1
        self.candidates += len(results["J"])
        return deb_scalar(results, self.infeasible_offset)


class PygmoProblem:
    """A pygmo user-defined problem over the ISMC gains: ``pygmo.problem(PygmoProblem(sc))``.

    ``batch_fitness`` scores a whole population in one detune batch (pygmo's ``member_bfe``
    calls it; algorithms with ``set_bfe`` use it for every generation). pygmo copies the
    problem it is given; the copies share this one evaluator (its thread pool or GPU kernel),
    so use them from one thread at a time, as pygmo's serial algorithms do.
    """

    def __init__(
        self,
        scenario: Scenario,
        evaluator: Optional[Evaluator] = None,
        *,
        backend: str = "auto",
        threads: Optional[int] = None,
        ensemble: Union[None, int, Mapping[str, Any]] = None,
        infeasible_offset: float = INFEASIBLE_OFFSET,
    ) -> None:
        self.objective = ScipyObjective(
            scenario,
            _evaluator(scenario, evaluator, backend, threads, ensemble),
            infeasible_offset=infeasible_offset,
        )

    def fitness(self, x: Sequence[float]) -> List[float]:
        return [float(self.objective.scores(np.asarray(x).reshape(1, GENES))[0])]

    def batch_fitness(self, dvs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        rows = np.asarray(dvs, dtype=np.float64).reshape(-1, GENES)
        return self.objective.scores(rows)

    def has_batch_fitness(self) -> bool:
        return True

    def get_bounds(self) -> Tuple[List[float], List[float]]:
        sc = self.objective.scenario
        return (sc.lower.tolist(), sc.upper.tolist())

    def get_name(self) -> str:
        return f"detune ISMC gains on {self.objective.scenario.name}"

    def __deepcopy__(self, memo: Dict[int, Any]) -> "PygmoProblem":
        # The evaluator holds a thread pool or a GPU device: copies share it.
        twin = copy.copy(self)
        memo[id(self)] = twin
        return twin
