"""Obstacles in the viewer: the scene, the planned tool path, and a tool gizmo that plans there.

:class:`ObstacleView` draws a :class:`~modman.scene.Scene` into a standalone
:class:`~modman.viz.Viewer` and adds a transform gizmo at the tool (end effector 0):

- **dragging** the gizmo solves IK live (:func:`modman.ik.solve`, seeded with the pose shown) and
  draws the robot there, red-tinted in the status line when that pose collides or is out of reach;
- **releasing** it plans a collision-free motion from where the robot was before the drag to the
  released pose (:func:`modman.planning.path.plan_motion`, a pose goal), draws the tool's path as
  a line and plays the trajectory at its own rate (on a thread of its own: the redraw continues).

Everything goes through the viewer's public API (``server``, ``model``, ``q``, ``set_q``)::

    with Viewer(PAPER_6DOF) as viewer:
        view = ObstacleView(viewer, read_scene("examples/cell.scene.yaml"))
        motion = view.plan_to(T_goal)          # what a release does, from code
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from modman import so3
from modman.errors import ModmanError
from modman.kinematics import forward_kinematics
from modman.scene import Box, Capsule, Mesh, Scene, Sphere
from modman.typing import Array

__all__ = ["OBSTACLE_COLOR", "PATH_COLOR", "ObstacleView"]

OBSTACLE_COLOR = (150, 120, 90)
"""The obstacles' colour (OUR CHOICE, as :data:`modman.sim.scene.OBSTACLE_RGBA`)."""
PATH_COLOR = (30, 160, 60)
"""The planned tool path's colour (OUR CHOICE)."""


