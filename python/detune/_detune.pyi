"""Type stub of detune's native module (checked against it by mypy.stubtest)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Mapping, Optional, Union

import numpy as np
import numpy.typing as npt
from typing_extensions import final

GENES: int
BACKENDS: List[str]
__version__: str

@final
class Scenario:
    """A validated scenario: ship, sea, path, controller and cost."""

    def __new__(
        cls,
        name_or_path: Optional[Union[str, PathLike[str]]] = None,
        ship: Optional[Union[str, PathLike[str]]] = None,
        duration: Optional[float] = None,
        dt: Optional[float] = None,
        rudder_weight: Optional[float] = None,
    ) -> Scenario: ...
    @property
    def name(self) -> str: ...
    @property
    def ship(self) -> str: ...
    @property
    def duration(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def propeller_rps(self) -> float: ...
    @property
    def baseline_gains(self) -> npt.NDArray[np.float64]: ...
    @property
    def lower(self) -> npt.NDArray[np.float64]: ...
    @property
    def upper(self) -> npt.NDArray[np.float64]: ...
    def to_toml(self) -> str: ...
    def simulate(self, gains: Optional[npt.ArrayLike] = None) -> Dict[str, Any]: ...

@final
class Evaluator:
    """A batch evaluator over a scenario or an ensemble of seas, kept across calls."""

    def __new__(
        cls,
        scenario: Scenario,
        backend: str = "auto",
        threads: Optional[int] = None,
        ensemble: Union[None, int, Mapping[str, Any]] = None,
    ) -> Evaluator: ...
    @property
    def backend(self) -> str: ...
    @property
    def members(self) -> int: ...
    @property
    def evaluations(self) -> int: ...
    @property
    def last_batch_s(self) -> float: ...
    def evaluate(self, gains: npt.ArrayLike) -> Dict[str, npt.NDArray[Any]]: ...

def tune_raw(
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
    checkpoint: Optional[Union[str, PathLike[str]]] = None,
    callback: Optional[Callable[[Dict[str, Any]], Any]] = None,
) -> Dict[str, Any]: ...

def adapt(
    scenario: Scenario,
    *,
    retune_every: Optional[float] = None,
    horizon: Optional[float] = None,
    pop: Optional[int] = None,
    generations: Optional[int] = None,
    seed: Optional[int] = None,
    model_mismatch: Optional[float] = None,
    bumpless: bool = True,
    anchor_departure: bool = True,
    departure_gains: Optional[npt.ArrayLike] = None,
    offline_gains: Optional[npt.ArrayLike] = None,
    offline_generations: Optional[int] = None,
    backend: str = "cpu",
    threads: Optional[int] = None,
    callback: Optional[Callable[[Dict[str, Any]], Any]] = None,
) -> Dict[str, Any]: ...

def voyages(
    scenario: Scenario,
    count: int,
    *,
    voyage_seed: Optional[int] = None,
    retune_every: Optional[float] = None,
    horizon: Optional[float] = None,
    pop: Optional[int] = None,
    generations: Optional[int] = None,
    seed: Optional[int] = None,
    model_mismatch: Optional[float] = None,
    bumpless: bool = True,
    anchor_departure: bool = True,
    offline_generations: Optional[int] = None,
    fixed_from: Optional[Union[str, PathLike[str]]] = None,
    finished: Optional[Union[Dict[str, Any], str, PathLike[str]]] = None,
    backend: str = "cpu",
    threads: Optional[int] = None,
    callback: Optional[Callable[[Dict[str, Any]], Any]] = None,
) -> Dict[str, Any]: ...

def random_gains(scenario: Scenario, n: int, seed: int = 0) -> npt.NDArray[np.float64]: ...
def bench_gains(scenario: Scenario, pop: int) -> npt.NDArray[np.float64]: ...
