"""Side-panel sections of the viewer: the robot (codes, module tree), display toggles, exports."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

from modman.model import Model
from modman.viz.configurator import module_tree

__all__ = ["DisplayPanel", "ExportPanel", "RobotPanel", "export_files"]


class RobotPanel:
    """The connection code, the DOF and end effectors, the module tree, and (standalone) a code
    field to type codes into.

    Args:
        gui: ``server.gui``.
        on_codes: Called with typed codes when the user applies them; ``None`` when the
            topology follows a stream (the field is then read-only).
    """

    def __init__(self, gui: Any, on_codes: Callable[[str], None] | None) -> None:
        folder = gui.add_folder("Robot")
        with folder:
            self.summary = gui.add_markdown("No robot yet.")
            self.codes = gui.add_text("Codes", initial_value="", disabled=on_codes is None)
            self.apply = gui.add_button("Build from codes", visible=on_codes is not None)
            self.message = gui.add_markdown("")
            self.status = gui.add_markdown("", visible=on_codes is None)
        with gui.add_folder("Module tree", expand_by_default=False):
            self.tree = gui.add_markdown("")
        if on_codes is not None:
            self.apply.on_click(lambda _: on_codes(self.codes.value.strip()))

    def show(self, model: Model) -> None:
        """Describe ``model``."""
        ees = ", ".join(model.end_effectors)
        self.summary.content = (
            f"`{model.codes}`\n\n{model.dof} DOF, {len(model.links)} link elements, "
            f"{len(model.assembly.instances)} modules, end effectors {ees}"
        )
        self.codes.value = model.codes
        self.tree.content = module_tree(model.assembly)

    def error(self, text: str) -> None:
        """Show a problem (or clear it with ``""``)."""
        self.message.content = f"**error:** {text}" if text else ""


class DisplayPanel:
    """Checkboxes for what the scene shows (the trail is on by default only when following)."""

    def __init__(self, gui: Any, *, trail: bool = True) -> None:
        with gui.add_folder("Display"):
            self.ports = gui.add_checkbox("Port frames", initial_value=False)
            self.end_effectors = gui.add_checkbox("End-effector frames", initial_value=True)
            self.trail = gui.add_checkbox("End-effector trail", initial_value=trail)
            self.workspace = gui.add_checkbox(
                "Workspace cloud",
                initial_value=False,
                hint="Outer shell of the reachable voxels (modman.workspace), coloured by manipulability.",
            )


def export_files(model: Model) -> dict[str, tuple[str, bytes]]:
    """The files the export buttons offer: ``{kind: (file name, content)}``."""
    import yaml

    from modman.export import to_mjcf, to_urdf

    return {
        "codes": ("modman_codes.txt", (model.codes + "\n").encode()),
        "assembly": (
            "modman_assembly.yaml",
            yaml.safe_dump(model.assembly.to_data(), sort_keys=False).encode(),
        ),
        "urdf": ("modman.urdf", to_urdf(model).encode()),
        "mjcf": ("modman_mjcf.xml", to_mjcf(model).encode()),
    }


class ExportPanel:
    """Buttons that download the current robot as codes, an assembly file, URDF or MJCF.

    Args:
        gui: ``server.gui``.
        model: Returns the current model (or ``None``).
    """

    LABELS: ClassVar[dict[str, str]] = {
        "codes": "Codes (.txt)",
        "assembly": "Assembly (.yaml)",
        "urdf": "URDF",
        "mjcf": "MJCF (MuJoCo)",
    }

    def __init__(self, gui: Any, model: Callable[[], Model | None]) -> None:
        self._model = model
        self.buttons: dict[str, Any] = {}
        with gui.add_folder("Export"):
            for kind, label in self.LABELS.items():
                button = gui.add_button(label)
                button.on_click(lambda event, kind=kind: self._send(kind, event.client))
                self.buttons[kind] = button

    def _send(self, kind: str, client: Any) -> None:
        model = self._model()
        if model is None or client is None:
            return
        name, content = export_files(model)[kind]
        client.send_file_download(name, content, save_immediately=True)
