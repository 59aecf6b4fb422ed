"""The public conformance set (tests/data/conformance, copied unedited from shared/conformance)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from modman import build_model, fk_and_jacobian
from modman.catalog import Catalog


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_every_case_to_1e9(
    conformance_catalog: Catalog, conformance_cases: list[dict[str, Any]], backend: str
) -> None:
    assert len(conformance_cases) == 24
    for case in conformance_cases:
        model = build_model(case["codes"], catalog=conformance_catalog)
        assert model.dof == case["dof"], case["codes"]
        q = np.array(case["q"], dtype=np.float64)
        T, J_space = fk_and_jacobian(model, q, frame="space", backend=backend)  # type: ignore[arg-type]
        _, J_body = fk_and_jacobian(model, q, frame="body", backend=backend)  # type: ignore[arg-type]
        assert [e["name"] for e in case["end_effectors"]] == list(model.end_effectors)
        for e, expected in enumerate(case["end_effectors"]):
            np.testing.assert_allclose(T[e], np.array(expected["T"]), atol=1e-9, rtol=0)
            n = model.dof
            np.testing.assert_allclose(
                J_space[e], np.array(expected["J_space"]).reshape(6, n), atol=1e-9, rtol=0
            )
            np.testing.assert_allclose(
                J_body[e], np.array(expected["J_body"]).reshape(6, n), atol=1e-9, rtol=0
            )
