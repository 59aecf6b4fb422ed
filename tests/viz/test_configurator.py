"""Assembly editing: attach, insert, remove, re-mount keep assemblies valid and codes consistent."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, assemble, build_model, forward_kinematics
from modman.catalog import Catalog, builtin_catalog
from modman.errors import AssemblyError, ConfigurationError, ModmanError
from modman.viz.configurator import Slot, attach, module_tree, remove, set_offset, slots


def test_inserting_the_1dof_module_after_the_large_joint_gives_the_papers_7dof_arm() -> None:
    six = assemble(PAPER_6DOF)
    seven, index = attach(six, (1, 1), "111", offset_deg=0)
    assert seven.codes() == PAPER_7DOF and seven.instances[index].module_id == "111"
    assert build_model(seven).dof == 7


def test_replace_the_end_effector_by_a_gripper_and_turn_it() -> None:
    asm = remove(assemble(PAPER_6DOF), 6)
    assert asm.codes() == "00010-21114-00212-22214-00512-23112"  # the chain now ends on a free port
    asm, index = attach(asm, (5, 1), "004", offset_deg=90)
    assert asm.codes() == "00010-21114-00212-22214-00512-23112-00402"
    assert set_offset(asm, index, 270).codes() == "00010-21114-00212-22214-00512-23112-00404"


def test_build_a_dual_arm_from_the_base_alone() -> None:
    asm, torso = attach(assemble("00010"), (0, 0), "003")
    assert asm.codes() == "00010-00311;00010-00321"  # a leaf torso ends a chain at each free port
    asm, _ = attach(asm, (torso, 1), "231", offset_deg=0)
    assert asm.codes() == "00010-00311-23111;00010-00321"
    asm, _ = attach(asm, (torso, 2), "232", port=1, offset_deg=180)  # mounted the other way round
    assert asm.codes() == "00010-00311-23111;00010-00321-23223"
    assert [s.port for s in slots(asm, free_only=True)] == [1, 0]


def test_a_chain_end_stays_where_it_was() -> None:
    dual = assemble("00010-00311-23111;00010-00321")
    asm, _ = attach(dual, (2, 1), "001")  # close the right arm; the left chain keeps its port
    assert asm.codes() == "00010-00311-23111-00101;00010-00321"


def test_mounting_by_the_distal_port_reverses_the_branch() -> None:
    asm, _ = attach(assemble("00010"), (0, 0), "211", port=1, offset_deg=90)
    assert asm.codes() == "00010-21122"
    model = build_model(asm)
    assert [j.sign for j in model.joints] == [-1, -1]


def test_slots_and_labels() -> None:
    asm = assemble(PAPER_6DOF)
    all_slots = slots(asm)
    assert [(s.instance, s.port, s.child) for s in all_slots] == [
        (i, p, i + 1) for i, p in zip(range(6), [0] + [1] * 5, strict=True)
    ]
    assert slots(asm, free_only=True) == ()
    assert all_slots[1].label(asm) == "m1 211 joint_large_a: port 1 (distal), insert before m2 002"
    assert Slot(5, 1).label(remove(asm, 6)) == "m5 231 joint_small_a: port 1 (distal), free"


@pytest.mark.parametrize(
    ("args", "kwargs", "error", "match"),
    [
        (((1, 1), "000"), {}, AssemblyError, "is a base"),
        (((1, 1), "999"), {}, ModmanError, "unknown module ID"),
        (((1, 1), "111"), {"port": 2}, AssemblyError, "has no port 2"),
        (((1, 1), "111"), {"offset_deg": 45}, ConfigurationError, "offset 45"),
        (((1, 0), "111"), {}, AssemblyError, "not a child port"),
        (((6, 0), "111"), {}, AssemblyError, "not a child port"),  # the end effector takes nothing
        (((5, 1), "004"), {}, AssemblyError, "no second port"),  # an end effector cannot be inserted
    ],
)
def test_bad_edits_are_one_line_errors(args: tuple, kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        attach(assemble(PAPER_6DOF), *args, **kwargs)


def test_bad_removals_and_offsets() -> None:
    asm = assemble(PAPER_6DOF)
    with pytest.raises(AssemblyError, match="the base stays"):
        remove(asm, 0)
    with pytest.raises(AssemblyError):
        remove(asm, 7)
    with pytest.raises(AssemblyError, match="has no offset"):
        set_offset(asm, 0, 90)


def test_removing_a_module_removes_what_hangs_from_it() -> None:
    assert remove(assemble(PAPER_6DOF), 2).codes() == "00010-21114"
    dual = assemble("00010-00311-23111-00101;00010-00321-23211-00101")
    assert remove(dual, 2).codes() == "00010-00321-23211-00101"  # the right arm goes


def test_module_tree_lists_every_module_and_end_effector() -> None:
    tree = module_tree(assemble("00010-00311-23111-00101;00010-00321"))
    lines = tree.splitlines()
    assert len(lines) == 4
    assert lines[0] == "- **m0** `000` base_link"
    assert lines[1].startswith("  - **m1** `003` torso") and lines[1].endswith("→ ee1")
    assert lines[3] == "      - **m3** `001` dummy_end_effector (on port 1 by port 0, 0°) → ee0"


CATALOG = builtin_catalog()
MOVABLE = sorted(m for m, s in CATALOG.items() if s.kind != "base")


@st.composite
def edits(draw: st.DrawFn, catalog: Catalog = CATALOG) -> list[tuple]:
    steps = []
    for _ in range(draw(st.integers(1, 8))):
        if draw(st.integers(0, 3)) == 0:
            steps.append(("remove", draw(st.integers(1, 20))))
        else:
            mid = draw(st.sampled_from(MOVABLE))
            steps.append(
                (
                    "attach",
                    draw(st.integers(0, 20)),
                    mid,
                    draw(st.integers(0, len(catalog[mid].ports) - 1)),
                    draw(st.sampled_from([0, 90, 180, 270])),
                )
            )
    return steps


@given(edits())
def test_any_edit_sequence_gives_an_assembly_that_its_codes_rebuild(steps: list[tuple]) -> None:
    asm = assemble("00010")
    for step in steps:
        try:
            if step[0] == "remove":
                asm = remove(asm, step[1] % len(asm.instances))
            else:
                choices = slots(asm)
                if not choices:
                    continue
                asm, _ = attach(
                    asm, choices[step[1] % len(choices)], step[2], port=step[3], offset_deg=step[4]
                )
        except ModmanError:
            continue  # refused edits (the base, an end effector inserted) leave asm as it was
        again = assemble(asm.codes())
        assert again.codes() == asm.codes()
        a, b = build_model(asm), build_model(again)
        assert a.dof == b.dof and len(a.links) == len(b.links)
        q = np.linspace(-0.5, 0.5, a.dof)
        np.testing.assert_allclose(forward_kinematics(a, q), forward_kinematics(b, q), atol=1e-12)
