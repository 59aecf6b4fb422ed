"""Compiled (numba) periods of the PID, of the joint controller's reference limiter, and of the
actuator model: the 1 kHz loops call these, so a simulated control period costs microseconds.

The equations are the ones documented in :mod:`modman.control.pid`,
:mod:`modman.control.controller` and :mod:`modman.control.actuator`; this module is their only
implementation for single configurations (the actuator's batched numpy path is tested against it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["actuator_torque", "controller_period", "pid_period"]


@njit(cache=True, inline="always")
def _pid(r, y, ff, q_prev, v, I, u, kp, ki, kd, i_limit, beta, dt):  # type: ignore[no-untyped-def]
    for j in range(y.shape[0]):
        # derivative on the measurement, through the EWMA low-pass
        v[j] += beta[j] * ((y[j] - q_prev[j]) / dt - v[j])
        q_prev[j] = y[j]
        e = r[j] - y[j]
        pd = kp[j] * e - kd[j] * v[j] + ff[j]
        I_new = min(max(I[j] + ki[j] * e * dt, -i_limit[j]), i_limit[j])
        u_try = pd + I_new
        # conditional integration: no integral growth that pushes a saturated output further
        if not ((u_try > 1.0 and I_new > I[j]) or (u_try < -1.0 and I_new < I[j])):
            I[j] = I_new
        u[j] = min(max(pd + I[j], -1.0), 1.0)


@njit(cache=True)
def pid_period(r, y, ff, q_prev, v, I, u, kp, ki, kd, i_limit, beta, dt):  # type: ignore[no-untyped-def]
    """One PID period: updates ``q_prev, v, I`` and writes the duty into ``u`` (all ``(n,)``)."""
    _pid(r, y, ff, q_prev, v, I, u, kp, ki, kd, i_limit, beta, dt)


@njit(cache=True)
def controller_period(  # type: ignore[no-untyped-def]
    follow,
    check,
    y,
    target,
    prev_target,
    ref,
    ref_v,
    lower,
    upper,
    lower_margin,
    upper_margin,
    overspeed,
    v_max,
    a_max,
    dt,
    ff,
    q_prev,
    v,
    I,
    u,
    kp,
    ki,
    kd,
    i_limit,
    beta,
):
    """One period of the joint controller, in place: measurement check, reference, PID.

    Check (when ``check``): a measured angle beyond ``lower_margin``/``upper_margin`` is fault
    1, a filtered speed beyond ``overspeed`` fault 2; a fault brakes the reference this period.
    Reference: ``follow`` moves it towards ``target`` (the target's own speed, capped, plus a
    braking-aware correction, then the acceleration limit); otherwise it brakes to rest at the
    acceleration limit. A reference landing within rounding of the target takes its value exactly.
    Then the PID tracks the reference. Returns ``(fault, joint)``, ``(0, -1)`` when none.
    """
    n = y.shape[0]
    fault, joint = 0, -1
    if check:
        for j in range(n):
            if y[j] < lower_margin[j] or y[j] > upper_margin[j]:
                fault, joint = 1, j
                break
        if fault == 0:
            for j in range(n):
                if abs(v[j]) > overspeed[j]:
                    fault, joint = 2, j
                    break
    if fault != 0:
        follow = False
    for j in range(n):
        if follow:
            v_target = min(max((target[j] - prev_target[j]) / dt, -v_max[j]), v_max[j])
            e = target[j] - v_target * dt - ref[j]  # the lag the target's motion does not explain
            # the fastest approach that still stops at the target braking by a dt per period:
            # v^2 / (2 a) + v dt / 2 <= |e|; never past it within one period
            h = 0.5 * a_max[j] * dt
            v_stop = math.sqrt(h * h + 2.0 * a_max[j] * abs(e)) - h
            v_fb = min(v_stop, abs(e) / dt)
            if e < 0.0:
                v_fb = -v_fb
            v_des = min(max(v_target + v_fb, -v_max[j]), v_max[j])
        else:
            v_des = 0.0
        dv = a_max[j] * dt
        ref_v[j] = min(max(v_des, ref_v[j] - dv), ref_v[j] + dv)
        x = min(max(ref[j] + ref_v[j] * dt, lower[j]), upper[j])
        if follow and abs(x - target[j]) <= 1e-12 * (1.0 + abs(x)):
            x = target[j]
        ref[j] = x
        if not follow:
            target[j] = x
        prev_target[j] = target[j]
    _pid(ref, y, ff, q_prev, v, I, u, kp, ki, kd, i_limit, beta, dt)
    return fault, joint


@njit(cache=True)
def actuator_torque(pwm, qd, gain, k_e, supply, resistance, i_max, coulomb, viscous, smooth, friction, out):  # type: ignore[no-untyped-def]
    """Link torque ``out (n,)`` for duty ``pwm (n,)`` at link speed ``qd (n,)``."""
    for j in range(pwm.shape[0]):
        u = min(max(pwm[j], -1.0), 1.0)
        i = (u * supply[j] - k_e[j] * qd[j]) / resistance[j]
        i = min(max(i, -i_max[j]), i_max[j])
        tau = gain[j] * i
        if friction:
            tau -= coulomb[j] * math.tanh(qd[j] / smooth) + viscous[j] * qd[j]
        out[j] = tau


def warm() -> None:
    """Compile (or load) every kernel once."""
    z, o = np.zeros(1), np.ones(1)
    pid_period(z, z, z, z.copy(), z.copy(), z.copy(), z.copy(), z, z, z, z, z, 1e-3)
    controller_period(
        True,
        True,
        z,
        z.copy(),
        z.copy(),
        z.copy(),
        z.copy(),
        -o,
        o,
        -o,
        o,
        o,
        o,
        o,
        1e-3,
        z,
        z.copy(),
        z.copy(),
        z.copy(),
        z.copy(),
        z,
        z,
        z,
        z,
        z,
    )
    actuator_torque(z, z, o, o, o, o, o, z, z, 1e-2, True, z.copy())