class ObstacleView:
    """The scene, the planned path and the tool gizmo in a standalone viewer.

    Args:
        viewer: A standalone :class:`~modman.viz.Viewer`.
        scene: The obstacles.
        root: Scene-tree name of the drawings.
        padding: Clearance the plans keep (m, see :class:`~modman.planning.scene_collision.SceneCollision`).
        options: :class:`~modman.planning.path.PathOptions` of the plans (the defaults when None).
    """

    def __init__(
        self,
        viewer: Any,
        scene: Scene,
        *,
        root: str = "/obstacles",
        padding: float = 0.005,
        options: Any = None,
    ) -> None:
        from modman.planning.scene_collision import SceneCollision

        if not isinstance(scene, Scene):
            raise ModmanError(f"scene must be a modman.scene.Scene, got {type(scene).__name__}")
        self._viewer = viewer
        self.scene = scene
        self._root = root
        self._padding = padding
        self._options = options
        self._checker: SceneCollision | None = None
        self._lock = threading.Lock()
        self._gizmo_lock = threading.Lock()
        self._play_id = 0
        self._q_before: Array | None = None
        self._path_node: Any = None
        self.last_motion: Any = None
        server = viewer.server
        self._draw_scene(server)
        with server.gui.add_folder("Obstacles"):
            self.status = server.gui.add_markdown(
                f"{len(scene)} obstacles: {', '.join(scene.names) or 'none'}"
            )
        T = self._tool_pose()
        self.gizmo = server.scene.add_transform_controls(
            f"{root}/tool", scale=0.2, position=tuple(T[:3, 3]), wxyz=tuple(so3.to_quaternion(T[:3, :3]))
        )
        self.gizmo.on_update(self._gizmo_event)

    # --- drawing -----------------------------------------------------------------------------

    def _draw_scene(self, server: Any) -> None:
        import trimesh

        scene = server.scene
        for ob in self.scene.obstacles:
            name = f"{self._root}/scene/{ob.name}"
            if isinstance(ob, Box):
                scene.add_box(
                    name,
                    color=OBSTACLE_COLOR,
                    dimensions=tuple(2 * ob.half_extents),
                    position=tuple(ob.center),
                )
            elif isinstance(ob, Sphere):
                scene.add_icosphere(name, radius=ob.radius, color=OBSTACLE_COLOR, position=tuple(ob.center))
            elif isinstance(ob, Capsule):
                axis = ob.end - ob.start
                length = float(np.linalg.norm(axis))
                mesh = trimesh.creation.capsule(height=length, radius=ob.radius)  # along z, centred
                if length > 0:
                    R = so3.complete_z(axis / length)
                    mesh.apply_transform(
                        np.block([[R, ((ob.start + ob.end) / 2)[:, None]], [np.zeros((1, 3)), 1]])
                    )
                else:
                    mesh.apply_translation(ob.start)
                scene.add_mesh_simple(
                    name, np.asarray(mesh.vertices), np.asarray(mesh.faces), color=OBSTACLE_COLOR
                )
            elif isinstance(ob, Mesh):
                scene.add_mesh_simple(name, ob.vertices, ob.faces, color=OBSTACLE_COLOR)

    def show_path(self, q: Array) -> None:
        """Draw the tool's path through the configurations ``q (T, n)`` as a line."""
        model = self._viewer.model
        p = forward_kinematics(model, q)[:, 0, :3, 3]
        segments = np.stack([p[:-1], p[1:]], axis=1)
        if self._path_node is not None:
            self._path_node.remove()
        self._path_node = self._viewer.server.scene.add_line_segments(
            f"{self._root}/path", segments, PATH_COLOR, thickness=0.006
        )

    # --- the gizmo ---------------------------------------------------------------------------

    def _tool_pose(self) -> Array:
        model = self._viewer.model
        return forward_kinematics(model, self._viewer.q)[0] if model is not None else np.eye(4)

    def _gizmo_pose(self) -> Array:
        T = np.eye(4)
        T[:3, :3] = so3.from_quaternion(np.asarray(self.gizmo.wxyz, dtype=np.float64))
        T[:3, 3] = np.asarray(self.gizmo.position, dtype=np.float64)
        return T

    def checker(self) -> Any:
        """The :class:`~modman.planning.scene_collision.SceneCollision` of the robot shown (rebuilt
        when the configurator changes the robot)."""
        from modman.planning.scene_collision import SceneCollision

        model = self._viewer.model
        if self._checker is None or self._checker.model is not model:
            self._checker = SceneCollision.for_model(model, self.scene, padding=self._padding)
        return self._checker

    def _gizmo_event(self, event: Any) -> None:
        """viser's one callback per drag phase: ``start``, every ``update``, ``end``."""
        phase = getattr(event, "phase", "update")
        with self._gizmo_lock:  # viser may run the callbacks on a thread pool, out of order
            if phase == "start":
                self._drag_start()
            elif phase == "end":
                self._released()
            else:
                self._dragged()

    def _drag_start(self) -> None:
        self._play_id += 1  # stops a trajectory being played
        self._q_before = np.array(self._viewer.q, dtype=np.float64)

    def _dragged(self) -> None:
        """Live IK toward the gizmo's pose, seeded with the configuration shown."""
        from modman.ik import SolverOptions, solve

        model = self._viewer.model
        if model is None or self._q_before is None:
            return
        res = solve(
            model, self._gizmo_pose(), q0=self._viewer.q, options=SolverOptions(restarts=0, max_iterations=60)
        )
        self._viewer.set_q(res.q)
        if not res.success:
            self.status.content = f"out of reach ({res.position_error * 1e3:.1f} mm)"
        else:
            hit = int(self.checker().first_collision(res.q))
            self.status.content = (
                "free" if hit < 0 else f"**in collision**: {self.checker().describe(hit, res.q)}"
            )

    def _released(self) -> None:
        start = self._q_before if self._q_before is not None else np.array(self._viewer.q)
        self._q_before = None
        goal = self._gizmo_pose()
        self._viewer.set_q(start)
        threading.Thread(
            target=self._plan_and_play, args=(start, goal), daemon=True, name="modman-viz-plan"
        ).start()

    def _plan_and_play(self, start: Array, goal: Array) -> None:
        self.status.content = "planning ..."
        try:
            motion = self.plan_to(goal, start=start)
        except ModmanError as exc:
            self.status.content = f"no motion: {exc}"
            return
        self.status.content = (
            f"{motion.plan.planner}: {motion.plan.planning_time_s * 1e3:.0f} ms, "
            f"{motion.timed.duration:.2f} s, clearance {motion.min_clearance_m * 1e3:.0f} mm"
        )
        self.play(motion)

    # --- plans -------------------------------------------------------------------------------

    def plan_to(self, goal: Array, *, start: Array | None = None) -> Any:
        """Plan a collision-free motion of the tool (end effector 0) to the pose ``goal (4, 4)``
        from ``start`` (default: the configuration shown), and draw its tool path.

        Raises:
            ModmanError: As :func:`modman.planning.path.plan_motion` (start or goal in collision,
                the pose out of reach, no path in time).
        """
        from modman.planning.path import PoseGoal, plan_motion

        q0 = np.array(self._viewer.q if start is None else start, dtype=np.float64)
        with self._lock:
            motion = plan_motion(
                self.checker(),
                q0,
                PoseGoal(np.asarray(goal, dtype=np.float64)),
                rate_hz=50.0,
                options=self._options,
            )
        self.last_motion = motion
        self.show_path(motion.q)
        return motion

    def play(self, motion: Any, *, speed: float = 1.0) -> None:
        """Show ``motion``'s samples at their own rate times ``speed`` (until the next drag), then
        leave the robot and the gizmo at its end."""
        self._play_id += 1
        me = self._play_id
        dt = 1.0 / (motion.rate_hz * float(speed))
        t0 = time.monotonic()
        for k, q in enumerate(motion.q):
            if self._play_id != me:
                return
            self._viewer.set_q(q)
            time.sleep(max(0.0, t0 + (k + 1) * dt - time.monotonic()))
        T = self._tool_pose()
        self.gizmo.position = tuple(T[:3, 3])
        self.gizmo.wxyz = tuple(so3.to_quaternion(T[:3, :3]))
