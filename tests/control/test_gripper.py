"""The gripper controller on a closed-form plant: a drive that follows its setpoint, jaws on a
series spring, an object of known half width and stiffness (rigid: infinite)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman.catalog import GripperSpec, builtin_catalog
from modman.control.gripper import GripperController, GripperOptions, GripperReading
from modman.errors import ConfigurationError

SPEC = builtin_catalog()["004"].gripper
assert SPEC is not None
K = SPEC.stiffness
DT = 1e-3


def jaw_position(p: float, half: float | None, k_obj: float) -> float:
    """Static jaw travel for drive position ``p``: free (q = p) until the object's face at
    ``half``, then the spring (k) and the object (k_obj, per jaw) share the squeeze:
    ``k (q - p) = k_obj (half - q)``."""
    if half is None or p >= half:
        return max(p, SPEC.driven.limits.lower)
    if math.isinf(k_obj):
        return half
    return (K * p + k_obj * half) / (K + k_obj)


def simulate(ctrl: GripperController, half: float | None, k_obj: float, seconds: float) -> list[float]:
    """Run the loop; the drive follows its setpoint exactly one period late. Returns the forces."""
    p, forces = SPEC.driven.limits.upper, []
    for _ in range(round(seconds / DT)):
        q = jaw_position(p, half, k_obj)
        p = ctrl.update(GripperReading(drive_m=p, deflection_m=q - p), DT)
        forces.append(K * (q - p) if q > p else 0.0)
    return forces


def test_closes_on_a_rigid_object_and_holds_the_force() -> None:
    ctrl = GripperController(SPEC)
    ctrl.close(force_n=12.0)
    forces = simulate(ctrl, half=0.02, k_obj=math.inf, seconds=1.5)
    s = ctrl.state()
    assert s.phase == "holding" and s.settled and s.contact and not s.no_object
    assert s.force_n == pytest.approx(12.0, abs=1e-6)
    assert s.width_m == pytest.approx(0.04, abs=1e-12)
    # closed form: the drive stops F / k past the face
    assert s.drive_setpoint_m == pytest.approx(0.02 - 12.0 / K, abs=1e-9)
    # overshoot at most one period of the force rate k v (0.2 N)
    assert max(forces) <= 12.0 + K * SPEC.speed * DT + 1e-9


def test_compliant_object_is_not_squeezed_past_the_target() -> None:
    ctrl = GripperController(SPEC)
    ctrl.close(force_n=4.0)
    forces = simulate(ctrl, half=0.025, k_obj=800.0, seconds=2.0)
    s = ctrl.state()
    assert s.phase == "holding" and s.settled
    assert s.force_n == pytest.approx(4.0, abs=1e-3)
    assert max(forces) <= 4.0 + 0.2  # the closing slows as the object yields: no overshoot
    assert s.width_m == pytest.approx(2 * (0.025 - 4.0 / 800.0), abs=1e-5)  # squeezed by F / k_obj


def test_no_object_when_the_jaws_close_fully() -> None:
    ctrl = GripperController(SPEC)
    ctrl.close(force_n=10.0)
    simulate(ctrl, half=None, k_obj=math.inf, seconds=1.5)  # 0.8 s to close 40 mm at 50 mm/s
    s = ctrl.state()
    assert s.no_object and s.phase == "no_object" and not s.contact
    assert s.width_m <= ctrl.options.closed_tolerance
    assert s.drive_setpoint_m == SPEC.driven.limits.lower  # the spring is left unloaded
    assert s.target_force_n == 0.0


def test_open_to_a_width() -> None:
    ctrl = GripperController(SPEC)
    ctrl.close(force_n=10.0)
    simulate(ctrl, half=0.01, k_obj=math.inf, seconds=1.0)
    ctrl.open(width_m=0.06)
    simulate(ctrl, half=0.01, k_obj=math.inf, seconds=1.0)
    s = ctrl.state()
    assert s.phase == "open" and s.width_m == pytest.approx(0.06, abs=1e-9) and s.force_n == 0.0


@given(half=st.floats(0.003, 0.039), force=st.floats(1.5, 40.0))
@settings(max_examples=25, deadline=None)
def test_any_object_any_force(half: float, force: float) -> None:
    ctrl = GripperController(SPEC)
    ctrl.close(force_n=force)
    simulate(ctrl, half=half, k_obj=math.inf, seconds=1.2)
    s = ctrl.state()
    assert s.phase == "holding"
    assert s.force_n == pytest.approx(force, abs=1e-3)
    assert s.width_m == pytest.approx(2 * half, abs=1e-12)


def test_bad_commands_and_options() -> None:
    ctrl = GripperController(SPEC)
    with pytest.raises(ConfigurationError, match=r"grip force \(N\) must be .* got 0"):
        ctrl.close(force_n=0.0)
    with pytest.raises(ConfigurationError, match=r"grip force"):
        ctrl.close(force_n=41.0)  # above the rated 40 N
    with pytest.raises(ConfigurationError, match=r"gripper width \(m\)"):
        ctrl.open(width_m=0.2)
    with pytest.raises(ConfigurationError, match=r"dt must be a positive"):
        ctrl.update(GripperReading(0.04, 0.0), 0.0)
    with pytest.raises(ConfigurationError, match=r"spec must be a GripperSpec"):
        GripperController("004")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match=r"contact_force"):
        GripperOptions(contact_force=-1.0)
    assert isinstance(SPEC, GripperSpec)
