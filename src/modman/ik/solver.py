"""``solve``: validate, pack (:mod:`modman.ik.layout`), run the compiled kernel, unpack.

A single solve costs about as much in Python as in the kernel, so what depends only on the model
(its packed tree and seed table) is packed once per model, the options are packed once per
:class:`SolverOptions` value, and the result is built from views of the kernel's outputs.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.errors import ConfigurationError
from modman.ik import layout
from modman.ik.layout import LOWER, UPPER, KernelTree
from modman.ik.options import SolverOptions
from modman.ik.result import IKResult
from modman.ik.seeds import SeedTable, seed_table
from modman.ik.task import TaskMask, TaskSpec, task_parts
from modman.model import Model, as_model
from modman.typing import Array
from modman.validate import shown

__all__ = ["kernel_tree", "solve"]

_DEFAULT = SolverOptions()
_TEMPLATES_MAX = 64  # packed calls kept per model (distinct end effectors, masks and options)


def solve(
    model: Model | str,
    targets: ArrayLike | Mapping[Any, ArrayLike] | Sequence[ArrayLike],
    *,
    ee: str | int | Sequence[str | int] | None = None,
    mask: str | TaskMask | Mapping[Any, str | TaskMask] | None = None,
    q0: ArrayLike | None = None,
    rest: ArrayLike | None = None,
    options: SolverOptions | None = None,
) -> IKResult:
    """Inverse kinematics: joint values that put end effectors at target poses.

    A batch of targets is solved in one call of the compiled kernels (on all cores from 8 targets
    on); each target gets its own attempts, convergence flag and residual. A tree's end effectors
    given together are solved at once, the joints they share moving for all of them. What to
    reach (targets, end effectors, masks, first guesses, rest posture) is given per call; how to
    iterate is one :class:`SolverOptions` value::

        opts = SolverOptions(tol_position=1e-8, method="nr")
        res = solve(model, T, options=opts)

    Args:
        model: The robot: a :class:`~modman.model.Model`, or connection codes built with the
            built-in catalog (as the workspace and simulation functions accept; pass the model to
            repeated solves, so that its seed table is built once).
        targets: ``(4, 4)`` or ``(B, 4, 4)`` world poses of one end effector (``ee``, or the only
            one); for several, a mapping ``{ee_name: (B, 4, 4)}`` or a sequence matching ``ee``.
        ee: End effector name or index (or a sequence of them, matching sequence ``targets``).
        mask: ``pose`` (default), ``position``, ``axis`` (position + approach axis ``z``) or a
            :class:`TaskMask`, for all end effectors or as a mapping per end effector.
        q0: ``(n,)`` or ``(B, n)`` first guess for the first attempt; from ``options.start``
            when ``None``.
        rest: ``(n,)`` rest posture within the joint limits: redundant arms move toward it in the
            null space of the task (with gain ``options.nullspace_gain``).
        options: How to iterate: method, tolerances, iterations, restarts, start, seed, damping
            (:class:`SolverOptions`); the defaults when ``None``.

    Returns:
        An :class:`IKResult` shaped like the targets' batch (``q (B, n)``, ``success (B,)``, ...;
        ``(n,)`` and scalars for one ``(4, 4)`` target).

    Raises:
        UnknownNameError: Unknown end effector or mask.
        ConfigurationError: Malformed targets, ``q0`` or ``rest`` (or ``rest`` outside the joint
            limits), ``options`` not a :class:`SolverOptions`, or ``model`` neither a model nor
            connection codes.
        CodeError: Malformed connection codes.
    """
    if not isinstance(model, Model):
        model = as_model(model)
    if options is None:
        options = _DEFAULT
    elif not isinstance(options, SolverOptions):
        raise ConfigurationError(f"options must be a SolverOptions, got {shown(options)}")
    packed = _packed_model(model)
    spec, T, lead = task_parts(model, targets, ee=ee, mask=mask)
    q_first = None if q0 is None else _first_guess(model, q0, lead)
    rest_q = None if rest is None else _posture(model, rest, packed.tree)
    if T.shape[0] == 0:
        return _empty(model, spec, lead, options)
    use_seeds = q_first is None and options.start == "nearest"
    if q_first is None and rest_q is None:
        # the common call: everything but the targets packed once per model, end effectors,
        # masks and options
        template = packed.template(model, spec, options, use_seeds)
        out_q, out_f, out_i = layout.run(template, targets=T)
    else:
        out_q, out_f, out_i = layout.run(_pack(model, packed, spec, T, options, q_first, rest_q, use_seeds))
    return _result(spec, lead, options, out_q, out_f, out_i)


def _result(
    spec: TaskSpec,
    lead: tuple[int, ...],
    options: SolverOptions,
    out_q: Array,
    out_f: Array,
    out_i: NDArray[np.int64],
) -> IKResult:
    """The result over the kernel's outputs (made read-only by it; its fields are views of them)."""
    return IKResult(ee=spec.ee_names, method=options.method, lead=lead, out_q=out_q, out_f=out_f, out_i=out_i)


