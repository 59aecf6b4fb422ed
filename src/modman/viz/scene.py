"""The robot in a viser scene: one mesh per link element, posed by eq. (6), plus its frames.

Scene tree, rebuilt under a fresh group on every topology change::

    /robot/g{n}/links/m{i}_{link}          frame at the link pose (updated every redraw)
        .../mesh                           the link element's mesh (in the link frame)
        .../port{p}                        port frames (toggle), fixed in the link frame
        .../free{p}                        free-port markers (configurator), clickable
    /robot/g{n}/ee{k}                      end-effector frames (toggle)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, overload

import numpy as np
from numpy.typing import ArrayLike

from modman import so3
from modman._attributes import Attribute
from modman.errors import ConfigurationError
from modman.kinematics import link_poses
from modman.meshes import link_color, model_meshes
from modman.model import Model
from modman.typing import Array
from modman.viz.configurator import Slot, slots

if TYPE_CHECKING:
    import viser

__all__ = ["RobotScene"]

FREE_PORT_COLOR = (40, 190, 90)


def _wxyz(T: Array) -> Array:
    return so3.to_quaternion(T[..., :3, :3])


class _GroupVisibility:
    """A bool property that shows or hides one group of scene handles: ``scene.show_ports = True``.

    ``flag`` names the instance attribute that holds the state, ``group`` the one that holds the
    handles (a list, or a dict of them); both belong to the class that declares the property.
    """

    def __init__(self, flag: str, group: str, doc: str) -> None:
        self._flag, self._group, self.__doc__ = flag, group, doc

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> _GroupVisibility: ...
    @overload
    def __get__(self, obj: object, owner: type | None = None) -> bool: ...
    def __get__(self, obj: object | None, owner: type | None = None) -> _GroupVisibility | bool:
        return self if obj is None else bool(getattr(obj, self._flag))

    def __set__(self, obj: object, value: bool) -> None:
        shown = bool(value)
        setattr(obj, self._flag, shown)
        group = getattr(obj, self._group)
        for handle in group.values() if isinstance(group, dict) else group:
            handle.visible = shown


class RobotScene:
    """Draws a :class:`~modman.model.Model` into a viser server's scene.

    Args:
        server: The viser server (its scene is shared by every browser).
        root: Scene-tree name of the robot.
    """

    def __init__(self, server: viser.ViserServer, *, root: str = "/robot") -> None:
        self._server = server
        self._root = root
        self._model: Model | None = None
        self._group: Any = None
        self._generation = 0
        self._links: list[Any] = []
        self._meshes: list[Any] = []
        self._ports: list[Any] = []
        self._free: dict[tuple[int, int], Any] = {}
        self._ee: list[Any] = []
        self._sent = np.zeros((0, 4, 4))  # the poses of links and end effectors last sent
        self._show_ports = False
        self._show_ee = True
        self._show_free = False
        self._on_port_click: Callable[[Slot], None] | None = None
        self._root_node = server.scene.add_frame(root, show_axes=False)

    # --- properties ------------------------------------------------------------------------

    model = Attribute[Model | None](lambda self: self._model, "The model drawn.")
    link_nodes = Attribute[tuple[Any, ...]](
        lambda self: tuple(self._links), "Scene handles of the link frames, in ``model.links`` order."
    )
    mesh_nodes = Attribute[tuple[Any, ...]](
        lambda self: tuple(self._meshes),
        "Scene handles of the link meshes (links without geometry have none).",
    )
    free_port_nodes = Attribute[dict[tuple[int, int], Any]](
        lambda self: dict(self._free), "Free-port marker handles by ``(instance, port)``."
    )

    @property
    def visible(self) -> bool:
        """The whole robot visible."""
        return bool(self._root_node.visible)

    @visible.setter
    def visible(self, value: bool) -> None:
        self._root_node.visible = bool(value)

    ee_nodes = Attribute[tuple[Any, ...]](
        lambda self: tuple(self._ee), "Scene handles of the end-effector frames."
    )
    port_nodes = Attribute[tuple[Any, ...]](
        lambda self: tuple(self._ports), "Scene handles of the port frames."
    )

    show_ports = _GroupVisibility("_show_ports", "_ports", "Port frames visible.")
    show_end_effectors = _GroupVisibility("_show_ee", "_ee", "End-effector frames visible.")
    show_free_ports = _GroupVisibility(
        "_show_free", "_free", "Clickable free-port markers visible (the configurator)."
    )

    def on_port_click(self, callback: Callable[[Slot], None]) -> Callable[[Slot], None]:
        """Call ``callback(slot)`` (on viser's thread pool) when a free-port marker is clicked."""
        self._on_port_click = callback
        return callback

    # --- drawing ---------------------------------------------------------------------------

    def set_model(self, model: Model, q: ArrayLike | None = None) -> None:
        """Replace the drawn robot by ``model`` at ``q`` (zero by default)."""
        scene = self._server.scene
        q_arr = model.zero() if q is None else model.check_q(q)
        T = link_poses(model, q_arr)
        meshes = model_meshes(model)
        asm = model.assembly
        free = {(s.instance, s.port) for s in slots(model.assembly, free_only=True)}
        self._generation += 1
        group_name = f"{self._root}/g{self._generation}"
        with self._server.atomic():
            if self._group is not None:
                self._group.remove()
            self._group = scene.add_frame(group_name, show_axes=False)
            self._links, self._meshes, self._ports, self._free, self._ee = [], [], [], {}, []
            for k, link in enumerate(model.links):
                name = f"{group_name}/links/{link.name}"
                self._links.append(
                    scene.add_frame(name, show_axes=False, position=T[k, :3, 3], wxyz=_wxyz(T[k]))
                )
                spec = asm.module(link.instance)
                mesh = meshes[k]
                if mesh is not None:
                    color = link_color(spec, link.module_link)
                    self._meshes.append(
                        scene.add_mesh_simple(f"{name}/mesh", mesh.vertices, mesh.faces, color=color)
                    )
                for p, port in enumerate(spec.ports):
                    if spec.port_link(p) != link.module_link:
                        continue
                    pos, wxyz = port.T[:3, 3], _wxyz(port.T)
                    self._ports.append(
                        scene.add_frame(
                            f"{name}/port{p}",
                            axes_length=0.05,
                            axes_radius=0.003,
                            position=pos,
                            wxyz=wxyz,
                            visible=self._show_ports,
                        )
                    )
                    if (link.instance, p) in free:
                        self._free[(link.instance, p)] = self._marker(
                            f"{name}/free{p}", Slot(link.instance, p), pos
                        )
            T_ee = T[model.ee_node] @ model.ee_X
            self._sent = np.concatenate([T, T_ee])
            for e, ee in enumerate(model.end_effectors):
                self._ee.append(
                    scene.add_frame(
                        f"{group_name}/{ee}",
                        axes_length=0.1,
                        axes_radius=0.005,
                        position=T_ee[e, :3, 3],
                        wxyz=_wxyz(T_ee[e]),
                        visible=self._show_ee,
                    )
                )
        self._model = model

    def _marker(self, name: str, slot: Slot, position: Array) -> Any:
        handle = self._server.scene.add_icosphere(
            name, radius=0.018, color=FREE_PORT_COLOR, position=position, visible=self._show_free
        )

        @handle.on_click
        def _(event: Any) -> None:
            if self._on_port_click is not None:
                self._on_port_click(slot)

        return handle

    def set_q(self, q: ArrayLike) -> Array:
        """Pose every link at ``q``; returns the end-effector poses ``(n_ee, 4, 4)``.

        Raises:
            ModmanError: No model yet, or ``q`` does not fit it.
        """
        model = self._model
        if model is None:
            raise ConfigurationError("the scene has no model yet")
        T = link_poses(model, model.check_q(q))
        T_ee = T[model.ee_node] @ model.ee_X
        poses = np.concatenate([T, T_ee])
        # viser compares every assigned value with np.allclose (~70 us each): send only the
        # nodes that moved, e.g. the links downstream of the one slider being dragged.
        moved = np.flatnonzero(np.any(poses != self._sent, axis=(1, 2)))
        if moved.size:
            quats = _wxyz(poses[moved])
            handles = self._links + self._ee
            with self._server.atomic():
                for k, quat in zip(moved, quats, strict=True):
                    handles[k].position = poses[k, :3, 3]
                    handles[k].wxyz = quat
            self._sent = poses
        return T_ee
