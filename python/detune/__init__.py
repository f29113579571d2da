"""detune from Python: the ship path-tracking tuner's batch evaluator as a numpy function.

A :class:`Scenario` is a validated scenario (a built-in name or a TOML file, with the command
line's overrides). An :class:`Evaluator` scores an ``(N, 6)`` array of ISMC gains k0..k5 on a
backend (``auto``, ``cpu``, ``cpu-f32``, ``cpu-scalar``, ``gpu``) and returns one numpy array
per result key of ``detune simulate --json``. :func:`simulate` records one run's time series;
:func:`tune` runs detune's own differential evolution. :func:`adapt` re-tunes a voyage online
against the baseline, departure-tuned and oracle gains, and :func:`voyages` does so over drawn
voyages with paired statistics. The optimiser adapters are in :mod:`detune.adapters`.

Bad input raises ``ValueError`` naming the argument or the file field and its allowed range;
Ctrl-C during a call raises ``KeyboardInterrupt`` within a block of steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from typing import Any, Callable, Dict, Mapping, Optional, Union

import numpy as np

from ._detune import (
    BACKENDS,
    GENES,
    Evaluator,
    Scenario,
    __version__,
    adapt,
    bench_gains,
    random_gains,
    tune_raw,
    voyages,
)

__all__ = [
    "BACKENDS",
    "GENES",
    "Evaluator",
    "Scenario",
    "TuneResult",
    "adapt",
    "bench_gains",
    "random_gains",
    "simulate",
    "tune",
    "voyages",
    "__version__",
]


@dataclass(frozen=True)
class TuneResult:
    """The outcome of :func:`tune`.

    ``J``, ``feasible`` and ``best`` are the f64 reference re-run of the best gains over the
    whole run (what ``detune tune`` reports, whichever backend tuned); ``tuned_J`` is the best
    J as the tuning backend scored it. ``history`` holds one array per statistic over
    generations 0..G (``generation``, ``best_J``, ``mean_feasible_J``, ``feasible``,
    ``best_feasible``, ``evaluations``, ``best_gains`` shaped ``(G + 1, 6)``, ``evaluate_s``).
    ``out_of_sample`` is ``robust.json``'s object where ``tune(out_of_sample=M)`` asked for it.
    """

    best_gains: np.ndarray
    J: float
    feasible: bool
    best: Dict[str, Any]
    baseline_gains: np.ndarray
    baseline: Dict[str, Any]
    tuned_J: float
    history: Dict[str, np.ndarray]
    stop: str
    generations: int
    evaluations: int
    backend: str
    wall_s: float
    out_of_sample: Optional[Dict[str, Any]] = None


def simulate(scenario: Scenario, gains: Optional[Any] = None) -> Dict[str, Any]:
    """One closed-loop run of ``gains`` (default: the scenario's baseline) on the f64 reference.

    Returns ``{"summary": dict, "trajectory": dict}``: the summary is ``detune simulate
    --json``'s object, the trajectory one numpy array per column of ``trajectory.csv``
    (``t_s``, ``x_m``, ``y_m``, ``psi_deg``, ... ``k5``) at full precision.
    """
    return scenario.simulate(gains)


def tune(
    scenario: Scenario,
    *,
    pop: Optional[int] = None,
    generations: Optional[int] = None,
    f: Optional[float] = None,
    cr: Optional[float] = None,
    strategy: Optional[str] = None,
    seed: Optional[int] = None,
    init: Optional[str] = None,
    baseline: bool = True,
    stagnation: Optional[int] = None,
    stagnation_tol: Optional[float] = None,
    target_j: Optional[float] = None,
    ensemble: Union[None, int, Mapping[str, Any]] = None,
    ensemble_seed: Optional[int] = None,
    ensemble_statistic: Optional[str] = None,
    out_of_sample: Optional[int] = None,
    backend: str = "auto",
    threads: Optional[int] = None,
    checkpoint: Union[None, str, PathLike[str]] = None,
    callback: Optional[Callable[[Dict[str, Any]], Any]] = None,
) -> TuneResult:
    """Tunes the ISMC gains of ``scenario`` with detune's differential evolution.

    The options are ``detune tune``'s flags (``pop`` is ``--pop``, ``baseline=False`` is
    ``--no-baseline``, ...), laid over the scenario file's ``[de]`` table as the command line
    lays them. ``ensemble`` (a member count, or a dict of ``[ensemble]`` fields) makes it a
    robust tune; ``out_of_sample=M`` then scores the robust-tuned gains, the gains a
    single-scenario tune finds and the baseline on M fresh seas, as ``detune tune --ensemble``
    does, into ``out_of_sample`` (``robust.json``'s object, with the sea-by-sea paired
    differences). ``callback`` is called after the initial population and after every
    generation with a dict of that generation's statistics; a truthy return stops the run
    (``stop`` is then ``"stopped on request"``), an exception stops it and is re-raised.
    Ctrl-C raises ``KeyboardInterrupt`` with the generations that had finished as its
    ``report``, a ``TuneResult`` (``stop`` says which generation was abandoned).
    ``checkpoint``, a file path, keeps the DE state there after every generation (as
    ``detune tune`` keeps ``checkpoint.json``); where the file exists the call continues that
    run, which must be of the same scenario, backend kind and DE settings (a larger
    ``generations`` extends it), so a stopped or finished tune goes on where it was.
    """
    try:
        raw = tune_raw(
            scenario,
            pop=pop,
            generations=generations,
            f=f,
            cr=cr,
            strategy=strategy,
            seed=seed,
            init=init,
            baseline=baseline,
            stagnation=stagnation,
            stagnation_tol=stagnation_tol,
            target_j=target_j,
            ensemble=ensemble,
            ensemble_seed=ensemble_seed,
            ensemble_statistic=ensemble_statistic,
            out_of_sample=out_of_sample,
            backend=backend,
            threads=threads,
            checkpoint=checkpoint,
            callback=callback,
        )
    except KeyboardInterrupt as e:
        # The run so far (the generations that finished), as the result it would have been.
        so_far = getattr(e, "report", None)
        if isinstance(so_far, dict):
            setattr(e, "report", TuneResult(**so_far))
        raise
    return TuneResult(**raw)
