"""Studies: sweeps and Monte Carlo over gains and perturbations, on Dask, into Parquet.

.. code-block:: python

    import wmm.sweep

    path = wmm.sweep.run("study.toml", "runs/study")     # a LocalCluster of all cores
    rows = wmm.sweep.load("runs/study")                  # a pandas DataFrame, one row a run

A study (:mod:`wmm.sweep.spec`) is a scenario, a plant, controllers and parameter axes
(:mod:`wmm.sweep.axes`): grid values, random draws, fixed values. Its runs execute on Dask
workers (:mod:`wmm.sweep.engine`), each building its robot once
(:mod:`wmm.sweep.execute`), and their rows go to a Parquet dataset as they finish
(:mod:`wmm.sweep.store`). :mod:`wmm.sweep.report` summarizes a study in tables and figures.
"""

from wmm.sweep.engine import run
from wmm.sweep.spec import Run, Spec, SpecError
from wmm.sweep.spec import load as load_spec
from wmm.sweep.store import StudyLockedError, StudyMismatchError, load

__all__ = ["Run", "Spec", "SpecError", "StudyLockedError", "StudyMismatchError", "load",
           "load_spec", "run"]
