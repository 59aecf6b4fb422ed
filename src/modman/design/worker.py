"""What a worker runs: a batch of candidates evaluated against a task it rebuilds from plain data.

Catalogs and tasks hold read-only mappings that do not pickle, so workers receive a
:class:`TaskRef` (the task file's data as JSON, its name and the catalog path) and rebuild the
task once per process.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from modman.design.enumerate import Candidate
from modman.design.errors import DesignError
from modman.design.evaluate import Evaluation
from modman.design.task import Task, task_from_dict

__all__ = ["TaskRef", "evaluate_batch", "ref_of"]


@dataclass(frozen=True, slots=True)
class TaskRef:
    """A picklable, hashable reference to a task."""

    data_json: str
    source: str
    catalog_path: str | None


def ref_of(task: Task) -> TaskRef:
    """The reference a worker rebuilds ``task`` from."""
    if task.catalog_path is None and task.catalog.source != "modman.yaml":
        raise DesignError(
            f"task {task.name!r} uses catalog {task.catalog.source} held only in memory: "
            "workers need it as a file (load the task with catalog_path=...)"
        )
    return TaskRef(json.dumps(_plain(task.data), sort_keys=True), task.source, task.catalog_path)


def _plain(x: Any) -> Any:
    if isinstance(x, dict) or hasattr(x, "items"):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    return x


@lru_cache(maxsize=8)
def task_of(ref: TaskRef) -> Task:
    """The task a reference stands for, built once per process."""
    return task_from_dict(json.loads(ref.data_json), catalog_path=ref.catalog_path, source=ref.source)


def evaluate_batch(ref: TaskRef, cheap_only: bool, batch: list[Candidate]) -> list[Evaluation]:
    """Evaluate a batch of candidates, in order (:func:`modman.design.pipeline.evaluate_many`)."""
    from modman.design.pipeline import evaluate_many

    return evaluate_many(batch, task_of(ref), cheap_only=cheap_only)
