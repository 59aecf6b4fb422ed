"""The configurator panel: pick a module, a port (or click a green marker), an offset."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from modman.assembly import OFFSET_DEGREES, Assembly
from modman.catalog import Catalog
from modman.viz.configurator import Slot, slots

__all__ = ["ConfiguratorPanel"]


class ConfiguratorPanel:
    """Widgets over :mod:`modman.viz.configurator`; edits go through ``on_edit``.

    Choosing a module, then clicking a free port in the scene (or picking one in *Port* and
    pressing *Attach*) plugs the module in; changing *Offset* afterwards re-mounts the module just
    attached at once. A port that holds a module is an insertion point.

    Args:
        gui: ``server.gui``.
        catalog: Modules offered.
        actions: The viewer's edit entry points: ``attach(slot, module_id, port, offset_deg)``,
            ``set_offset(offset_deg)`` (of the last attached module), ``remove(instance)``,
            ``undo()``.
        enabled: False when the topology follows a stream.
    """

    def __init__(
        self, gui: Any, catalog: Catalog, actions: dict[str, Callable[..., None]], *, enabled: bool
    ) -> None:
        self._actions = actions
        self._modules = {f"{s.id} {s.name}": s.id for s in catalog.values() if s.kind != "base"}
        self._catalog = catalog
        self._slots: dict[str, Slot] = {}
        self._instances: dict[str, int] = {}
        with gui.add_folder("Configurator", expand_by_default=enabled):
            if not enabled:
                gui.add_markdown("The topology follows the stream; the configurator is off.")
            self.module = gui.add_dropdown("Module", tuple(self._modules), disabled=not enabled)
            self.mount = gui.add_dropdown("By its port", ("0",), disabled=not enabled)
            self.offset = gui.add_dropdown(
                "Offset", tuple(f"{d}°" for d in OFFSET_DEGREES), disabled=not enabled
            )
            self.slot = gui.add_dropdown("Port", ("(none)",), disabled=not enabled)
            self.attach = gui.add_button("Attach", disabled=not enabled)
            self.target = gui.add_dropdown("Module to remove", ("(none)",), disabled=not enabled)
            self.remove = gui.add_button("Remove it (and what hangs from it)", disabled=not enabled)
            self.undo = gui.add_button("Undo", disabled=not enabled)
            gui.add_markdown("Or click a green free-port marker in the scene to attach the module there.")
        self._update_mount()
        self.module.on_update(lambda _: self._update_mount())
        self.attach.on_click(lambda _: self._attach_selected())
        self.offset.on_update(lambda _: actions["set_offset"](self.offset_deg))
        self.remove.on_click(lambda _: self._remove_selected())
        self.undo.on_click(lambda _: actions["undo"]())

    @property
    def module_id(self) -> str:
        """Selected module ID."""
        return self._modules[self.module.value]

    @property
    def mount_port(self) -> int:
        """Selected port of the new module that connects to the parent."""
        return int(self.mount.value.split(" ")[0])

    @property
    def offset_deg(self) -> int:
        """Selected offset in degrees."""
        return int(self.offset.value.rstrip("°"))

    def show(self, asm: Assembly) -> None:
        """Refresh the port and module choices for ``asm``."""
        self._slots = {s.label(asm): s for s in slots(asm)}
        free_first = sorted(self._slots, key=lambda k: self._slots[k].child is not None)
        self.slot.options = tuple(free_first) or ("(none)",)
        self._instances = {
            f"m{i} {asm.instances[i].module_id} {asm.module(i).name}": i for i in range(1, len(asm.instances))
        }
        self.target.options = tuple(reversed(self._instances)) or ("(none)",)

    def _update_mount(self) -> None:
        spec = self._catalog[self.module_id]
        self.mount.options = tuple(f"{p} {port.name}" for p, port in enumerate(spec.ports))

    def clicked(self, slot: Slot) -> None:
        """A free-port marker was clicked: attach the selected module there."""
        self._actions["attach"](slot, self.module_id, self.mount_port, self.offset_deg)

    def _attach_selected(self) -> None:
        slot = self._slots.get(self.slot.value)
        if slot is not None:
            self._actions["attach"](slot, self.module_id, self.mount_port, self.offset_deg)

    def _remove_selected(self) -> None:
        instance = self._instances.get(self.target.value)
        if instance is not None:
            self._actions["remove"](instance)
