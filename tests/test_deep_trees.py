"""Deep trees: the documented module bound holds in every reader and writer, and at the bound
everything modman writes it reads back (no recursion limit, no traceback)."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from modman import build_model, forward_kinematics
from modman.assembly import Assembly, assemble
from modman.errors import AssemblyError, CodeError
from modman.export import to_mjcf
from modman.protocol import MAX_CODE_ENTRIES, MAX_MODULES
from tests.cli.helpers import run


def _chain(links: int) -> str:
    return "00010-" + "-".join(["00211"] * links) + "-00101"


DEEPEST = _chain(MAX_MODULES - 2)  # base + links + end effector = MAX_MODULES instances


def test_the_deepest_allowed_chain_round_trips_through_every_format(tmp_path: Path) -> None:
    asm = assemble(DEEPEST)
    assert len(asm.instances) == MAX_MODULES
    assert asm.canonical().codes() == DEEPEST
    for suffix in (".yaml", ".json"):
        path = tmp_path / f"a{suffix}"
        path.write_text(json.dumps(asm.to_data()) if suffix == ".json" else yaml.safe_dump(asm.to_data()))
        again = Assembly.from_file(path)
        assert again.codes() == DEEPEST
    model = build_model(asm)
    xml = to_mjcf(model, meshes=False, visuals=False)
    assert xml.count("<body ") == len(model.links)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    site = m.site("ee0").id
    T = forward_kinematics(model, np.zeros(0))[0]
    np.testing.assert_allclose(d.site_xpos[site], T[:3, 3], atol=1e-9)


def test_one_module_more_is_refused_by_codes_files_and_the_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    too_deep = _chain(MAX_MODULES - 1)
    with pytest.raises(AssemblyError, match=f"at most {MAX_MODULES} modules"):
        assemble(too_deep)
    data = assemble(DEEPEST).to_data()
    data["modules"].insert(-1, dict(data["modules"][-2], parent=len(data["modules"]) - 2))
    data["modules"][-1]["parent"] = len(data["modules"]) - 2
    path = tmp_path / "deep.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(AssemblyError, match=f"at most {MAX_MODULES} modules"):
        Assembly.from_file(path)
    for args in (["codes", too_deep, "--to-file", str(tmp_path / "x.yaml")], ["model", str(path)]):
        code, out, err = run(capsys, *args)
        assert code == 2 and out == "" and err.startswith("error: ") and len(err.splitlines()) == 1, err
    assert not (tmp_path / "x.yaml").exists()


def test_a_huge_code_string_is_refused_before_it_is_parsed() -> None:
    with pytest.raises(CodeError, match=f"more than the {MAX_CODE_ENTRIES:,} a code string may hold"):
        assemble(_chain(100_000))
