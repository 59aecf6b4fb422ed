"""Static joint torques and connector loads, against pinocchio on the exported URDF."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.catalog import builtin_catalog, load_catalog
from modman.errors import ConfigurationError
from modman.export import to_urdf
from modman.model import Model
from modman.statics import (
    CONNECTOR_BENDING_NM,
    CONNECTOR_TENSILE_FOS,
    CONNECTOR_TENSILE_N,
    check_loads,
    connector_loads,
    gravity_torques,
    torque_ratings,
)
from tests.conftest import DATA
from tests.strategies import assemblies
from tests.test_assembly import DUAL

TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")


def with_payload(urdf: str, model: Model, kg: float) -> str:
    """The URDF with a point mass on every end-effector frame link."""
    for ee in model.end_effectors:
        inertial = (
            f'<link name="{ee}"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{kg!r}"/>'
            '<inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial></link>'
        )
        urdf = urdf.replace(f'<link name="{ee}"/>', inertial)
    return urdf


def pin_model(urdf: str, model: Model) -> tuple[object, object, list[int]]:
    pm = pin.buildModelFromXML(urdf)
    order = [pm.joints[pm.getJointId(name)].idx_q for name in model.joint_names]
    return pm, pm.createData(), order


def pin_gravity(model: Model, q: np.ndarray, payload: float = 0.0) -> np.ndarray:
    urdf = to_urdf(model)
    pm, pd, order = pin_model(with_payload(urdf, model, payload) if payload else urdf, model)
    out = np.empty_like(q)
    for b in range(len(q)):
        qp = np.zeros(pm.nq)  # type: ignore[attr-defined]
        qp[order] = q[b]
        out[b] = pin.computeGeneralizedGravity(pm, pd, qp)[order]
        # RNEA at rest is the same thing
        rnea = pin.rnea(pm, pd, qp, np.zeros(pm.nv), np.zeros(pm.nv))[order]  # type: ignore[attr-defined]
        np.testing.assert_allclose(rnea, out[b], atol=1e-12)
    return out


GRIPPER_ARM = "00010-21114-00212-22214-00512-23112-00401"  # the jaws are links of the URDF


@pytest.mark.parametrize("codes", [PAPER_6DOF, PAPER_7DOF, DUAL, GRIPPER_ARM])
@pytest.mark.parametrize("payload", [0.0, 2.5])
def test_gravity_torques_match_pinocchio(codes: str, payload: float) -> None:
    model = build_model(codes)
    q = np.random.default_rng(1).uniform(model.lower, model.upper, (20, model.dof))
    ours = gravity_torques(model, q, payload_kg=payload)
    assert ours.shape == (20, model.dof)
    np.testing.assert_allclose(ours, pin_gravity(model, q, payload), atol=1e-9, rtol=0)
    # the payload adds m g times the lever arm: torques grow with it
    if payload:
        assert np.abs(ours - gravity_torques(model, q)).max() > 1.0


@given(data=st.data())
@settings(max_examples=20)
def test_gravity_torques_of_random_assemblies(data: st.DataObject) -> None:
    catalog = data.draw(st.sampled_from([TEST_CATALOG, builtin_catalog()]))
    model = build_model(data.draw(assemblies(catalog, max_modules=6)))
    q = np.random.default_rng(0).uniform(model.lower, model.upper, (4, model.dof))
    np.testing.assert_allclose(
        gravity_torques(model, q, payload_kg=1.0), pin_gravity(model, q, 1.0), atol=1e-9
    )


def test_batch_shapes_and_gravity_direction() -> None:
    model = build_model(PAPER_6DOF)
    q = np.random.default_rng(2).uniform(model.lower, model.upper, (3, 4, 6))
    tau = gravity_torques(model, q)
    assert tau.shape == (3, 4, 6)
    np.testing.assert_allclose(tau[1, 2], gravity_torques(model, q[1, 2]), atol=1e-12)
    # no gravity, no torque; reversed gravity, reversed torque
    assert not gravity_torques(model, q, gravity=(0.0, 0.0, 0.0)).any()
    np.testing.assert_allclose(gravity_torques(model, q, gravity=(0, 0, 9.81)), -tau, atol=1e-12)


def test_planar_arm_closed_form() -> None:
    # The 2R test arm (links 0.4 and 0.3 m) lies in the horizontal plane; the connection to the base
    # turns its frame upside down (eq. 8: y and z flipped), so joint angle q turns the arm by -q
    # about the world z. With gravity along -x, a payload m at the tip needs the holding torques
    # m g (y_tip - y_axis) about each world -z axis.
    model = build_model("91010-91111", catalog=TEST_CATALOG)
    q1, q2 = 0.3, -0.7
    g = (-9.81, 0.0, 0.0)
    payload_only = gravity_torques(model, [q1, q2], payload_kg=2.0, gravity=g) - gravity_torques(
        model, [q1, q2], gravity=g
    )
    s1, s12 = np.sin(q1), np.sin(q1 + q2)
    expected = [-2.0 * 9.81 * (0.4 * s1 + 0.3 * s12), -2.0 * 9.81 * 0.3 * s12]
    np.testing.assert_allclose(payload_only, expected, atol=1e-12)


def mount_forces(model: Model, q: np.ndarray, payload: float) -> np.ndarray:
    """pinocchio's force through each module connection (``(C, 6)``: f, tau in the port frame).

    The URDF's fixed mount joints become revolute joints held at zero, so pinocchio's RNEA
    reports the force each transmits (``data.f``); it is moved from the child's module frame to
    its port frame.
    """
    urdf = with_payload(to_urdf(model), model, payload) if payload else to_urdf(model)
    urdf = re.sub(
        r'<joint name="(m\d+_mount)" type="fixed">(.*?)</joint>',
        lambda m: (
            f'<joint name="{m.group(1)}" type="revolute">{m.group(2)}<axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        ),
        urdf,
        flags=re.S,
    )
    pm = pin.buildModelFromXML(urdf)
    pd = pm.createData()
    qp = np.zeros(pm.nq)
    for k, name in enumerate(model.joint_names):
        qp[pm.joints[pm.getJointId(name)].idx_q] = q[k]
    pin.rnea(pm, pd, qp, np.zeros(pm.nv), np.zeros(pm.nv))
    out = []
    for parent, child in connector_loads(model, q).connections:
        assert parent >= 0
        inst = model.assembly.instances[child]
        assert inst.port is not None
        f = pd.f[pm.getJointId(f"m{child}_mount")]
        port = pin.SE3(model.assembly.module(child).ports[inst.port].T)
        f_port = port.actInv(f)
        out.append(np.concatenate([f_port.linear, f_port.angular]))
    return np.array(out)


@pytest.mark.parametrize("codes", [PAPER_7DOF, DUAL])
def test_connector_loads_match_pinocchio(codes: str) -> None:
    model = build_model(codes)
    rng = np.random.default_rng(3)
    for q in rng.uniform(model.lower, model.upper, (5, model.dof)):
        loads = connector_loads(model, q, payload_kg=1.5)
        ref = mount_forces(model, q, 1.5)
        assert loads.force.shape == (len(model.assembly.instances) - 1, 3)
        np.testing.assert_allclose(loads.force, ref[:, :3], atol=1e-9)
        np.testing.assert_allclose(loads.moment, ref[:, 3:], atol=1e-9)


def test_connector_load_closed_form_upright_and_hanging() -> None:
    model = build_model(PAPER_6DOF)
    mass = sum(model.assembly.module(i).mass or 0.0 for i in range(1, len(model.assembly.instances)))
    up = connector_loads(model, model.zero(), payload_kg=2.0)
    # the base connection carries the whole arm and payload: compression, no moment when upright
    assert up.axial[0] == pytest.approx(-(mass + 2.0) * 9.81)
    assert up.tension[0] == 0.0 and up.bending[0] == pytest.approx(0.0, abs=1e-9)
    # upside down (the base mounted on a ceiling), the same connection is in tension
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    hang = connector_loads(build_model(PAPER_6DOF, T_world_base=flip), model.zero(), payload_kg=2.0)
    assert hang.tension[0] == pytest.approx((mass + 2.0) * 9.81)


def test_check_loads_against_ratings() -> None:
    model = build_model(PAPER_7DOF)
    rated, peak = torque_ratings(model)
    np.testing.assert_array_equal(rated, [93.9, 93.9, 93.9, 41.5, 41.5, 22.3, 22.3])
    np.testing.assert_array_equal(peak, [157.0, 157.0, 157.0, 82.0, 82.0, 54.0, 54.0])
    stretched = np.zeros(7)
    stretched[1] = np.pi / 2  # shoulder pitched: the arm horizontal
    upright = check_loads(model, [model.zero(), stretched])
    assert upright.within_rated.tolist() == [True, False]
    assert upright.within_peak.tolist() == [True, True]
    assert upright.connectors_within.all()
    ratios = upright.connector_ratios()
    np.testing.assert_allclose(ratios["force"], upright.loads.force_magnitude / CONNECTOR_TENSILE_N)
    np.testing.assert_allclose(ratios["bending"], upright.loads.bending / CONNECTOR_BENDING_NM)
    fos = upright.connector_safety_factor()
    assert np.all(fos >= 4.97 - 1e-9)
    # a heavy payload on the stretched arm: beyond the shoulder's peak torque
    heavy = check_loads(model, stretched, payload_kg=10.0)
    assert not heavy.within_peak[0]
    # the connection to the base, with 50 kg hanging 1 m out, bends past the FEM's 160 Nm
    far = check_loads(model, stretched, payload_kg=50.0)
    assert not far.connectors_within[0]
    assert far.connector_safety_factor()[0, 0] < CONNECTOR_TENSILE_FOS


def test_errors() -> None:
    model = build_model(PAPER_6DOF)
    with pytest.raises(ConfigurationError, match="payload_kg"):
        gravity_torques(model, model.zero(), payload_kg=-1.0)
    with pytest.raises(ConfigurationError, match="payload_kg must be one mass or one per end effector"):
        gravity_torques(model, model.zero(), payload_kg=[1.0, 2.0])
    with pytest.raises(ConfigurationError, match="gravity"):
        gravity_torques(model, model.zero(), gravity=(0.0, 9.81))
    with pytest.raises(ConfigurationError, match="expected 6 joint values"):
        connector_loads(model, np.zeros(5))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gravity": "abc"}, "gravity must be a vector of 3 finite numbers"),
        ({"gravity": [0, 0, "x"]}, "gravity must be a vector of 3 finite numbers"),
        ({"gravity": {}}, "gravity must be a vector of 3 finite numbers"),
        ({"gravity": [0, 0, -9.81j]}, "gravity must be a vector of 3 finite numbers"),
        ({"gravity": [True, False, True]}, "gravity must be a vector of 3 finite numbers"),
        ({"payload_kg": {}}, "payload_kg must be one mass or one per end effector"),
        ({"payload_kg": {"a": 1}}, "payload_kg must be one mass or one per end effector"),
        ({"payload_kg": 1 + 1j}, "payload_kg must be one mass or one per end effector"),
        ({"payload_kg": True}, "payload_kg must be one mass or one per end effector"),
        ({"payload_kg": False}, "payload_kg must be one mass or one per end effector"),
        ({"payload_kg": np.array([True])}, "payload_kg must be one mass or one per end effector"),
        ({"payload_kg": "1"}, "payload_kg must be one mass or one per end effector"),
        ({"payload_kg": 10**400}, "payload_kg must be one mass or one per end effector"),
        ({"payload_kg": 1.0, "payload_com": {}}, "payload_com must be an offset of shape"),
        ({"payload_kg": 1.0, "payload_com": [0, 0, 1j]}, "payload_com must be an offset of shape"),
    ],
)
def test_non_real_arguments_are_configuration_errors(kwargs: dict[str, object], message: str) -> None:
    model = build_model(PAPER_6DOF)
    for fn in (gravity_torques, connector_loads, check_loads):
        with pytest.raises(ConfigurationError, match=message) as info:
            fn(model, model.zero(), **kwargs)  # type: ignore[operator]
        assert "\n" not in str(info.value)


def test_numeric_payloads_of_every_real_type_are_accepted() -> None:
    model = build_model(PAPER_6DOF)
    q = np.array([0.0, 0.5, -0.3, 0.2, 0.1, 0.0])
    ref = gravity_torques(model, q, payload_kg=1.0)
    for m in (1, np.float32(1.0), np.int64(1), [1.0], np.array(1.0)):
        np.testing.assert_allclose(gravity_torques(model, q, payload_kg=m), ref)
    assert not np.allclose(ref, gravity_torques(model, q))


def test_loads_beyond_the_documented_bounds_are_refused_not_overflowed() -> None:
    from modman.statics import MAX_GRAVITY, MAX_PAYLOAD_KG

    model = build_model(PAPER_6DOF)
    with pytest.raises(ConfigurationError, match=r"payload_kg must be in \[0, 1000\] kg"):
        check_loads(model, model.zero(), payload_kg=1e308)
    with pytest.raises(ConfigurationError, match="gravity must be at most 100 m/s"):
        gravity_torques(model, model.zero(), gravity=[0.0, 0.0, -1e300])
    with pytest.raises(ConfigurationError, match="payload_com must be finite and within 10 m"):
        gravity_torques(model, model.zero(), payload_kg=1.0, payload_com=[0.0, 0.0, 1e300])
    at_bounds = check_loads(model, model.zero(), payload_kg=MAX_PAYLOAD_KG, gravity=[0, 0, -MAX_GRAVITY])
    assert np.isfinite(at_bounds.tau).all() and np.isfinite(at_bounds.loads.moment).all()
