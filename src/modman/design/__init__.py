"""Task-based assembly search: which modules, in which order and offsets, best do a task?

Quick start::

    from modman.design import load_task, search
    result = search(load_task("examples/10_design_pick_and_place.yaml"))
    for e in result.best(3):
        print(e.codes, e.mass, e.dof, e.min_manipulability, e.torque_margin)

Modules: :mod:`~modman.design.task` (the task file), :mod:`~modman.design.skeleton` (skeletons,
signatures and the padded batch of placed joint trees, all placed by :mod:`modman.placement`),
:mod:`~modman.design.enumerate` (exhaustive enumeration with symmetry pruning: the compiled
orderly walk that decides each class locally), :mod:`~modman.design.partition` (the exhaustive
search cut into subtrees, enumerated and evaluated on the workers; finished partitions in an
SQLite checkpoint), :mod:`~modman.design.genetic` (the seeded genetic search, an ask/tell
generator), :mod:`~modman.design.bounds` (the cheap filters), :mod:`~modman.design.evaluate` (the
filters and metrics of a batch, compiled), :mod:`~modman.design.ranking` (Pareto fronts and their
plot), :mod:`~modman.design.executor` (local pool or Dask), :mod:`~modman.design.errors` and
:mod:`~modman.design.search` (which drives them).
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
