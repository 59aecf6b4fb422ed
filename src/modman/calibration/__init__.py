"""Kinematic calibration of an assembled robot from a few measured poses (issue 12).

The field's method for modular robots, the local product-of-exponentials error model of Chen and
Yang (J. Robotic Systems 14(11), 1997), identified by Levenberg-Marquardt, with the unidentifiable
parameters found numerically (He, Zhao, Yang and Yang, IEEE T-RO 26(3), 2010, give the counts):

- :mod:`modman.calibration.errormodel`: the corrections (per joint, base, tool) and their
  analytic Jacobian; :class:`Calibration` is what ``build_model(..., calibration=...)`` applies.
- :mod:`modman.calibration.identify`: registration, identifiability (QR), LM, outliers.
- :mod:`modman.calibration.poses`: which configurations to measure (D-optimal selection).
- :mod:`modman.calibration.files`: measurement CSV, ``modman-calibration/1`` YAML.
- :mod:`modman.calibration.synthetic`: a perturbed-catalog "real" robot and a simulated tracker.
"""

from __future__ import annotations

from modman.calibration.errormodel import Calibration, CalibrationError, ErrorModel, as_calibration
from modman.calibration.files import (
    Measurements,
    load_calibration,
    read_measurements,
    read_poses,
    save_calibration,
    write_measurements,
    write_poses,
)
from modman.calibration.identify import CalibrationOptions, CalibrationResult, ErrorStats, identify, stats_of

__all__ = [
    "Calibration",
    "CalibrationError",
    "CalibrationOptions",
    "CalibrationResult",
    "ErrorModel",
    "ErrorStats",
    "Measurements",
    "as_calibration",
    "identify",
    "load_calibration",
    "read_measurements",
    "read_poses",
    "save_calibration",
    "stats_of",
    "write_measurements",
    "write_poses",
]
