"""The master: hot plug remodels, lost slaves and unexpected detaches stop motion, bad codes rejected."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.bus import BusError, Master, SimulatedBus
from modman.catalog import load_catalog
from modman.control import JointController
from modman.errors import ConfigurationError
from modman.model import Model
from modman.planning import plan_joint_move
from modman.stream import Snapshot
from tests.bus.test_topology import same_model
from tests.conftest import DATA

pytest.importorskip("mujoco")
Q_GOAL = np.array([0.6, 0.8, -0.5, 1.0, 0.4, 0.5])


class Recorder:
    """Wraps a bus to record the PWM written and the true joint speeds each cycle."""

    def __init__(self, bus: SimulatedBus, *, at: float | None = None, action: object = None) -> None:
        self.bus, self.at, self.action = bus, at, action
        self.pwm: list[np.ndarray] = []
        self.qd: list[np.ndarray] = []
        write, wait = bus.write, bus.wait

        def spy_write(pwm: np.ndarray, enable: np.ndarray) -> None:
            self.pwm.append(np.array(pwm))
            write(pwm, enable)

        def spy_wait() -> None:
            wait()
            self.qd.append(bus.hardware.qd_true.copy())
            if self.at is not None and abs(bus.time() - self.at) < 1e-9:
                self.action()  # type: ignore[operator]

        bus.write, bus.wait = spy_write, spy_wait  # type: ignore[method-assign]


def test_master_models_the_bus_and_streams_snapshots() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0)
    master = Master(bus)
    same_model(master.model, build_model(PAPER_6DOF))
    snap = master.snapshot()
    assert isinstance(snap, Snapshot) and snap.topology == 0 and snap.codes == PAPER_6DOF
    version, codes, t, q, q_ref = snap  # a named tuple: it unpacks as the 5-tuple it was
    assert (version, codes, t) == (0, PAPER_6DOF, 0.0) and q.shape == (6,) and q_ref is None
    motion = master.move_to(Q_GOAL)
    assert motion.completed and motion.final_error < 2e-3
    version, codes, t, q, q_ref = master.snapshot()
    assert version == 0 and t == pytest.approx(motion.t_end - 1e-3)
    np.testing.assert_allclose(q, bus.hardware.q_true, atol=1e-4)  # encoder readings of the truth
    np.testing.assert_array_equal(q_ref, Q_GOAL)  # the reference reached the goal exactly
    assert [e.kind for e in master.events] == ["scan"]


def test_hot_plug_rebuilds_the_same_model_as_the_new_codes() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=1)
    master = Master(bus)
    master.move_to(Q_GOAL)
    angles = bus.joint_angles()
    versions = [master.topology_version]
    gone = bus.detach("S2")  # link A and everything below it
    assert gone == ("S2", "S3", "S4", "S5", "S6")
    master.hold(0.05)
    assert master.codes == "00010-21114" and master.fault is None
    versions.append(master.topology_version)
    joint = bus.plug("111", parent="S1", parent_port=1)
    master.hold(0.05)
    versions.append(master.topology_version)
    bus.attach("S2", parent=joint, parent_port=1, offset=90)
    master.hold(0.3)
    versions.append(master.topology_version)
    assert versions == [0, 1, 2, 3]
    assert master.fault is None
    same_model(master.model, build_model(PAPER_7DOF))
    same_model(master.model, bus.model)
    assert [e.kind for e in master.events] == ["scan", "detached", "attached", "attached"]
    assert master.snapshot()[:2] == (3, PAPER_7DOF)
    # the modules that stayed, and the ones plugged back, kept their joint angles
    after = bus.joint_angles()
    for key, value in angles.items():
        assert after[key] == pytest.approx(value, abs=3e-3), key
    assert abs(after[(joint, 0)]) < 3e-3  # the new module starts at zero
    # and the 7-DOF arm moves
    assert master.move_to(np.array([0.2, 0.5, 0.3, 0.0, 0.9, 0.1, 0.4])).completed


def test_a_lost_slave_stops_motion_without_command_spikes() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=2)
    master = Master(bus)
    rec = Recorder(bus, at=0.25, action=lambda: bus.fail("S4"))  # the medium joint module
    traj = plan_joint_move(np.zeros(6), Q_GOAL, model=master.model)
    motion = master.follow(traj)
    assert not motion.completed and "S4" in (motion.reason or "")
    assert motion.t_end < 0.25 + 5e-3  # detected within lost_after = 3 cycles
    assert master.fault is not None and [e.kind for e in master.events][-2:] == ["lost", "aborted"]
    master.hold(1.5)
    pwm, qd = np.array(rec.pwm), np.array(rec.qd)
    driven = slice(0, 4)  # the joints of S1 and S3, still answering
    jumps = np.abs(np.diff(pwm[:, driven], axis=0))
    assert jumps[240:].max() < 0.05  # a ramped stop: no step in the commands after the fault
    assert jumps[240:].max() < 3 * jumps[:240].max() + 0.02
    assert np.abs(qd[-200:]).max() < 2e-3  # everything at rest, held
    assert bus.hardware.physics.brakes[4:].all() and not bus.hardware.physics.brakes[:4].any()
    with pytest.raises(BusError, match="call reset"):
        master.move_to(np.zeros(6))
    bus.recover("S4")
    master.reset()
    assert master.fault is None
    motion = master.move_to(np.zeros(6))
    assert motion.completed and motion.final_error < 5e-3


def test_an_unexpected_detach_during_motion_stops_and_holds() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=3)
    master = Master(bus)
    rec = Recorder(bus, at=0.2, action=lambda: bus.detach("S4"))
    motion = master.follow(plan_joint_move(np.zeros(6), Q_GOAL, model=master.model))
    assert not motion.completed and "topology changed during a motion" in (motion.reason or "")
    assert master.codes == "00010-21114-00212-22214" and master.model.dof == 4
    kinds = [e.kind for e in master.events]
    assert kinds == ["scan", "detached", "aborted"]
    master.hold(1.5)
    assert np.abs(np.array(rec.qd[-200:])).max() < 2e-3


def test_bad_codes_are_rejected_and_the_arm_is_braked() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=4)
    master = Master(bus)
    master.move_to(Q_GOAL)
    held = bus.hardware.q_true.copy()
    bus.corrupt("S3", "99914")  # a slave that reports an unknown module
    bus.detach("S6")  # any topology change makes the master rescan
    master.hold(0.5)
    assert (
        master.fault is not None and "slave S3" in master.fault and "unknown module ID '999'" in master.fault
    )
    assert [e.kind for e in master.events][-1] == "rejected"
    assert master.snapshot()[1] == PAPER_6DOF  # the last good model is kept for the viewer
    assert bus.hardware.physics.brakes.all()  # every slave disabled: the brakes hold the arm
    assert np.abs(bus.hardware.q_true - held).max() < 5e-3
    with pytest.raises(BusError, match="unknown module"):
        master.reset()
    bus.corrupt("S3", None)
    master.reset()
    assert master.fault is None and master.codes == "00010-21114-00212-22214-00512-23112"


def test_a_bad_first_scan_is_an_error_not_a_crash() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF)
    bus.corrupt("S2", "0021x")
    with pytest.raises(BusError, match=r"slave S2 \(position 2\) reported a bad code '0021x'"):
        Master(bus)
    other = load_catalog(DATA / "test_catalog.yaml")  # a master that does not know the modules
    with pytest.raises(BusError, match="unknown module ID '000'"):
        Master(SimulatedBus.from_codes(PAPER_6DOF), catalog=other)


def test_snapshot_from_another_thread() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=5)
    master = Master(bus)
    seen: list[tuple[int, str, float, np.ndarray, np.ndarray | None]] = []
    stop = threading.Event()

    def reader() -> None:
        while not stop.is_set():
            seen.append(master.snapshot())
            time.sleep(1e-3)  # a 1 kHz reader, like the stream's publisher but faster

    thread = threading.Thread(target=reader)
    thread.start()
    master.move_to(Q_GOAL, settle=0.05)
    stop.set()
    thread.join()
    assert seen and all(len(s) == 5 and s[3].shape == (6,) for s in seen)
    # q_ref: None until the master's first cycle, then the controller's reference every cycle
    refs = [s[4] is not None for s in seen]
    assert refs[-1] and all(refs[refs.index(True) :])
    assert all(s[4].shape == (6,) for s in seen if s[4] is not None)
    times = [s[2] for s in seen]
    assert times == sorted(times)  # a consistent, monotonic stream


def test_a_non_string_code_is_rejected_not_a_crash() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=6)
    master = Master(bus)
    bus.slave("S3").forced_code = 12345  # type: ignore[assignment]  # a driver passing anything on
    bus.detach("S6")
    master.hold(0.05)
    assert master.fault is not None and master.fault.startswith("topology rejected: slave S3")
    assert "bad code 12345" in master.fault and [e.kind for e in master.events][-1] == "rejected"
    assert bus.hardware.physics.brakes.all()
    bus.corrupt("S3", None)
    master.hold(0.05)  # the change was handled once: no error in every later cycle
    master.reset()
    assert master.fault is None and master.codes == "00010-21114-00212-22214-00512-23112"
    bus.slave("S2").forced_code = 12345  # type: ignore[assignment]
    with pytest.raises(BusError, match=r"slave S2 \(position 2\) reported a bad code 12345"):
        Master(bus)


def _picky(fail_with: Exception) -> Callable[[Model, float], JointController]:
    """A controller factory that cannot control 4 joints."""

    def factory(model: Model, dt: float) -> JointController:
        if model.dof == 4:
            raise fail_with
        return JointController.for_model(model, dt=dt)

    return factory


def test_any_modman_error_of_a_rescan_rejects_the_topology() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=7)
    master = Master(bus, controller=_picky(ConfigurationError("no gains for 4 joints")))
    bus.detach("S4")
    master.hold(0.05)
    assert master.fault == "topology rejected: no gains for 4 joints"
    assert master.codes == PAPER_6DOF and master.snapshot()[4] is None  # the last good model, braked
    assert bus.hardware.physics.brakes.all()
    with pytest.raises(BusError, match="rejected: no gains for 4 joints"):
        master.reset()
    master.hold(0.05)
    assert master.fault == "topology rejected: no gains for 4 joints"
    bus.attach("S4", parent="S3", parent_port=1, offset=90)
    master.hold(0.05)  # a topology it can model: modelled, still faulted until reset
    assert master.codes == PAPER_6DOF and master.snapshot()[4] is not None
    master.reset()
    assert master.fault is None and master.move_to(np.zeros(6), settle=0.05).completed


def test_a_bug_in_a_rescan_propagates_and_leaves_the_master_braked() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=8)
    master = Master(bus, controller=_picky(RuntimeError("factory bug")))
    bus.detach("S4")
    with pytest.raises(RuntimeError, match="factory bug"):
        master.hold(0.05)
    assert master.fault == "topology rejected: internal error: RuntimeError: factory bug"
    master.hold(0.05)  # consistent: the change is not seen again, every slave brakes
    assert bus.hardware.physics.brakes.all() and master.codes == PAPER_6DOF


def test_reset_reads_the_joints_of_the_new_model() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=9, q0=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    master = Master(bus)
    bus.fail("S4")
    master.hold(0.01)
    master.reset()  # S4..S6 silent: a 4-DOF model
    assert master.model.dof == 4 and master.q.shape == (4,)
    np.testing.assert_allclose(master.q, [0.1, 0.2, 0.3, 0.4], atol=2e-3)
    version, codes, _, q, q_ref = master.snapshot()
    assert codes == "00010-21114-00212-22214" and q.shape == (4,) and q_ref is None
    assert master.move_to([0.1, 0.2, 0.3, 0.1], settle=0.05).completed
    bus.recover("S4")  # S4..S6 answer again: a topology change the master models
    master.hold(0.05)
    assert master.fault is None and master.codes == PAPER_6DOF and master.topology_version == version + 1
    assert master.events[-1].kind == "attached" and "S4" in master.events[-1].message
    assert master.move_to(np.zeros(6), settle=0.05).completed


class _Traj:
    """A trajectory from a function of the sample times."""

    def __init__(self, duration: object, sample: Callable[[np.ndarray], object]) -> None:
        self.duration = duration
        self._sample = sample

    def sample(self, t: np.ndarray) -> object:
        return self._sample(t)


def _zeros(t: np.ndarray) -> tuple[np.ndarray, None, None]:
    return np.zeros((len(t), 6)), None, None


def _nan_late(t: np.ndarray) -> tuple[np.ndarray, None, None]:
    q = np.zeros((len(t), 6))
    q[len(t) // 2 :, 3] = np.nan
    return q, None, None


def test_follow_checks_the_whole_reference_before_the_first_cycle() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=10)
    master = Master(bus)
    bad: list[tuple[object, type[Exception], str]] = [
        (_Traj(0.2, _nan_late), ConfigurationError, r"not finite: joint m3_j2 = nan at t = 0\.250 s"),
        (
            _Traj(0.05, lambda t: (np.full((len(t), 6), 10.0), None, None)),
            ConfigurationError,
            r"leaves the joint limits: joint m1_j1 = 10 at t = 0\.000 s is outside \[-3\.0543, 3\.0543\]",
        ),
        (_Traj(1e8, _zeros), ConfigurationError, r"at most 600000 \(600 s\)"),
        (_Traj(float("inf"), _zeros), ConfigurationError, "trajectory duration must be"),
        (_Traj("x", _zeros), ConfigurationError, "trajectory duration must be a non-negative number"),
        (_Traj(0.2, lambda t: (0.0, None, None)), BusError, r"returned q of shape \(\), expected \(500, 6\)"),
        (_Traj(0.2, lambda t: np.zeros((len(t), 6))), ConfigurationError, r"must return \(q, qd, qdd\)"),
        (_Traj(0.2, lambda t: (np.zeros((len(t), 5)), None, None)), BusError, "has 5 joints, the model"),
        (_Traj(0.2, lambda t: ("a", None, None)), ConfigurationError, "not an array of numbers"),
        (None, ConfigurationError, "trajectory must have a duration"),
    ]
    for trajectory, error, message in bad:
        with pytest.raises(error, match=message):
            master.follow(trajectory)  # type: ignore[arg-type]
        assert master.time() == 0.0 and master.fault is None  # not one cycle ran
    for settle in ("x", None, -1.0, float("nan")):
        with pytest.raises(ConfigurationError, match="settle must be a non-negative number"):
            master.follow(_Traj(0.1, _zeros), settle=settle)  # type: ignore[arg-type]
        with pytest.raises(ConfigurationError, match="settle must be a non-negative number"):
            master.move_to(np.zeros(6), settle=settle)  # type: ignore[arg-type]
    for call in (
        lambda: master.hold(0.01, cancel="x"),  # type: ignore[arg-type]
        lambda: master.follow(_Traj(0.1, _zeros), cancel="x"),  # type: ignore[arg-type]
    ):
        with pytest.raises(ConfigurationError, match=r"cancel must be a threading\.Event"):
            call()
    with pytest.raises(ConfigurationError, match="duration must be a non-negative number"):
        master.hold(True)  # a bool is no duration
    with pytest.raises(ConfigurationError, match=r"duration 1e\+300 s is 1e\+303 cycles"):
        master.hold(1e300)
    assert master.time() == 0.0
    master.hold(np.float32(0.01))  # a numpy duration is a number
    # a planned move that ends exactly on a limit is no error (rounding may pass it by an ulp)
    goal = np.zeros(6)
    goal[4] = master.model.upper[4]
    assert master.move_to(goal, settle=0.05).completed


def test_bad_master_arguments() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF)
    with pytest.raises(ConfigurationError, match=r"bus must implement modman\.bus\.Bus .* got NoneType"):
        Master(None)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="catalog must be a Catalog"):
        Master(bus, catalog="x")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="controller must be a function"):
        Master(bus, controller="pid")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="returned NoneType, not a JointController"):
        Master(bus, controller=lambda model, dt: None)  # type: ignore[arg-type,return-value]
    for bad in (0, True, 2.5, "3"):
        with pytest.raises(ConfigurationError, match="lost_after must be an integer >= 1"):
            Master(bus, lost_after=bad)  # type: ignore[arg-type]


def test_numpy_numbers_are_numbers_for_the_master() -> None:
    """numpy's integers and floats count as numbers (the rule of modman.validate), bools do not."""
    master = Master(SimulatedBus.from_codes(PAPER_6DOF, seed=np.int64(0)), lost_after=np.int64(3))
    assert master.lost_after == 3 and type(master.lost_after) is int
    master.hold(np.float64(0.005))
    assert master.time() == pytest.approx(0.005)
    motion = master.move_to(Q_GOAL, settle=np.float32(0.05))
    assert motion.completed
    for bad in (True, "0.1"):
        with pytest.raises(ConfigurationError, match="settle must be a non-negative number"):
            master.move_to(Q_GOAL, settle=bad)  # type: ignore[arg-type]
        with pytest.raises(ConfigurationError, match="duration must be a non-negative number"):
            master.hold(bad)  # type: ignore[arg-type]
