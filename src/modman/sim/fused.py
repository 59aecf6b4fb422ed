"""The closed loop of :func:`modman.sim.run` on :class:`SimulatedHardware`, fused per period.

:func:`run` in :mod:`modman.sim.runner` works on any :class:`~modman.sim.hardware.Hardware` and any
controller, one Python call per step of the boundary. When the hardware is the simulator and the
controller a plain :class:`~modman.control.JointController` (no feed-forward), every period is one
compiled call (:func:`modman.sim._kernels.fused_period`: encoders, the controller's own pure
period kernel on its state value, actuator, logging into preallocated arrays) and one
``mujoco.mj_step(m, d, nstep)``, with no allocation and no validation in between. The results
are the generic loop's, bit for bit: the same kernels in the same order, the encoder noise drawn
from the same generator in the same sequence (in blocks), the controller's state machine
(command, watchdog, faults) the same code.

Everything goes through public interfaces: the controller's :attr:`~JointController.params` and
:attr:`~JointController.loop_state` in, :meth:`~JointController.restore` out; the simulator's
:attr:`~SimulatedHardware.physics` (``mj_data`` and its :attr:`~modman.sim.physics.Physics.index`)
and :meth:`~SimulatedHardware.record_periods`. Both objects are left exactly as the generic loop
would leave them.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from modman import validate
from modman.control._layout import VEL
from modman.control.actuator import ActuatorModel
from modman.control.controller import JointController, LoopState
from modman.control.encoder import Encoder
from modman.errors import ConfigurationError
from modman.sim.simulated import SimulatedHardware
from modman.typing import Array

__all__ = ["NOISE_BLOCK", "hardware_rows", "run_fused", "supports"]


NOISE_BLOCK = 4096
"""Periods of encoder noise drawn at once (a generator's normal stream does not depend on how it
is split into calls, so the readings equal one draw per period)."""


def supports(hardware: Any, controller: Any) -> bool:
    """True when :func:`run_fused` can run this pair exactly as the generic loop would."""
    if type(hardware) is not SimulatedHardware or type(controller) is not JointController:
        return False
    if hardware.grippers:  # a gripper's controller runs every period, outside the fused kernel
        return False
    n = hardware.model.dof
    return (
        controller.feedforward is None
        and type(hardware.encoder) is Encoder
        and type(hardware.actuator) is ActuatorModel
        and controller.dof == n
        and hardware.actuator.dof == n
        and hardware.encoder.resolution.shape == (n,)
    )


def hardware_rows(hw: SimulatedHardware) -> Array:
    """The ``(len(HW_ROWS), n)`` actuator and encoder parameters of :func:`fused_period
    <modman.sim._kernels.fused_period>`."""
    act, enc = hw.actuator, hw.encoder
    return np.vstack([act.kernel_constants, enc.resolution, enc.noise_std])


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
            non-finite (the physics diverged: the periods before it count, as in the generic loop).
    """
    import mujoco

    from modman.sim._kernels import fused_period

    n = ctrl.dof
    cmd = np.ascontiguousarray(validate.array(q_ref, "q_ref", (None, n)))
    physics = hw.physics
    m, d = physics.mj_model, physics.mj_data
    mj_step = mujoco.mj_step
    nsub = hw.substeps
    period = hw.period
    steps = cmd.shape[0]
    idx = np.ascontiguousarray(physics.index)
    hw_par = hardware_rows(hw)
    params = ctrl.params
    par, dt, watchdog = params.rows, params.dt, params.watchdog_timeout
    s = ctrl.loop_state
    x = s.x.copy()  # advanced in place, period after period, and handed back at the end
    mode, last, started, fault = s.mode, s.last_command, s.started, s.fault
    enc = hw.encoder
    noisy = bool(np.any(enc.noise_std > 0))
    log = np.empty((5, steps, n))
    pwm, tau = hw.pwm, hw.tau
    qpos, qvel, ctrl_in = d.qpos, d.qvel, d.ctrl
    ticks0 = hw.ticks
    t_log: Array = (ticks0 + np.arange(steps, dtype=np.float64)) * period
    noise = np.empty((0, n)) if noisy else np.zeros((1, n))
    base = kn = 0
    done = steps
    wall0 = time.perf_counter()
    for k in range(steps):
        if noisy:
            kn = k - base
            if kn >= len(noise):
                base, kn = k, 0
                noise = enc.rng.standard_normal((min(NOISE_BLOCK, steps - k), n))
        status, mode, last = fused_period(
            k, t_log[k], qpos, qvel, ctrl_in, idx, noise, kn, noisy, hw_par, par, dt, watchdog,
            x, mode, last, started, cmd, pwm, tau, log,
        )  # fmt: skip
        if status < 0:  # only the measurement can be bad: the commands were checked above
            done = k
            break
        started = True
        if status:
            fault = ctrl.fault_message(status, log[0, k], x[VEL])
        mj_step(m, d, nsub)
        if realtime and k % 10 == 9:
            ahead = (k + 1) * period - (time.perf_counter() - wall0)
            if ahead > 1e-3:
                time.sleep(ahead)
    wall = time.perf_counter() - wall0
    hw.record_periods(done, pwm=pwm, tau=tau)
    t_last = float(t_log[done - 1]) if done else s.t_last
    ctrl.restore(LoopState(x, mode, t_last, last, started, fault))
    if done < steps:
        raise ConfigurationError("q_meas must be finite (no NaN or inf)")
    return t_log, log, wall
