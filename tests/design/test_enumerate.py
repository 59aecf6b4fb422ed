"""Enumeration: skeletons agree with the model, counts add up, and pruning merges only identical robots."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from modman import Model, build_model, forward_kinematics, link_poses, se3
from modman.catalog import Catalog
from modman.catalog.geometry import Cylinder
from modman.design import count_raw, enumerate_assemblies, enumerate_raw, task_from_dict
from modman.design.enumerate import codes_of
from modman.design.genetic import _Space
from modman.design.skeleton import build_steps, signature, skeleton_of

SMALL = {"000": 1, "002": 1, "211": 1, "001": 1}
BASE = se3.from_xyz_rpy([0.1, -0.2, 0.3], [0.0, 0.0, 0.4])


def capsules(model: Model, q: np.ndarray) -> set[tuple[float, ...]]:
    """Capsules posed through the model's own link poses: unordered end points and radius, rounded."""
    T = link_poses(model, q)
    out = set()
    for k, link in enumerate(model.links):
        spec = model.assembly.module(link.instance)
        for shape in spec.geometry.get(spec.links[link.module_link], ()):
            assert isinstance(shape, Cylinder)
            a = T[k, :3, :3] @ np.array(shape.start) + T[k, :3, 3]
            b = T[k, :3, :3] @ np.array(shape.end) + T[k, :3, 3]
            pa, pb = sorted([tuple(np.round(a, 7)), tuple(np.round(b, 7))])
            out.add((*pa, *pb, shape.radius))
    return out


def test_skeletons_agree_with_the_model(builtin: Catalog) -> None:
    rng = np.random.default_rng(1)
    inv = {"000": 1, "005": 1, "212": 1, "231": 1, "003": 1, "004": 1}
    # seeded random assemblies of the 1.3 million (the torso in any port pair, any mounting)
    task = task_from_dict(
        {"inventory": inv, "goals": [{"xyz": [0.0, 0.0, 1.0]}], "search": {"max_modules": 6}}
    )
    space = _Space(task, np.random.default_rng(0))
    for genes in [space.random() for _ in range(600)]:
        sk = skeleton_of(build_steps(genes, builtin, BASE), builtin)
        model = build_model(codes_of(genes), catalog=builtin, T_world_base=BASE)
        assert sk.dof == model.dof
        from modman import jacobian

        np.testing.assert_allclose(sk.screws, jacobian(model, np.zeros(model.dof))[0].T, atol=1e-12)
        np.testing.assert_allclose(sk.M, forward_kinematics(model, np.zeros(model.dof))[0], atol=1e-12)
        np.testing.assert_allclose(sk.lower, model.lower)
        assert sk.mass == pytest.approx(sum(builtin[g[0]].mass for g in genes))
        q = rng.uniform(-1.5, 1.5, model.dof)
        T = np.eye(4)
        for j in range(model.dof):
            T = T @ se3.exp(sk.screws[j], q[j])
        np.testing.assert_allclose(T @ sk.M, forward_kinematics(model, q)[0], atol=1e-12)


def test_counts_add_up(builtin: Catalog) -> None:
    inv = {"000": 1, "002": 2, "221": 1, "003": 1, "001": 1, "004": 1}
    raw = list(enumerate_raw(inv, builtin, max_modules=5))
    assert len(raw) == len(set(raw)) == count_raw(inv, builtin, max_modules=5)
    e = enumerate_assemblies(inv, builtin, max_modules=5)
    assert e.complete and e.raw_count == len(raw) == sum(c.multiplicity for c in e.candidates)
    assert len(e.candidates) < len(raw)
    assert all(len(c.genes) <= 5 and c.genes[0][0] == "000" for c in e.candidates)
    # by hand: a base and an end effector only (4 offsets each, 2 end effectors), nothing to prune
    assert count_raw({"000": 1, "001": 1, "004": 1}, builtin, max_modules=2) == 8
    assert count_raw(inv, builtin, max_modules=1) == 0


def test_pruning_merges_exactly_the_identical_robots(builtin: Catalog) -> None:
    raw = list(enumerate_raw(SMALL, builtin, max_modules=4))
    e = enumerate_assemblies(SMALL, builtin, max_modules=4, T_world_base=BASE)
    classes: dict[bytes, list[tuple]] = defaultdict(list)
    for genes in raw:
        classes[signature(build_steps(genes, builtin, BASE))].append(genes)
    assert set(classes) == {c.key for c in e.candidates}
    rep = {c.key: c for c in e.candidates}
    for key, members in classes.items():
        assert rep[key].genes == min(members) and rep[key].multiplicity == len(members)
    rng = np.random.default_rng(2)
    fingerprints = {}
    for key, members in classes.items():
        first = build_model(codes_of(members[0]), catalog=builtin, T_world_base=BASE)
        n = first.dof
        qs = rng.uniform(-2.0, 2.0, (3, n))
        ref = [(forward_kinematics(first, q)[0], q, capsules(first, q)) for q in qs]
        for genes in members[1:]:  # every merged assembly is the same robot
            model = build_model(codes_of(genes), catalog=builtin, T_world_base=BASE)
            for T, q, caps in ref:
                np.testing.assert_allclose(forward_kinematics(model, q)[0], T, atol=1e-9)
                assert capsules(model, q) == caps
        q = np.linspace(-0.7, 0.9, n)
        fingerprints[key] = (n, np.round(forward_kinematics(first, q)[0], 6).tobytes(), len(members[0]))
    # distinct classes are distinct robots: no two share the tool pose at a generic configuration
    assert len(set(fingerprints.values())) == len(fingerprints)


def genes_of(codes: str) -> tuple[tuple[str, int, int], ...]:
    return tuple((c[:3], int(c[3]), int(c[4])) for c in codes.split("-"))


def test_known_symmetries(builtin: Catalog) -> None:
    def steps(codes: str) -> tuple:
        return build_steps(genes_of(codes), builtin, np.eye(4))

    def sig(codes: str) -> bytes:
        return signature(steps(codes))

    # the link tube turned by 90 degrees, the next module turned back: one robot
    assert sig("00010-00211-21114-00101") == sig("00010-00212-21113-00101")
    # the link tube mounted the other way round: one robot
    assert sig("00010-00211-21114-00101") == sig("00010-00221-21114-00101")
    # the roll joint of 211 would absorb its offset but for its joint range: two robots
    assert sig("00010-21111-00101") != sig("00010-21112-00101")
    # 211 mounted the other way round: another robot
    assert sig("00010-21111-00101") != sig("00010-21121-00101")
    # the dummy end effector turned: another tool frame, unless the goals are positions only
    assert signature(steps("00010-21111-00101")) != signature(steps("00010-21111-00102"))
    assert signature(steps("00010-21111-00101"), position_only=True) == signature(
        steps("00010-21111-00102"), position_only=True
    )


def test_limit_stops_early(builtin: Catalog) -> None:
    e = enumerate_assemblies(SMALL, builtin, max_modules=4, limit=10)
    assert not e.complete and len(e.candidates) == 11
