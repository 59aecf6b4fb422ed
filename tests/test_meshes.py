"""Procedural link-element meshes: they fill the catalog geometry, in the link frame, by kind."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics, link_poses
from modman.catalog import Catalog, catalog_from_dict
from modman.catalog.geometry import Cylinder, Sphere
from modman.meshes import KIND_COLORS, link_color, link_mesh, model_meshes, module_meshes

trimesh = pytest.importorskip("trimesh")


def _extent(shapes: tuple[Cylinder | Sphere, ...]) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box that every shape fits in (exact for axis-aligned cylinders)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for s in shapes:
        if isinstance(s, Sphere):
            lo, hi = np.minimum(lo, s.center - s.radius), np.maximum(hi, s.center + s.radius)
            continue
        a, b = np.asarray(s.start), np.asarray(s.end)
        axis = (b - a) / np.linalg.norm(b - a)
        reach = s.radius * np.sqrt(np.clip(1 - axis**2, 0, 1))
        lo = np.minimum(lo, np.minimum(a, b) - reach)
        hi = np.maximum(hi, np.maximum(a, b) + reach)
    return lo, hi


def test_every_link_with_geometry_gets_a_mesh_filling_it(builtin: Catalog) -> None:
    count = 0
    for spec in builtin.values():
        meshes = module_meshes(spec)
        assert set(meshes) == {name for name, shapes in spec.geometry.items() if shapes}
        for name, mesh in meshes.items():
            lo, hi = _extent(spec.geometry[name])
            np.testing.assert_allclose(mesh.bounds[0], lo, atol=1e-9)
            np.testing.assert_allclose(mesh.bounds[1], hi, atol=1e-9)
            count += 1
    assert count >= 25


def test_a_cylinder_mesh_has_the_cylinder_volume(builtin: Catalog) -> None:
    spec = builtin["002"]  # link A: one cylinder
    mesh = link_mesh(spec, "tube", sections=64)
    assert mesh is not None and mesh.is_watertight
    (cyl,) = spec.geometry["tube"]
    assert isinstance(cyl, Cylinder)
    assert mesh.volume == pytest.approx(cyl.volume, rel=2e-3)


def test_colours_follow_the_module_kind_and_alternate_per_link(builtin: Catalog) -> None:
    joint = builtin["211"]
    colors = [tuple(link_mesh(joint, k).visual.face_colors[0][:3]) for k in range(3)]  # type: ignore[union-attr]
    assert colors[0] == KIND_COLORS["joint"] == colors[2] != colors[1]
    assert colors == [link_color(joint, k) for k in range(3)]
    tip = link_mesh(builtin["001"], 0)
    assert tip is not None and tuple(tip.visual.face_colors[0][:3]) == KIND_COLORS["end_effector"]


def test_meshes_placed_at_link_poses_draw_the_arm_up_to_its_tool(builtin: Catalog) -> None:
    model = build_model(PAPER_6DOF)
    meshes = model_meshes(model)
    assert len(meshes) == len(model.links) and all(m is not None for m in meshes)
    q = np.zeros(model.dof)
    T = link_poses(model, q)
    scene = trimesh.util.concatenate([m.copy().apply_transform(T[k]) for k, m in enumerate(meshes)])  # type: ignore[union-attr]
    tool_z = forward_kinematics(model, q)[0, 2, 3]
    assert scene.bounds[0, 2] == pytest.approx(0.0, abs=1e-12)  # the base plate stands on z = 0
    assert scene.bounds[1, 2] == pytest.approx(tool_z, abs=1e-9)  # the dummy's tip is its TCP
    # a bent configuration moves the meshes with their links
    q = np.array([0.3, 1.0, -0.5, 0.4, 0.2, 0.0])
    T = link_poses(model, q)
    tip = meshes[-1].copy().apply_transform(T[-1])  # type: ignore[union-attr]
    tcp = forward_kinematics(model, q)[0, :3, 3]
    assert np.linalg.norm(tip.vertices - tcp, axis=1).max() <= math.hypot(0.04, 0.04) + 1e-9


def test_model_meshes_are_independent_copies() -> None:
    model = build_model(PAPER_7DOF)
    a, b = model_meshes(model), model_meshes(model)
    assert a[1] is not b[1]
    a[1].apply_translation([1.0, 0.0, 0.0])  # type: ignore[union-attr]
    assert not np.allclose(a[1].bounds, b[1].bounds)  # type: ignore[union-attr]


def test_links_without_geometry_have_no_mesh() -> None:
    catalog = catalog_from_dict(
        {
            "schema": "modman-catalog/1",
            "modules": {
                "000": {
                    "name": "bare_base",
                    "kind": "base",
                    "links": ["plate"],
                    "ports": [{"name": "top", "link": "plate", "xyz": [0, 0, 0.1], "rpy": [0, 0, 0]}],
                },
                "010": {
                    "name": "ball",
                    "kind": "end_effector",
                    "links": ["ball"],
                    "ports": [{"name": "mount", "link": "ball", "xyz": [0, 0, 0], "rpy": [3.14159, 0, 0]}],
                    "geometry": {"ball": [{"type": "sphere", "center": [0, 0, 0.05], "radius": 0.05}]},
                },
            },
        }
    )
    model = build_model("00010-01001", catalog=catalog)
    bare, ball = model_meshes(model)
    assert bare is None and ball is not None
    np.testing.assert_allclose(ball.bounds, [[-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]], atol=1e-9)
