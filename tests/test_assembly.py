"""Assemblies from connection codes and files: sharing rules, canonical order, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF
from modman.assembly import Assembly, ChainEnd, Instance, assemble
from modman.catalog import Catalog
from modman.errors import AssemblyError, CodeError, ModmanError, UnknownModuleError
from tests.strategies import assemblies

DUAL = "00010-00311-21114-00212-22214-00512-23112-00101;00010-00321-21214-00212-22114-00512-23212-00101"


def test_paper_example(builtin: Catalog) -> None:
    asm = assemble(PAPER_6DOF, builtin)
    assert len(asm.instances) == 7
    assert [i.module_id for i in asm.instances] == ["000", "211", "002", "222", "005", "231", "001"]
    assert asm.instances[1] == Instance("211", parent=0, parent_port=0, port=0, offset=4)
    assert asm.chains == (ChainEnd(6, None),)
    assert asm.codes() == PAPER_6DOF


def test_dual_arm_shares_base_and_torso(builtin: Catalog) -> None:
    asm = assemble(DUAL, builtin)
    assert len(asm.instances) == 2 + 2 * 6
    assert asm.chain_path(0)[:2] == asm.chain_path(1)[:2] == (0, 1)
    assert asm.instances[2].parent_port == 1 and asm.instances[8].parent_port == 2
    assert asm.codes() == DUAL


def test_typed_order_is_kept_and_canonical_reorders(builtin: Catalog) -> None:
    swapped = ";".join(reversed(DUAL.split(";")))
    asm = assemble(swapped, builtin)
    assert asm.codes() == swapped
    assert asm.canonical().codes() == DUAL


def test_chain_ending_on_a_free_port(builtin: Catalog) -> None:
    asm = assemble("00010-00311-21114-00101;00010-00321", builtin)
    assert asm.chains[1] == ChainEnd(1, 2)
    assert assemble("00010", builtin).chains == (ChainEnd(0, 0),)


@pytest.mark.parametrize(
    ("codes", "error", "message"),
    [
        ("00010-99914", UnknownModuleError, r"chain 1, module 2 \('99914'\): unknown module ID '999'"),
        (
            "00010-21134",
            CodeError,
            r"module 2 \('21134'\): branch digit 3 is out of range for module 211.*one of: 1, 2",
        ),
        ("00010-21110", CodeError, r"module 2 \('21110'\): offset digit must be 1..4"),
        ("00010-21115", CodeError, r"offset digit must be 1..4 .* got 5"),
        ("00011-21114", CodeError, r"module 1 \('00011'\): the base's offset digit is always 0"),
        ("00020-21114", CodeError, r"branch digit 2 is out of range for module 000"),
        ("21114-00010", CodeError, r"module 1 \('21114'\): a chain starts with a base"),
        ("00010-21114-00010", CodeError, r"module 3 \('00010'\): a base module may only be first"),
        ("00010-00101-21114", CodeError, r"module 3 \('21114'\): a module after an end effector"),
        ("00010-00111", CodeError, r"branch digit 1 is out of range for module 001"),
        (
            "00010-00311-00101;00010-00311-21114",
            AssemblyError,
            r"chain 2, module 3 \('21114'\): port 1 of instance 1 \(003\) is already taken by 001",
        ),
        (
            "00010-00311;00010-00311-21114",
            AssemblyError,
            r"chain 2, module 3 \('21114'\): chain 1 ends on port 1 of instance 1",
        ),
        (
            "00010-00311-21114;00010-00311",
            AssemblyError,
            r"chain 2, module 2 \('00311'\): chain 2 ends on port 1 of instance 1, "
            r"which an earlier chain continues",
        ),
        (PAPER_6DOF + ";" + PAPER_6DOF, AssemblyError, r"chain 2 duplicates chain 1"),
        ("00010-21114;00310-21114", CodeError, r"chain 2, module 1 \('00310'\): a chain starts with a base"),
        ("00010-00311-21114-00212;00010-00312-21114", AssemblyError, r"already taken"),
    ],
)
def test_bad_codes(builtin: Catalog, codes: str, error: type[ModmanError], message: str) -> None:
    with pytest.raises(error, match=message) as info:
        assemble(codes, builtin)
    assert "\n" not in str(info.value)


def test_two_port_base_may_use_both_ports(test_catalog: Catalog) -> None:
    asm = assemble("90010-90611;90020-90611", test_catalog)
    assert [c.instance for c in asm.chains] == [1, 2]
    assert asm.instances[2].parent_port == 1
    with pytest.raises(CodeError, match="same base"):
        assemble("90010-90611;91010", test_catalog)


@given(st.data())
def test_format_parse_is_identity_on_random_assemblies(data: st.DataObject) -> None:
    from modman.catalog import load_catalog

    catalog = load_catalog(Path(__file__).parent / "data" / "test_catalog.yaml")
    asm = data.draw(assemblies(catalog))
    codes = asm.codes()
    again = assemble(codes, catalog)
    assert again.codes() == codes
    assert again.canonical().codes() == asm.canonical().codes()
    assert len(again.instances) == len(asm.instances)


@given(st.text(alphabet="0123456789-;", max_size=40))
def test_random_codes_only_raise_modman_errors(text: str) -> None:
    from modman.catalog import builtin_catalog, load_catalog

    for catalog in (builtin_catalog(), load_catalog(Path(__file__).parent / "data" / "test_catalog.yaml")):
        try:
            asm = assemble(text, catalog)
        except ModmanError:
            continue
        assert asm.codes() == text


def test_assembly_file_round_trip(builtin: Catalog, tmp_path: Path) -> None:
    asm = assemble(DUAL, builtin)
    data = asm.to_data()
    for suffix, dump in ((".json", json.dumps), (".yaml", yaml.safe_dump)):
        path = tmp_path / f"dual{suffix}"
        path.write_text(dump(data))
        again = Assembly.from_file(path, builtin)
        assert again.codes() == DUAL


def test_assembly_file_canonical_order_and_end_ports(builtin: Catalog, tmp_path: Path) -> None:
    modules = [
        {"module": "000"},
        {"module": "003", "parent": 0, "parent_port": 0, "port": 0, "offset": 0, "end_port": 2},
        {"module": "211", "parent": 1, "parent_port": 1, "port": 0, "offset": 270},
        {"module": "001", "parent": 2, "parent_port": 1, "port": 0, "offset": 90},
    ]
    path = tmp_path / "a.yaml"
    path.write_text(yaml.safe_dump(modules))
    assert Assembly.from_file(path, builtin).codes() == "00010-00311-21114-00102;00010-00321"


@pytest.mark.parametrize(
    ("modules", "message"),
    [
        ([], r"non-empty list"),
        ([{"module": "211"}], r"the first instance must be a base"),
        (
            [{"module": "000"}, {"module": "211", "parent": 0, "parent_port": 0, "port": 0}],
            r"missing key 'offset'",
        ),
        (
            [{"module": "000"}, {"module": "211", "parent": 0, "parent_port": 0, "port": 0, "offset": 45}],
            r"'offset' is 45 degrees",
        ),
        (
            [{"module": "000"}, {"module": "211", "parent": 3, "parent_port": 0, "port": 0, "offset": 0}],
            r"'parent' must be the index of an earlier instance",
        ),
        (
            [{"module": "000"}, {"module": "211", "parent": 0, "parent_port": 5, "port": 0, "offset": 0}],
            r"parent_port 5 is not a port of 000",
        ),
        (
            [{"module": "000"}, {"module": "003", "parent": 0, "parent_port": 0, "port": 0, "offset": 0}],
            r"needs 'end_port', one of: 1, 2",
        ),
        (
            [
                {"module": "000"},
                {"module": "211", "parent": 0, "parent_port": 0, "port": 0, "offset": 0},
                {"module": "002", "parent": 1, "parent_port": 1, "port": 0, "offset": 0},
                {"module": "002", "parent": 1, "parent_port": 1, "port": 0, "offset": 0},
            ],
            r"also taken by instance 2",
        ),
        ([{"module": "000", "wat": 1}], r"unknown key 'wat'"),
        ([{"module": 211}], r"'module' must be a quoted three-digit module ID"),
    ],
)
def test_bad_assembly_files(builtin: Catalog, tmp_path: Path, modules: list, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(modules))
    with pytest.raises(AssemblyError, match=message):
        Assembly.from_file(path, builtin)


def test_corrupt_assembly_files(builtin: Catalog, tmp_path: Path) -> None:
    bad_json = tmp_path / "x.json"
    bad_json.write_text("[{")
    with pytest.raises(AssemblyError, match=r"x.json: not valid JSON"):
        Assembly.from_file(bad_json, builtin)
    bad_yaml = tmp_path / "x.yaml"
    bad_yaml.write_text("- {module: [")
    with pytest.raises(AssemblyError, match=r"x.yaml: not valid YAML"):
        Assembly.from_file(bad_yaml, builtin)
    for text in ("[" * 100_000 + "]" * 100_000, '[{"module": "000", "offset": 1' + "0" * 5000 + "}]"):
        bad_json.write_text(text)  # nested past Python's recursion limit; past its int digit limit
        with pytest.raises(AssemblyError, match=r"x.json: not valid JSON"):
            Assembly.from_file(bad_json, builtin)


def test_seven_dof_variant(builtin: Catalog) -> None:
    asm = assemble(PAPER_7DOF, builtin)
    assert asm.instances[2].module_id == "111" and asm.instances[2].parent == 1


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (True, r"instance 1: 'parent' must be a non-negative integer, got True"),
        (0.0, r"instance 1: 'parent' must be a non-negative integer, got 0.0"),
        ("0", r"instance 1: 'parent' must be a non-negative integer, got '0'"),
        (-1, r"instance 1: 'parent' must be a non-negative integer, got -1"),
        (10**400, r"instance 1: 'parent' must be a non-negative integer, got an integer of 1329 bits"),
    ],
)
def test_assembly_numbers_follow_the_validation_rules(builtin: Catalog, value: object, message: str) -> None:
    data = [{"module": "000"}, {"module": "211", "parent": value, "parent_port": 0, "port": 0, "offset": 0}]
    with pytest.raises(AssemblyError, match=r"^a.yaml, " + message) as info:
        Assembly.from_data(data, builtin, source="a.yaml")
    assert "\n" not in str(info.value)


def test_numpy_integers_are_integers(builtin: Catalog) -> None:
    import numpy as np

    data = {
        "schema": "modman-assembly/1",
        "modules": [
            {"module": "000"},
            {
                "module": "211",
                "parent": np.int64(0),
                "parent_port": np.int32(0),
                "port": np.uint8(0),
                "offset": np.int16(270),
            },
            {"module": "001", "parent": np.int64(1), "parent_port": 1, "port": 0, "offset": 0, "name": "tip"},
        ],
    }
    assert Assembly.from_data(data, builtin).codes() == "00010-21114-00101"


def test_mapping_form_keys_are_checked(builtin: Catalog) -> None:
    with pytest.raises(AssemblyError, match=r"^a.yaml: unknown key 'module', one of: modules, schema"):
        Assembly.from_data({"module": []}, builtin, source="a.yaml")
    with pytest.raises(AssemblyError, match=r"^a.yaml: 'modules' must be a non-empty list"):
        Assembly.from_data({"schema": "modman-assembly/1", "modules": []}, builtin, source="a.yaml")
