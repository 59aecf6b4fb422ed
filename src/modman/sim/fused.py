"""The closed loop of :func:`modman.sim.run` on :class:`SimulatedHardware`, fused per period.

:func:`run` in :mod:`modman.sim.runner` works on any :class:`~modman.sim.hardware.Hardware` and any
controller, one Python call per step of the boundary. When the hardware is the simulator and the
controller a plain :class:`~modman.control.JointController` (no feed-forward), every period is one
compiled call (:func:`modman.sim._kernels.fused_period`: encoders, controller, actuator, logging
into preallocated arrays) and one ``mujoco.mj_step(m, d, nstep)``, with no allocation and no
validation in between. The results are the generic loop's, bit for bit: the same arithmetic in
the same order, the encoder noise drawn from the same generator in the same sequence (in blocks),
the controller's state machine (command, watchdog, faults) applied the same way.

The fused loop reads and writes the controller's and the hardware's state arrays in place, so
both objects are left exactly as the generic loop would leave them.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman.control.actuator import ActuatorModel
from modman.control.controller import JointController
from modman.control.encoder import Encoder
from modman.control.pid import JointPID
from modman.errors import ConfigurationError
from modman.sim.simulated import SimulatedHardware

__all__ = ["NOISE_BLOCK", "run_fused", "supports"]

Array = NDArray[np.float64]

NOISE_BLOCK = 4096
"""Periods of encoder noise drawn at once (a generator's normal stream does not depend on how it
is split into calls, so the readings equal one draw per period)."""

_TAKES_COMMANDS = ("idle", "tracking", "hold")


def supports(hardware: Any, controller: Any) -> bool:
    """True when :func:`run_fused` can run this pair exactly as the generic loop would."""
    if type(hardware) is not SimulatedHardware or type(controller) is not JointController:
        return False
    n = hardware.model.dof
    pid = controller.pid
    return (
        controller.feedforward is None
        and type(pid) is JointPID
        and type(hardware.encoder) is Encoder
        and type(hardware.actuator) is ActuatorModel
        and controller.dof == n
        and hardware.actuator.dof == n
        and hardware.encoder.resolution.shape == (n,)
    )


def _parameters(hw: SimulatedHardware, ctrl: JointController) -> Array:
    from modman.sim._kernels import PAR_ROWS

    pid, act, enc = ctrl.pid, hw.actuator, hw.encoder
    gain, k_e, supply, resistance, i_max = act._fast  # type: ignore[attr-defined]
    g = pid.gains
    rows = {
        "lower": ctrl.lower,
        "upper": ctrl.upper,
        "lower_margin": ctrl._lower_margin,
        "upper_margin": ctrl._upper_margin,
        "overspeed": ctrl._overspeed_limit,
        "v_max": ctrl.v_max,
        "a_max": ctrl.a_max,
        "kp": g.kp,
        "ki": g.ki,
        "kd": g.kd,
        "i_limit": g.i_limit,
        "beta": pid._beta,
        "gain": gain,
        "k_e": k_e,
        "supply": supply,
        "resistance": resistance,
        "i_max": i_max,
        "coulomb": act.coulomb_friction,
        "viscous": act.viscous_friction,
        "resolution": enc.resolution,
        "noise_std": enc.noise_std,
        "zero": np.zeros(ctrl.dof),
    }
    n = ctrl.dof
    return np.ascontiguousarray(
        [np.broadcast_to(np.asarray(rows[r], dtype=np.float64), (n,)) for r in PAR_ROWS]
    )


def run_fused(
    hw: SimulatedHardware, ctrl: JointController, q_ref: Array, *, realtime: bool = False
) -> tuple[Array, Array, float]:
    """Run ``len(q_ref)`` periods commanding ``q_ref[k]`` in period ``k``.

    Args:
        hw: The simulator.
        ctrl: Its controller (:func:`supports` must hold).
        q_ref: ``(T, n)`` commands.
        realtime: Pace the loop to the wall clock.

    Returns:
        ``(t (T,), log (5, T, n), wall_seconds)``: times, and measured angles, duty, true
        positions, true velocities and torques per period.

    Raises:
        ConfigurationError: ``q_ref`` is not a ``(T, n)`` array of finite numbers (checked once,
            before the first period, as the loop does not check it); the measurement became
            non-finite (the physics diverged).
    """
    from modman.sim._kernels import NONFINITE, fused_period

    q_ref = np.asarray(q_ref)
    if q_ref.ndim != 2 or q_ref.shape[1] != ctrl.dof or q_ref.dtype.kind not in "iuf":
        raise ConfigurationError(f"q_ref must be a (T, {ctrl.dof}) array of numbers, got shape {q_ref.shape}")
    if not np.isfinite(q_ref).all():
        raise ConfigurationError("q_ref must be finite (no NaN or inf)")

    physics = hw.physics
    m, d = physics.mj_model, physics.mj_data
    mj_step = physics._mujoco.mj_step
    nsub = hw._substeps
    period = hw.period
    steps, n = q_ref.shape
    cmd = np.ascontiguousarray(q_ref, dtype=np.float64)
    idx = np.ascontiguousarray([physics._qadr, physics._vadr, physics._rvadr, physics._act], dtype=np.int64)
    par = _parameters(hw, ctrl)
    pid = ctrl.pid
    enc = hw.encoder
    noisy = bool(np.any(enc.noise_std > 0))
    log = np.empty((5, steps, n))
    pwm, tau = hw._pwm, np.zeros(n)
    qpos, qvel, ctrl_in = d.qpos, d.qvel, d.ctrl
    ticks0 = hw._ticks
    t_log: Array = (ticks0 + np.arange(steps, dtype=np.float64)) * period
    take = ctrl.state in _TAKES_COMMANDS
    check = ctrl.state != "fault"
    init_ref = not ctrl._started
    init_pid = init_ref or not pid._started
    state = (ctrl._target, ctrl._prev_target, ctrl._ref, ctrl._ref_v, pid._q_prev, pid._v, pid._I, pid._u)
    if init_ref:
        ctrl._last_command = float(t_log[0])
    took_last = -1
    noise = np.empty((0, n)) if noisy else np.zeros((1, n))
    base = kn = 0
    wall0 = time.perf_counter()
    for k in range(steps):
        if noisy:
            kn = k - base
            if kn >= len(noise):
                base, kn = k, 0
                noise = enc.rng.standard_normal((min(NOISE_BLOCK, steps - k), n))
        status = fused_period(
            k,
            take,
            check,
            init_pid,
            init_ref,
            qpos,
            qvel,
            ctrl_in,
            idx,
            noise,
            kn,
            noisy,
            par,
            cmd,
            period,
            *state,
            pwm,
            tau,
            log,
        )
        if init_pid:
            init_pid = init_ref = False
            ctrl._started = pid._started = True
        if take:
            took_last = k
        if status:
            if status == NONFINITE:
                hw._ticks = ticks0 + k
                raise ConfigurationError("q_meas must be finite (no NaN or inf)")
            ctrl._set_fault(status // 1024, status % 1024, log[0, k])
            take = check = False
        mj_step(m, d, nsub)
        if realtime and k % 10 == 9:
            ahead = (k + 1) * period - (time.perf_counter() - wall0)
            if ahead > 1e-3:
                time.sleep(ahead)
    wall = time.perf_counter() - wall0
    hw._ticks = ticks0 + steps
    hw._tau = tau
    if steps:
        ctrl._t_last = float(t_log[-1])
    if took_last >= 0:
        ctrl._last_command = float(t_log[took_last])
        if ctrl._state in _TAKES_COMMANDS:
            ctrl._state = "tracking"
    return t_log, log, wall
