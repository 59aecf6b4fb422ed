"""Compiled (numba) parts of the simulated 1 kHz period: encoder, controller and actuator fused.

One call of :func:`fused_period` does everything of a control period except the MuJoCo step: it
reads the encoders off ``qpos`` (noise, then quantisation: :func:`modman.control._kernels.quantise`,
the encoder's own kernel), runs the joint controller's pure period
(:func:`modman.control._kernels.controller_period`, the kernel :meth:`JointController.step
<modman.control.JointController.step>` calls, on the controller's state value), and writes the
motor torque of the held duty into ``ctrl`` through the actuator model's kernel
(:func:`modman.control._kernels.actuator_torque`), logging the period into preallocated arrays.
The arithmetic is the generic loop's, operation for operation: the same inputs give the same bits
(``tests/sim/test_golden.py``, ``tests/sim/test_fused.py``).

Rows of the hardware parameters ``hw_par`` (each ``(n,)``): see :data:`HW_ROWS`; index rows of
``idx``: link qpos address, link dof address, rotor dof address, actuator index; log rows of
``log`` (each ``(T, n)``): measured angles, duty, true positions, true velocities, torque.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from modman.control._kernels import DUTY, actuator_torque, controller_period, quantise
from modman.control.actuator import FRICTION_SMOOTHING

__all__ = ["HW_ROWS", "clip_into", "fused_period", "torque_into"]

HW_ROWS = ("gain", "k_e", "supply", "resistance", "i_max", "coulomb", "viscous", "resolution", "noise_std")
"""Rows of the hardware parameter array of :func:`fused_period`, in order: the actuator model's
kernel constants with its friction (:attr:`modman.control.ActuatorModel.kernel_constants`), and
the encoders' resolution and noise."""


@njit(cache=True)
def clip_into(u, out):  # type: ignore[no-untyped-def]
    """``out = clip(u, -1, 1)`` when every ``u`` is finite (returns True); else False, ``out`` untouched."""
    for j in range(u.shape[0]):
        if not math.isfinite(u[j]):
            return False
    for j in range(u.shape[0]):
        out[j] = min(max(u[j], -1.0), 1.0)
    return True


@njit(cache=True)
def torque_into(pwm, qvel, rvadr, act, hw_par, tau, ctrl):  # type: ignore[no-untyped-def]
    """Motor torque ``tau (n,)`` of duty ``pwm`` at the rotor speeds, written to ``ctrl[act]``."""
    n = pwm.shape[0]
    w = np.empty(n)
    for j in range(n):
        w[j] = qvel[rvadr[j]]
    actuator_torque(pwm, w, hw_par[:7], FRICTION_SMOOTHING, False, tau)
    for j in range(n):
        ctrl[act[j]] = tau[j]


@njit(cache=True)
def fused_period(  # type: ignore[no-untyped-def]
    k, t, qpos, qvel, ctrl, idx, noise, kn, noisy, hw_par, par, dt, watchdog, x, mode, last_command,
    started, cmd, pwm, tau, log,
):  # fmt: skip
    """Period ``k`` at time ``t`` of a closed loop with command ``cmd[k]``; all but the physics step.

    Args:
        k: Period index (row of ``cmd`` and of the logs).
        t: Time of the period (s).
        qpos, qvel, ctrl: MuJoCo's arrays.
        idx: ``(4, n)`` link qpos, link dof, rotor dof addresses and actuator indices.
        noise: ``(B, n)`` standard normal draws.
        kn: The row of ``noise`` for this period.
        noisy: Add ``noise * noise_std`` before quantising.
        hw_par: ``(len(HW_ROWS), n)`` actuator and encoder parameters.
        par, dt, watchdog: The controller's parameters (:class:`~modman.control.ControllerParams`).
        x, mode, last_command, started: The controller's state (``x`` updated in place).
        cmd: ``(T, n)`` position commands.
        pwm: ``(n,)`` the held duty (written).
        tau: ``(n,)`` the motor torque of this period (written).
        log: ``(5, T, n)`` log (row ``k`` written).

    Returns:
        The controller kernel's ``(status, mode, last_command)``.
    """
    n = pwm.shape[0]
    q = np.empty(n)
    for j in range(n):
        q[j] = qpos[idx[0, j]]
    y = log[0, k]
    quantise(q, noise[kn], noisy, hw_par[7:9], y)
    status, mode, last_command = controller_period(
        par, dt, watchdog, x, mode, last_command, started, t, y, cmd[k], True, np.zeros(n), x
    )
    if status < 0:
        return status, mode, last_command
    vadr = idx[1]
    u = x[DUTY]
    for j in range(n):
        pwm[j] = min(max(u[j], -1.0), 1.0)
        log[1, k, j] = u[j]
        log[2, k, j] = q[j]
        log[3, k, j] = qvel[vadr[j]]
    torque_into(pwm, qvel, idx[2], idx[3], hw_par, tau, ctrl)
    for j in range(n):
        log[4, k, j] = tau[j]
    return status, mode, last_command
