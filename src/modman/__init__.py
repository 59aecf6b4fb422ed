"""modman: kinematic models of reconfigurable modular manipulators from their connection codes.

Quick start::

    import modman
    model = modman.build_model("00010-21114-00212-22214-00512-23112-00101")
    T = modman.forward_kinematics(model, q)            # (..., n_ee, 4, 4)
    J = modman.jacobian(model, q, frame="body")        # (..., n_ee, 6, n)
"""

import os as _os

# MuJoCo picks its OpenGL backend when it is first imported: without a display, offscreen
# rendering (the wrist camera, modman.perception) needs Mesa's EGL. An explicit MUJOCO_GL wins.
if not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

from modman.assembly import Assembly, ChainEnd, Instance, assemble
from modman.catalog import Catalog, ModuleSpec, builtin_catalog, load_catalog
from modman.errors import (
    AssemblyError,
    CatalogError,
    CodeError,
    ConfigurationError,
    ModmanError,
    UnknownModuleError,
    UnknownNameError,
)
from modman.kinematics import fk_and_jacobian, forward_kinematics, jacobian, link_poses
from modman.model import JointInfo, LinkInfo, Model, build_model

__version__ = "0.1.0"

PAPER_6DOF = "00010-21114-00212-22214-00512-23112-00101"
"""The paper's example (Fig. 8): base-LargeA-LinkA-MedB-LinkB-SmallA-Dummy, a 6-DOF right arm."""

PAPER_7DOF = "00010-21114-11111-00212-22214-00512-23112-00101"
"""The 7-DOF variant: the 1-DOF module joined directly after the large 2-DOF module, as section II-B
says ("assembled following the first 2-DOF joint module"). Section IV-C instead connects it "at the
end of the first configuration"; the paper gives no code for either, so this one is our reading."""

__all__ = [
    "PAPER_6DOF",
    "PAPER_7DOF",
    "Assembly",
    "AssemblyError",
    "Catalog",
    "CatalogError",
    "ChainEnd",
    "CodeError",
    "ConfigurationError",
    "Instance",
    "JointInfo",
    "LinkInfo",
    "Model",
    "ModmanError",
    "ModuleSpec",
    "UnknownModuleError",
    "UnknownNameError",
    "assemble",
    "build_model",
    "builtin_catalog",
    "fk_and_jacobian",
    "forward_kinematics",
    "jacobian",
    "link_poses",
    "load_catalog",
]
