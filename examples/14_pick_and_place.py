"""The paper's pick-and-place: the gripper, the wrist RGB-D camera and picking what it sees.

The paper's 6-DOF arm with the gripper (module 004) in place of the dummy end effector looks at a
table with its wrist camera (rendered offscreen by MuJoCo), finds the objects from the images
alone, grasps one under force control and puts it in a tray. The same from the shell:
``modman pick-and-place --trials 3 --json`` (``--view`` watches it in the browser).
"""

from __future__ import annotations

import modman
from modman.pickplace import DEFAULT_SCENE, Workcell, run_trial
from modman.pickplace.task import DEFAULT_CODES

model = modman.build_model(DEFAULT_CODES)
print(
    f"arm {DEFAULT_CODES}: {model.dof} model joints; gripper jaws {model.grippers[0].spec.jaws[0].name}, ..."
)

result = run_trial(model, workcell=Workcell.of(DEFAULT_SCENE), seed=0)
scan = result.scan
if scan is not None:  # what perception measured, in the world frame (from the images and FK only)
    for det in scan.detections:
        size = ", ".join(f"{1e3 * s:.1f}" for s in det.size)
        print(f"detected a {det.kind} at {det.center_world.round(4).tolist()} m, size {size} mm")
print(
    f"success: {result.success}; detection error {result.detection_error_mm:.2f} mm, "
    f"grip {result.grip_force_n:.1f} N, place error {result.place_error_mm:.2f} mm, "
    f"slip {result.slip_mm:.2f} mm; {result.sim_time_s:.1f} s simulated in {result.wall_time_s:.1f} s"
)
