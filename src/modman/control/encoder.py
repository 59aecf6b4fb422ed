"""Link-side joint encoder model: quantisation at the stated resolution, optional Gaussian noise.

Table 2 lists 19-bit absolute encoders and a resolution of 0.002 deg. A 19-bit count over one
turn is 360 / 2^19 = 0.00069 deg, three times finer than the stated figure; we model the stated
**0.002 deg** (3.49e-5 rad) as the quantisation step of the link-side reading by default (the
figure the controller sees after the coupling, and the conservative one), and 19-bit counts with
``resolution="bits"``. Prismatic joints (not in the ModMan family) read in 1 um steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.control.actuator import compiled
from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.model import Model
from modman.typing import Array
from modman.validate import real_array, shown

__all__ = ["DEFAULT_RESOLUTION_DEG", "PRISMATIC_RESOLUTION", "Encoder"]

DEFAULT_RESOLUTION_DEG = 0.002
"""Table 2's stated resolution, used for revolute joints without actuator data too."""
PRISMATIC_RESOLUTION = 1e-6
"""m per count for prismatic joints."""


@dataclass(frozen=True, eq=False)
class Encoder:
    """Quantising joint encoders.

    Attributes:
        resolution: ``(n,)`` quantisation step per joint (rad or m).
        noise_std: ``(n,)`` standard deviation of Gaussian noise added before quantisation.
        rng: Random generator for the noise (``numpy.random.default_rng()`` when not given).

    Raises:
        ConfigurationError: ``resolution`` is not a 1-D array of positive finite numbers,
            ``noise_std`` not a non-negative scalar or one per joint, ``rng`` not a
            ``numpy.random.Generator``.
    """

    resolution: Array
    noise_std: Array
    rng: np.random.Generator = field(default_factory=np.random.default_rng)

    def __post_init__(self) -> None:
        res = np.array(real_array(self.resolution, "encoder resolution"), dtype=np.float64)
        if res.ndim != 1 or not (np.all(np.isfinite(res)) and np.all(res > 0)):
            raise ConfigurationError("encoder resolution must be a 1-D array of positive numbers")
        noise = real_array(self.noise_std, "encoder noise_std")
        if noise.shape not in ((), (1,), res.shape):
            raise ConfigurationError(
                f"encoder noise_std must be a number or {len(res)} numbers, got shape {noise.shape}"
            )
        noise = np.broadcast_to(noise, res.shape).copy()
        if not isinstance(self.rng, np.random.Generator):
            raise ConfigurationError(f"encoder rng must be a numpy.random.Generator, got {shown(self.rng)}")
        if not (np.all(np.isfinite(noise)) and np.all(noise >= 0)):
            raise ConfigurationError("encoder noise_std must be non-negative")
        res.setflags(write=False)
        noise.setflags(write=False)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "noise_std", noise)
        object.__setattr__(self, "_noisy", bool(np.any(noise > 0)))
        # writable twins for the kernel (read-only arrays are a numba type of their own)
        object.__setattr__(self, "_kernel_rows", np.array([res, noise]))
        object.__setattr__(self, "_noise", np.empty(len(res)))  # the draws of one reading

    @classmethod
    def for_model(
        cls,
        model: Model,
        *,
        rng: np.random.Generator | None = None,
        noise_std: ArrayLike = 0.0,
        resolution: Literal["stated", "bits"] = "stated",
    ) -> Encoder:
        """Encoders for a model's joints from the catalog's ``actuator`` data.

        Args:
            model: The robot.
            rng: Random generator for the noise; pass a seeded one for reproducible runs.
            noise_std: Noise standard deviation (rad or m), scalar or ``(n,)``; 0 = noiseless.
            resolution: ``"stated"``: the catalog's ``resolution_deg`` (0.002 deg);
                ``"bits"``: one count of ``encoder_bits`` (19) per turn.

        Raises:
            UnknownNameError: An unknown ``resolution``.
            ConfigurationError: A bad ``noise_std`` or ``rng`` (see :class:`Encoder`).
        """
        if resolution not in ("stated", "bits"):
            raise UnknownNameError(f"unknown encoder resolution {resolution!r}, {one_of(('stated', 'bits'))}")
        steps = []
        for j in model.joints:
            # a module without actuator data reads like Table 2's encoders (19 bits, 0.002 deg)
            act = model.assembly.module(j.instance).actuator
            if j.type == "prismatic":
                steps.append(PRISMATIC_RESOLUTION)
            elif resolution == "bits":
                steps.append(2.0 * math.pi / 2 ** (act.encoder_bits if act is not None else 19))
            else:
                steps.append(math.radians(act.resolution_deg if act is not None else DEFAULT_RESOLUTION_DEG))
        return cls(
            resolution=np.array(steps),
            # a scalar or (n,), broadcast and checked by __post_init__
            noise_std=real_array(noise_std, "encoder noise_std"),
            rng=rng if rng is not None else np.random.default_rng(),
        )

    def _input(self, q_true: ArrayLike) -> Array:
        q = real_array(q_true, "encoder input")
        if q.ndim == 0 or q.shape[-1] != len(self.resolution):
            raise ConfigurationError(
                f"encoder input must have shape (..., {len(self.resolution)}), got {q.shape}"
            )
        return q

    def counts(self, q_true: ArrayLike) -> NDArray[np.int64]:
        """Integer encoder counts ``(..., n)`` of the true joint positions (noise included).

        Raises:
            ConfigurationError: ``q_true`` is not real numbers of shape ``(..., n)``, or a count
                is not finite or beyond the int64 range (a cast would make it ``INT64_MIN``).
        """
        q = self._input(q_true)
        if self._noisy:  # type: ignore[attr-defined]
            q = q + self.rng.standard_normal(q.shape) * self.noise_std
        c = np.rint(q / self.resolution)
        # 2**63 is exactly representable; every float below it in magnitude fits in an int64
        if not (np.abs(c) < 2.0**63).all():
            raise ConfigurationError("encoder input must be finite positions within the int64 count range")
        return c.astype(np.int64)

    def read(self, q_true: ArrayLike) -> Array:
        """Measured positions ``(..., n)``: the true ones plus noise, rounded to the resolution.

        Raises:
            ConfigurationError: ``q_true`` is not real numbers of shape ``(..., n)``.
        """
        n = len(self.resolution)
        if type(q_true) is np.ndarray and q_true.dtype == np.float64 and q_true.shape == (n,):
            # one reading of all joints (the 1 kHz loop's call): the compiled kernel, the same
            # arithmetic as below and the same draws from the generator
            noisy: bool = self._noisy  # type: ignore[attr-defined]
            noise = self.rng.standard_normal(out=self._noise) if noisy else q_true  # type: ignore[attr-defined]
            out = np.empty(n)
            compiled().quantise(q_true, noise, noisy, self._kernel_rows, out)  # type: ignore[attr-defined]
            return out
        q = self._input(q_true)
        if self._noisy:  # type: ignore[attr-defined]
            q = q + self.rng.standard_normal(q.shape) * self.noise_std
        return np.rint(q / self.resolution) * self.resolution  # type: ignore[no-any-return]
