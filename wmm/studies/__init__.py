"""Studies: sweeps and Monte Carlo over gains and perturbations, on Dask, into Parquet.

.. code-block:: python

    import wmm.studies

    path = wmm.studies.run("study.toml", "runs/study")     # a LocalCluster of all cores
    rows = wmm.studies.load("runs/study")                  # a pandas DataFrame, one row a run

A study (:mod:`wmm.studies.spec`) is a scenario, a plant, controllers and parameter axes
(:mod:`wmm.studies.axes`): grid values, random draws, fixed values. Its runs execute on Dask
workers (:mod:`wmm.studies.engine`), each building its robot once
(:mod:`wmm.studies.execute`), and their rows go to a Parquet dataset as they finish
(:mod:`wmm.studies.store`). :mod:`wmm.studies.report` summarizes a study in tables and figures.
"""

from wmm.studies.engine import run
from wmm.studies.spec import Run, Spec, SpecError
from wmm.studies.spec import load as load_spec
from wmm.studies.store import StudyLockedError, StudyMismatchError, load

__all__ = ["Run", "Spec", "SpecError", "StudyLockedError", "StudyMismatchError", "load",
           "load_spec", "run"]
