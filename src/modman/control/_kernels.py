"""Compiled (numba) periods of the PID, of the joint controller, of the encoders and of the
actuator model: the 1 kHz loops call these, so a simulated control period costs microseconds.

The equations are the ones documented in :mod:`modman.control.pid`,
:mod:`modman.control.controller`, :mod:`modman.control.encoder` and
:mod:`modman.control.actuator`; this module is their only implementation for single
configurations (the actuator's and encoder's batched numpy paths are tested against it).

The controller's period is one pure function of explicit values, ``state' = step(params, state,
inputs)``: the state is the ``(STATE_ROWS, n)`` array (rows :data:`TARGET` ... :data:`DUTY`)
plus three scalars (mode, time of the last command, started), the parameters the
``(PARAM_ROWS, n)`` array (rows :data:`LOWER` ... :data:`SLEW`). The next state is written into
``out``, which may be the input array itself: every joint's values are read before they are
written. :class:`~modman.control.controller.JointController` passes a fresh ``out`` (its state
changes only once the whole period succeeded); the fused loop of :mod:`modman.sim.fused` passes
the same array, period after period.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "actuator_torque",
    "admit",
    "controller_period",
    "pid_period",
    "quantise",
    "track",
]

from modman.control._layout import (  # noqa: F401  (re-exported for the loops that call these)
    A_MAX,
    BAD_COMMAND,
    BAD_MEASUREMENT,
    BETA,
    DUTY,
    FAULT,
    HOLD,
    I_LIMIT,
    INTEGRAL,
    KD,
    KI,
    KP,
    LOWER,
    LOWER_MARGIN,
    MODES,
    OVERSPEED,
    PARAM_ROWS,
    PREV_TARGET,
    Q_PREV,
    REF,
    REF_V,
    SLEW,
    STATE_ROWS,
    TARGET,
    TRACKING,
    UPPER,
    UPPER_MARGIN,
    V_MAX,
    VEL,
)


# fmt: off
@njit(cache=True)
def _pid(  # type: ignore[no-untyped-def]
    r, y, ff, q_prev, v, I, u, kp, ki, kd, i_limit, beta, dt, slew, limit, q_prev_out, v_out, I_out, u_out
):
    # fmt: on
    for j in range(y.shape[0]):
        # derivative on the measurement, through the EWMA low-pass
        vj = v[j] + beta[j] * ((y[j] - q_prev[j]) / dt - v[j])
        v_out[j] = vj
        q_prev_out[j] = y[j]
        e = r[j] - y[j]
        pd = kp[j] * e - kd[j] * vj + ff[j]
        # the output's bounds: saturation, and while braking (limit) also the slew limit around
        # the last duty, so a stop never steps the PWM however the error jumps
        lo, hi = -1.0, 1.0
        if limit:
            u_last = min(max(u[j], -1.0), 1.0)  # a state handed in may hold any number
            lo = max(lo, u_last - slew[j])
            hi = min(hi, u_last + slew[j])
        Ij = I[j]
        I_new = min(max(Ij + ki[j] * e * dt, -i_limit[j]), i_limit[j])
        u_try = pd + I_new
        # conditional integration: no integral growth that pushes a limited output further
        if not ((u_try > hi and I_new > Ij) or (u_try < lo and I_new < Ij)):
            Ij = I_new
        I_out[j] = Ij
        u_out[j] = min(max(pd + Ij, lo), hi)


@njit(cache=True)
def pid_period(r, y, ff, x, kp, ki, kd, i_limit, beta, dt, out):  # type: ignore[no-untyped-def]
    """One PID period: state ``x (4, n)`` (previous measurement, filtered speed, integral, duty)
    to ``out (4, n)`` (may be ``x``). Returns False (``out`` untouched) when an input is not
    finite."""
    for j in range(y.shape[0]):
        if not (math.isfinite(r[j]) and math.isfinite(y[j]) and math.isfinite(ff[j])):
            return False
    _pid(
        r, y, ff, x[0], x[1], x[2], x[3], kp, ki, kd, i_limit, beta, dt, kp, False,
        out[0], out[1], out[2], out[3],
    )  # fmt: skip
    return True


@njit(cache=True)
def admit(par, watchdog, x, mode, last_command, started, t, y, cmd, has_cmd, out):  # type: ignore[no-untyped-def]
    """The controller's bookkeeping before its feed-forward: start, command, watchdog.

    Copies ``x`` to ``out``; on the first period starts the reference and the PID at ``y`` (the
    reference clipped to the limits, the PID from rest); a command (``has_cmd``) in the modes
    that take one becomes the target (clipped) and the mode ``tracking``; a ``tracking``
    controller without a command for more than ``watchdog`` seconds goes to ``hold``.

    Returns:
        ``(status, mode, last_command)``: status 0, or :data:`BAD_MEASUREMENT` /
        :data:`BAD_COMMAND` when ``y`` / ``cmd`` is not finite (``out`` then means nothing).
    """
    n = y.shape[0]
    for j in range(n):
        if not math.isfinite(y[j]):
            return BAD_MEASUREMENT, mode, last_command
    if has_cmd:
        for j in range(n):
            if not math.isfinite(cmd[j]):
                return BAD_COMMAND, mode, last_command
    for r in range(STATE_ROWS):  # a no-op when out is x
        for j in range(n):
            out[r, j] = x[r, j]
    lower, upper = par[LOWER], par[UPPER]
    if not started:
        for j in range(n):
            xj = min(max(y[j], lower[j]), upper[j])
            out[REF, j] = xj
            out[TARGET, j] = xj
            out[PREV_TARGET, j] = xj
            out[Q_PREV, j] = y[j]
            out[VEL, j] = 0.0
            out[INTEGRAL, j] = 0.0
            out[DUTY, j] = 0.0
        last_command = t
    if has_cmd and mode <= HOLD:  # idle, tracking, hold take commands
        for j in range(n):
            out[TARGET, j] = min(max(cmd[j], lower[j]), upper[j])
        mode = TRACKING
        last_command = t
    if mode == TRACKING and t - last_command > watchdog:
        mode = HOLD
    return 0, mode, last_command


@njit(cache=True)
def track(par, dt, mode, x, y, ff, out):  # type: ignore[no-untyped-def]
    """The controller's period after its bookkeeping: measurement check, reference, PID.

    Check (unless faulted): a measured angle beyond the limit margins is fault 1, a filtered
    speed beyond the overspeed limit fault 2; a fault brakes the reference this period.
    Reference: ``tracking`` moves it towards the target (the target's own speed, capped, plus a
    braking-aware correction, then the acceleration limit); otherwise it brakes to rest at the
    acceleration limit. A reference landing within rounding of the target takes its value exactly.
    Then the PID tracks the reference; unless it follows a command (any other mode, or a fault
    found this period) its duty moves at most ``par[SLEW]`` from the last one, the stop's
    slew-rate limit. ``x`` to ``out`` (may be ``x``).

    Returns:
        ``(fault, joint)``, ``(0, -1)`` when none.
    """
    n = y.shape[0]
    fault, joint = 0, -1
    if mode != FAULT:
        for j in range(n):
            if y[j] < par[LOWER_MARGIN, j] or y[j] > par[UPPER_MARGIN, j]:
                fault, joint = 1, j
                break
        if fault == 0:
            for j in range(n):
                if abs(x[VEL, j]) > par[OVERSPEED, j]:
                    fault, joint = 2, j
                    break
    follow = mode == TRACKING and fault == 0
    for j in range(n):
        target, prev_target, ref, ref_v = x[TARGET, j], x[PREV_TARGET, j], x[REF, j], x[REF_V, j]
        v_max, a_max = par[V_MAX, j], par[A_MAX, j]
        if follow:
            v_target = min(max((target - prev_target) / dt, -v_max), v_max)
            e = target - v_target * dt - ref  # the lag the target's motion does not explain
            # the fastest approach that still stops at the target braking by a dt per period:
            # v^2 / (2 a) + v dt / 2 <= |e|; never past it within one period
            h = 0.5 * a_max * dt
            v_stop = math.sqrt(h * h + 2.0 * a_max * abs(e)) - h
            v_fb = min(v_stop, abs(e) / dt)
            if e < 0.0:
                v_fb = -v_fb
            v_des = min(max(v_target + v_fb, -v_max), v_max)
        else:
            v_des = 0.0
        dv = a_max * dt
        ref_v = min(max(v_des, ref_v - dv), ref_v + dv)
        r = min(max(ref + ref_v * dt, par[LOWER, j]), par[UPPER, j])
        if follow and abs(r - target) <= 1e-12 * (1.0 + abs(r)):
            r = target
        if not follow:
            target = r
        out[REF_V, j] = ref_v
        out[REF, j] = r
        out[TARGET, j] = target
        out[PREV_TARGET, j] = target
    _pid(
        out[REF], y, ff, x[Q_PREV], x[VEL], x[INTEGRAL], x[DUTY],
        par[KP], par[KI], par[KD], par[I_LIMIT], par[BETA], dt, par[SLEW], not follow,
        out[Q_PREV], out[VEL], out[INTEGRAL], out[DUTY],
    )  # fmt: skip
    return fault, joint


@njit(cache=True)
def controller_period(par, dt, watchdog, x, mode, last_command, started, t, y, cmd, has_cmd, ff, out):  # type: ignore[no-untyped-def]
    """One whole period of the joint controller: :func:`admit` then :func:`track`.

    Returns:
        ``(status, mode, last_command)``: status 0, ``fault * 1024 + joint`` when the controller
        faults this period (1: position, 2: speed; the mode is then ``fault``), or
        :data:`BAD_MEASUREMENT` / :data:`BAD_COMMAND` (``out`` then means nothing).
    """
    status, mode, last_command = admit(par, watchdog, x, mode, last_command, started, t, y, cmd, has_cmd, out)
    if status != 0:
        return status, mode, last_command
    fault, joint = track(par, dt, mode, out, y, ff, out)
    if fault != 0:
        return fault * 1024 + joint, FAULT, last_command
    return 0, mode, last_command


@njit(cache=True)
def quantise(q, noise, noisy, enc, out):  # type: ignore[no-untyped-def]
    """Encoder readings ``out (n,)`` of the link angles ``q (n,)``: noise, then rounding.

    ``enc`` is ``(2, n)``: the resolution and the noise's standard deviation. Returns False when
    a reading is not finite.
    """
    resolution, noise_std = enc[0], enc[1]
    ok = True
    for j in range(out.shape[0]):
        qj = q[j]
        if noisy:
            qj = qj + noise[j] * noise_std[j]
        y = np.rint(qj / resolution[j]) * resolution[j]
        if not math.isfinite(y):
            ok = False
        out[j] = y
    return ok


@njit(cache=True)
def actuator_torque(pwm, qd, c, smooth, friction, out):  # type: ignore[no-untyped-def]
    """Link torque ``out (n,)`` for duty ``pwm (n,)`` at link speed ``qd (n,)``.

    ``c`` is ``(7, n)``: ``N k_t``, ``k_t N``, the supply, the resistance, the peak current, the
    Coulomb and the viscous friction (:attr:`~modman.control.ActuatorModel.kernel_constants`).
    """
    gain, k_e, supply, resistance, i_max, coulomb, viscous = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    for j in range(pwm.shape[0]):
        u = min(max(pwm[j], -1.0), 1.0)
        i = (u * supply[j] - k_e[j] * qd[j]) / resistance[j]
        i = min(max(i, -i_max[j]), i_max[j])
        tau = gain[j] * i
        if friction:
            tau -= coulomb[j] * math.tanh(qd[j] / smooth) + viscous[j] * qd[j]
        out[j] = tau