def _pack(
    model: Model,
    packed: _PackedModel,
    spec: TaskSpec,
    T: Array,
    options: SolverOptions,
    q0: Array | None,
    rest: Array | None,
    use_seeds: bool,
) -> layout.KernelInputs:
    return layout.pack(
        packed.tree,
        T,
        options=options,
        ee=spec.ee,
        kinds=spec.kinds,
        frames=spec.frames,
        q0=q0,
        rest=rest,
        seeds=packed.seeds(model) if use_seeds else None,
    )


def kernel_tree(model: Model) -> KernelTree:
    """The model's joint tree and limits packed for the IK kernels (:func:`layout.pack_tree`),
    built once per model."""
    return _packed_model(model).tree


@dataclass(eq=False)
class _PackedModel:
    """What a solve needs of a model, packed once: its tree, and its seed table when first used
    (sampling it costs milliseconds, so only ``start="nearest"`` builds it)."""

    tree: KernelTree
    table: SeedTable | None = None
    templates: dict[Any, layout.KernelInputs] = field(default_factory=dict)

    def seeds(self, model: Model) -> SeedTable:
        if self.table is None:
            self.table = seed_table(model)
        return self.table

    def template(
        self, model: Model, spec: TaskSpec, options: SolverOptions, use_seeds: bool
    ) -> layout.KernelInputs:
        """The packed call for ``spec``'s end effectors and masks, without first guesses or
        rest posture; its targets are replaced by each call's. Keyed by the spec itself (one
        object per model and ``ee``/``mask`` arguments) and the options' value."""
        key = (spec, options, use_seeds)
        inputs = self.templates.get(key)
        if inputs is None:
            if len(self.templates) >= _TEMPLATES_MAX:
                self.templates.clear()
            inputs = self.templates[key] = _pack(
                model, self, spec, _placeholder_targets(spec), options, None, None, use_seeds
            )
        return inputs


_PACKED: weakref.WeakKeyDictionary[Model, _PackedModel] = weakref.WeakKeyDictionary()


def _packed_model(model: Model) -> _PackedModel:
    packed = _PACKED.get(model)
    if packed is None:
        packed = _PackedModel(layout.pack_tree(model.tree, model.lower, model.upper))
        _PACKED[model] = packed
    return packed


def _placeholder_targets(spec: TaskSpec) -> Array:
    """Placeholder targets for a template call: one identity pose per end effector of ``spec``."""
    return np.broadcast_to(np.eye(4), (1, len(spec.ee), 4, 4))


def _first_guess(model: Model, q0: ArrayLike, lead: tuple[int, ...]) -> Array:
    q = model.check_q(q0)
    if q.ndim == 1:
        return q
    if q.shape[:-1] != lead:
        raise ConfigurationError(
            f"q0 must have shape ({model.dof},) or {(*lead, model.dof)} to match the targets, got {q.shape}"
        )
    return q.reshape(-1, model.dof)


def _posture(model: Model, rest: ArrayLike, tree: KernelTree) -> Array:
    q = model.check_q(rest)
    if q.shape != (model.dof,):
        raise ConfigurationError(f"rest must have shape ({model.dof},), got {q.shape}")
    # the null-space motion pulls toward rest while the limits push back: a rest outside them
    # makes every attempt stall, and the solve fails on targets that are trivially reachable
    lower, upper = tree.joint[LOWER], tree.joint[UPPER]
    outside = np.flatnonzero((q < lower) | (q > upper))
    if len(outside):
        j = int(outside[0])
        raise ConfigurationError(
            f"rest of joint {model.joints[j].name} is {q[j]:.6g}, outside its limits "
            f"[{lower[j]:.6g}, {upper[j]:.6g}]"
        )
    return q


def _empty(model: Model, spec: TaskSpec, lead: tuple[int, ...], opts: SolverOptions) -> IKResult:
    return _result(
        spec, lead, opts, np.zeros((0, model.dof)), np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    )
