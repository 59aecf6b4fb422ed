"""Batched kinematics called from several Python threads at once (a viewer and a simulator do)."""

from __future__ import annotations

import threading

import numpy as np

from modman import PAPER_7DOF, build_model, fk_and_jacobian


def test_parallel_kernel_from_concurrent_threads() -> None:
    model = build_model(PAPER_7DOF)
    q = np.random.default_rng(0).uniform(model.lower, model.upper, size=(6000, model.dof))  # parallel path
    T_ref, J_ref = fk_and_jacobian(model, q, frame="body")
    mismatches: list[int] = []

    def work() -> None:
        for _ in range(5):
            T, J = fk_and_jacobian(model, q, frame="body")
            if not (np.array_equal(T, T_ref) and np.array_equal(J, J_ref)):
                mismatches.append(1)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not any(t.is_alive() for t in threads)
    assert mismatches == []


def _child_fk(q: np.ndarray) -> np.ndarray:
    model = build_model(PAPER_7DOF)
    return fk_and_jacobian(model, q, frame="body")[0]


def test_forked_workers_after_a_parallel_call() -> None:
    import multiprocessing

    model = build_model(PAPER_7DOF)
    q = np.random.default_rng(1).uniform(model.lower, model.upper, size=(6000, model.dof))
    T_ref = fk_and_jacobian(model, q, frame="body")[0]  # the parent starts the OpenMP threads
    with multiprocessing.get_context("fork").Pool(2) as pool:
        results = pool.map_async(_child_fk, [q, q]).get(timeout=120)
    for T in results:
        np.testing.assert_array_equal(T, T_ref)
