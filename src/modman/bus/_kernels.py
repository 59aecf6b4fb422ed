"""Compiled (numba) per-cycle bookkeeping of the bus: PWM routing, brakes, missed answers.

A bus cycle touches a handful of values per slave; in numpy each step is a small allocation and a
ufunc call, which at 1 kHz costs more than the arithmetic. These loops do the same in one call.
"""

from __future__ import annotations

from numba import njit

__all__ = ["count_misses", "route_pwm"]


@njit(cache=True)
def route_pwm(u, enable, answered, io_joints, io_slots, io_slave_pos, pwm_phys, brakes, applied):  # type: ignore[no-untyped-def]
    """Process-image PWM ``u`` to physics joints; brakes where the slave is off or silent.

    Writes ``pwm_phys`` (0 where not driven) and ``brakes`` (True where not driven), both over all
    physics joints. Returns True when ``brakes`` differs from ``applied`` (the brakes in force).
    """
    for j in range(pwm_phys.shape[0]):
        pwm_phys[j] = 0.0
        brakes[j] = True
    for i in range(io_joints.shape[0]):
        s = io_slave_pos[i]
        if enable[s] and answered[s]:
            pwm_phys[io_joints[i]] = u[io_slots[i]]
            brakes[io_joints[i]] = False
    changed = False
    for j in range(brakes.shape[0]):
        if brakes[j] != applied[j]:
            changed = True
    return changed


@njit(cache=True)
def count_misses(answered, misses, lost_after):  # type: ignore[no-untyped-def]
    """Count consecutive missed cycles per slave in place; True when one reached ``lost_after``."""
    lost = False
    for s in range(answered.shape[0]):
        if answered[s]:
            misses[s] = 0
        else:
            misses[s] += 1
            if misses[s] >= lost_after:
                lost = True
    return lost
