"""Compiled (numba) parts of the simulated 1 kHz period: encoder, controller and actuator fused.

One call of :func:`fused_period` does everything of a control period except the MuJoCo step:
it reads the encoders off ``qpos`` (noise, then quantisation), runs the joint controller's compiled
period (:func:`modman.control._kernels.controller_period`, the controller's own kernel on its own
state arrays), and writes the motor torque of the held duty into ``ctrl`` through the actuator
model's kernel (:func:`modman.control._kernels.actuator_torque`), logging the period into
preallocated arrays. The arithmetic is the generic loop's, operation for operation: the same
inputs give the same bits (``tests/sim/test_golden.py``, ``tests/sim/test_fused.py``).

Parameter rows of ``par`` (each ``(n,)``), see :data:`PAR_ROWS`; index rows of ``idx``: link qpos
address, link dof address, rotor dof address, actuator index; log rows of ``log`` (each
``(T, n)``): measured angles, duty, true positions, true velocities, torque.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from modman.control._kernels import actuator_torque, controller_period
from modman.control.actuator import FRICTION_SMOOTHING

__all__ = ["PAR_ROWS", "clip_into", "fused_period", "quantise", "torque_into"]

PAR_ROWS = (
    "lower",
    "upper",
    "lower_margin",
    "upper_margin",
    "overspeed",
    "v_max",
    "a_max",
    "kp",
    "ki",
    "kd",
    "i_limit",
    "beta",
    "gain",
    "k_e",
    "supply",
    "resistance",
    "i_max",
    "coulomb",
    "viscous",
    "resolution",
    "noise_std",
    "zero",
)
"""Rows of the parameter array of :func:`fused_period`, in order."""

NONFINITE = -1
"""Status of a period whose measurement is not finite (the physics diverged)."""


@njit(cache=True)
def quantise(qpos, qadr, noise, noisy, resolution, noise_std, out):  # type: ignore[no-untyped-def]
    """Encoder readings ``out (n,)`` of the link angles ``qpos[qadr]``: noise, then rounding.

    Returns False when a reading is not finite.
    """
    ok = True
    for j in range(out.shape[0]):
        q = qpos[qadr[j]]
        if noisy:
            q = q + noise[j] * noise_std[j]
        y = np.rint(q / resolution[j]) * resolution[j]
        if not math.isfinite(y):
            ok = False
        out[j] = y
    return ok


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
def torque_into(pwm, qvel, rvadr, act, gain, k_e, supply, resistance, i_max, coulomb, viscous, tau, ctrl):  # type: ignore[no-untyped-def]
    """Motor torque ``tau (n,)`` of duty ``pwm`` at the rotor speeds, written to ``ctrl[act]``."""
    n = pwm.shape[0]
    w = np.empty(n)
    for j in range(n):
        w[j] = qvel[rvadr[j]]
    actuator_torque(
        pwm, w, gain, k_e, supply, resistance, i_max, coulomb, viscous, FRICTION_SMOOTHING, False, tau
    )
    for j in range(n):
        ctrl[act[j]] = tau[j]


@njit(cache=True)
def fused_period(  # type: ignore[no-untyped-def]
    k,
    take,
    check,
    init_pid,
    init_ref,
    qpos,
    qvel,
    ctrl,
    idx,
    noise,
    kn,
    noisy,
    par,
    cmd,
    dt,
    target,
    prev_target,
    ref,
    ref_v,
    q_prev,
    v,
    I,
    u,
    pwm,
    tau,
    log,
):
    """Period ``k`` of a closed loop with command ``cmd[k]``; everything but the physics step.

    Args:
        k: Period index (row of ``cmd`` and of the logs).
        take: The controller accepts commands (idle, tracking or hold): the target becomes the
            clipped command and the reference follows it; else it brakes (e-stop, fault).
        check: Check the measurement against the limits (not once faulted).
        init_pid: Start the PID from rest at this measurement (its first period).
        init_ref: Start the reference at this measurement (the controller's first period).
        qpos, qvel, ctrl: MuJoCo's arrays.
        idx: ``(4, n)`` link qpos, link dof, rotor dof addresses and actuator indices.
        noise: ``(B, n)`` standard normal draws.
        kn: The row of ``noise`` for this period.
        noisy: Add ``noise * noise_std`` before quantising.
        par: ``(len(PAR_ROWS), n)`` parameters.
        cmd: ``(T, n)`` position commands.
        dt: Control period (s).
        target, prev_target, ref, ref_v: The controller's reference state (updated).
        q_prev, v, I, u: The PID's state and output (updated).
        pwm: ``(n,)`` the held duty (written).
        tau: ``(n,)`` the motor torque of this period (written).
        log: ``(5, T, n)`` log (row ``k`` written).

    Returns:
        0, or ``fault * 1024 + joint`` when the controller faults (1: position, 2: speed), or
        :data:`NONFINITE`.
    """
    n = pwm.shape[0]
    y = log[0, k]
    if not quantise(qpos, idx[0], noise[kn], noisy, par[19], par[20], y):
        return NONFINITE
    lower, upper = par[0], par[1]
    if init_pid:
        for j in range(n):
            q_prev[j] = y[j]
            v[j] = 0.0
            I[j] = 0.0
            u[j] = 0.0
    if init_ref:
        for j in range(n):
            x = min(max(y[j], lower[j]), upper[j])
            ref[j] = x
            target[j] = x
            prev_target[j] = x
    if take:
        for j in range(n):
            target[j] = min(max(cmd[k, j], lower[j]), upper[j])
    fault, joint = controller_period(
        take,
        check,
        y,
        target,
        prev_target,
        ref,
        ref_v,
        lower,
        upper,
        par[2],
        par[3],
        par[4],
        par[5],
        par[6],
        dt,
        par[21],
        q_prev,
        v,
        I,
        u,
        par[7],
        par[8],
        par[9],
        par[10],
        par[11],
    )
    vadr = idx[1]
    for j in range(n):
        pwm[j] = min(max(u[j], -1.0), 1.0)
        log[1, k, j] = u[j]
        log[2, k, j] = qpos[idx[0, j]]
        log[3, k, j] = qvel[vadr[j]]
    torque_into(
        pwm, qvel, idx[2], idx[3], par[12], par[13], par[14], par[15], par[16], par[17], par[18], tau, ctrl
    )
    for j in range(n):
        log[4, k, j] = tau[j]
    return fault * 1024 + joint if fault else 0
