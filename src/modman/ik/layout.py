"""Indices of the packed option arrays shared by the compiled kernels and the numpy reference.

Kept apart from :mod:`modman.ik.compiled` so that packing options does not import numba.
"""

from __future__ import annotations

# task kinds (TaskMask.kind)
POSE, POSITION, AXIS = 0, 1, 2
# methods
DLS, NR = 0, 1
# float options fp[...]
TOL_P, TOL_O, LAMBDA_MIN, LAMBDA_SCALE, STEP_MAX, NULL_GAIN, PROGRESS = range(7)
N_FP = 7
# integer options ip[...]
METHOD, MAX_ITER, RESTARTS, SEED, PATIENCE, HAS_Q0, HAS_REST = range(7)
N_IP = 7
# joint table rows joint[...]: lower, upper, rest, revolute (1.0) or prismatic (0.0)
LOWER, UPPER, REST, REVOLUTE = range(4)
# even attempts start in this middle share of each joint range, odd ones anywhere in it
START_SPREAD = 0.5
# seed table lookup (modman.ik.seeds): m^2 per unit of the orientation term; bits per cell axis
SEED_WEIGHT = 0.1
CELL_BITS = 21
# pseudo-inverse cut-off of the Newton-Raphson step (relative to the largest singular value)
PINV_RCOND = 1e-12
# Newton-Raphson by Cholesky of the Gram matrix when its pivots stay above this share of its
# largest diagonal entry (condition number below ~1e3, rounding ~1e-10); else by the SVD
NR_FLOOR = 1e-6
