"""The simulator's physics is unchanged by speed work: reference runs recomputed to 1e-9."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from tests.sim import golden


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(golden.PATH) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("name", list(golden.CONFIGS))
def test_closed_loop_matches_the_reference_run(name: str, reference: dict[str, np.ndarray]) -> None:
    new = golden.loop_run(name)
    assert set(new) <= set(reference)
    for key, value in new.items():
        # the same arithmetic in the same order gives the same bits; 1e-9 leaves room for a
        # different libm, never for a different model
        np.testing.assert_allclose(value, reference[key], rtol=0.0, atol=1e-9, err_msg=key)


def test_master_matches_the_reference_run(reference: dict[str, np.ndarray]) -> None:
    new = golden.master_run()
    for key, value in new.items():
        np.testing.assert_allclose(value, reference[key], rtol=0.0, atol=1e-9, err_msg=key)
