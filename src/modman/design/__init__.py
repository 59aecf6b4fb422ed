"""Task-based assembly search: which modules, in which order and offsets, best do a task?

Quick start::

    from modman.design import load_task, search
    result = search(load_task("examples/10_design_pick_and_place.yaml"))
    for e in result.best(3):
        print(e.codes, e.mass, e.dof, e.min_manipulability, e.torque_margin)

Modules: :mod:`~modman.design.task` (the task file), :mod:`~modman.design.skeleton` (kinematic
skeletons and signatures; :mod:`~modman.design.placement` compiles one placed piece),
:mod:`~modman.design.enumerate` (exhaustive enumeration with symmetry pruning),
:mod:`~modman.design.genetic` (seeded genetic search), :mod:`~modman.design.bounds`,
:mod:`~modman.design.checks` and :mod:`~modman.design.keepout` (the filters, readable),
:mod:`~modman.design.evaluate` (the reference evaluation), :mod:`~modman.design.pipeline` (the
compiled evaluation of a batch the search runs, with :mod:`~modman.design.packed`,
:mod:`~modman.design.fastbounds`, :mod:`~modman.design.fastskeleton`, :mod:`~modman.design.chain`,
:mod:`~modman.design.batchik` and :mod:`~modman.design.posed`), :mod:`~modman.design.ranking`
(Pareto fronts), :mod:`~modman.design.executor` (local pool or Dask), :mod:`~modman.design.search`.
"""

from modman.design.enumerate import Candidate, Enumeration, count_raw, enumerate_assemblies, enumerate_raw
from modman.design.errors import DesignError, SchedulerError, TaskError
from modman.design.evaluate import FILTERS, Evaluation, evaluate
from modman.design.executor import ExecutorSpec
from modman.design.ranking import pareto_fronts, rank
from modman.design.search import SearchResult, search
from modman.design.task import Goal, KeepOutBox, SearchOptions, Task, load_task, task_from_dict

__all__ = [
    "FILTERS",
    "Candidate",
    "DesignError",
    "Enumeration",
    "Evaluation",
    "ExecutorSpec",
    "Goal",
    "KeepOutBox",
    "SchedulerError",
    "SearchOptions",
    "SearchResult",
    "Task",
    "TaskError",
    "count_raw",
    "enumerate_assemblies",
    "enumerate_raw",
    "evaluate",
    "load_task",
    "pareto_fronts",
    "rank",
    "search",
    "task_from_dict",
]
