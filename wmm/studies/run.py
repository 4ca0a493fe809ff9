"""One run of a study: what determines it, and the parts it is built from.

A process builds each scenario's robot once (:func:`setup`), and each plant once per true
robot, plant options and disturbances (:data:`PLANTS`), and reuses them for every run.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from wmm.studies.axes import AXES

if TYPE_CHECKING:
    from wmm.sim.perturbations import Perturbations


@dataclass(frozen=True)
class Run:
    """One run of a study.

    Attributes:
        run_id: Hex digest of everything that determines the run.
        index: Its place in the study's order.
        scenario: The scenario: a registered name, ``module:attr`` or a file's path.
        plant: ``"model"`` or ``"mujoco"``.
        controller: The controller's name.
        duration: Length [s].
        dt: Control period [s].
        transient: Start of the after-transient window of the metrics [s].
        backend: The loop backend asked for.
        parameters: The axes' values, by axis name (only those that apply); a name that is
            no built-in axis is a keyword parameter of the law.
        seed: Seed of the sensor noise.
        metrics: The metrics to record.
        save_series: Whether its arrays are kept (npz).
    """

    run_id: str
    index: int
    scenario: str
    plant: str
    controller: str
    duration: float
    dt: float
    transient: float
    backend: str
    parameters: dict
    seed: int
    metrics: tuple[str, ...]
    save_series: bool = False


@functools.lru_cache(maxsize=8)
def setup(scenario: str):
    """The scenario's setup (its robot, state, trajectory, stack), built once per process."""
    from wmm import scenarios

    return scenarios.get(scenario).setup()


#: The plants this process built, reused across its runs (a plant restarts at each reset).
PLANTS: dict = {}
#: How many plants :data:`PLANTS` keeps (a grid over a mismatch makes one per value).
MAX_PLANTS = 64


def arguments(run: Run) -> tuple[Perturbations, dict, dict]:
    """Return the run's ``(Perturbations, gains, plant options)`` from its parameters."""
    from wmm.sim.disturbances import Wrench
    from wmm.sim.mismatch import Mismatch, Payload
    from wmm.sim.perturbations import Perturbations

    by_target: dict[str, dict] = {}
    for name, value in run.parameters.items():
        axis = AXES.get(name)
        if axis is None:  # a law's own parameter: a keyword of its constructor
            by_target.setdefault("gain", {})[name] = value
        else:
            by_target.setdefault(axis.target, {})[axis.keyword] = value
    mismatch = dict(by_target.get("mismatch", {}))
    payload = by_target.get("payload")
    if payload:
        mismatch["payload"] = Payload(payload.get("mass", 0.0),
                                      tuple(payload.get(f"payload_{a}", 0.0) for a in "xyz"))
    disturbances: tuple[Wrench, ...] = ()
    push = by_target.get("disturbance")
    if push and any(push.get(f"ee_force_{a}", 0.0) for a in "xyz"):
        disturbances = (Wrench("ee", tuple(push.get(f"ee_force_{a}", 0.0) for a in "xyz"),
                               (0.0, 0.0, 0.0), push.get("disturbance_start", 0.0),
                               push.get("disturbance_end", math.inf)),)
    perturbations = Perturbations(Mismatch(**mismatch), **by_target.get("perturbation", {}),
                                  seed=run.seed, disturbances=disturbances)
    return perturbations, by_target.get("gain", {}), by_target.get("plant", {})
