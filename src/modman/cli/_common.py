"""Input parsing and output shared by the CLI commands (their options: :mod:`modman.cli._options`)."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman.assembly import Assembly, assemble
from modman.catalog import Catalog, load_catalog
from modman.errors import ConfigurationError, ModmanError
from modman.fileschema import open_file
from modman.model import Model, build_model

ASSEMBLY_SUFFIXES = (".json", ".yaml", ".yml")


def get_catalog(catalog_path: str | None) -> Catalog:
    """The catalog of ``--catalog`` (or the built-in one)."""
    return load_catalog(catalog_path)


def get_assembly(codes: str, catalog_path: str | None) -> Assembly:
    """Connection codes, or an assembly file when ``codes`` names one."""
    catalog = get_catalog(catalog_path)
    path = Path(codes)
    if codes.lower().endswith(ASSEMBLY_SUFFIXES):
        return Assembly.from_file(path, catalog)  # a missing or irregular file is named there
    return assemble(codes, catalog)


def get_model(codes: str, catalog_path: str | None, calibration_path: str | None = None) -> Model:
    """The model of ``CODES`` over ``--catalog``, with ``--calibration`` applied when given."""
    return build_model(get_assembly(codes, catalog_path), calibration=calibration_path)


def parse_floats(text: str, option: str) -> list[float]:
    """Comma-separated numbers; the error names the option and the position of a bad value."""
    items = [t.strip() for t in text.split(",")]
    if items == [""]:
        return []
    out = []
    for k, item in enumerate(items, start=1):
        try:
            value = float(item)
        except ValueError:
            raise ConfigurationError(f"{option}: value {k} ({item!r}) is not a number") from None
        if not math.isfinite(value):
            raise ConfigurationError(f"{option}: value {k} ({item!r}) is not a finite number")
        out.append(value)
    return out


def parse_q(text: str, model: Model, *, deg: bool = False, option: str = "--q") -> NDArray[np.float64]:
    """Joint values for ``model``: one per joint, radians or metres (degrees for revolute if deg)."""
    values = parse_floats(text, option)
    if len(values) != model.dof:
        raise ConfigurationError(
            f"{option}: expected {model.dof} joint values ({', '.join(model.joint_names) or 'none'}), "
            f"got {len(values)}"
        )
    q = np.array(values, dtype=np.float64)
    if deg:
        revolute = np.array([j.type == "revolute" for j in model.joints], dtype=bool)
        q[revolute] = np.deg2rad(q[revolute])
    return q


MAX_NPY_VALUES = 20_000_000
"""The most values an input ``.npy`` may hold (160 MB of float64): checked from its header before
the data is read, so a 129-byte file that claims 6e11 values is refused at once."""


def load_npy(path: str, option: str) -> NDArray[Any]:
    """Load an ``.npy`` file of real numbers; any problem is a one-line :class:`ModmanError`.

    The header is read first: the dtype must be a plain integer or floating type, the size at
    most :data:`MAX_NPY_VALUES`, and the file long enough for what the header claims.
    """
    from numpy.lib import format as npy_format

    # a FIFO or a device is refused before it is opened; an OS error is one line naming the option
    with open_file(path, f"{option}: file", error=ConfigurationError) as f:
        try:
            version = npy_format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = npy_format.read_array_header_1_0(f)
            else:
                shape, fortran, dtype = npy_format.read_array_header_2_0(f)
        except (ValueError, EOFError, SyntaxError) as exc:
            raise ConfigurationError(f"{option}: {path!r} is not a readable .npy array ({exc})") from None
        if dtype.kind not in "iuf" or dtype.hasobject:
            raise ConfigurationError(f"{option}: {path!r} holds {dtype} values, expected real numbers")
        count = math.prod(shape)
        if count > MAX_NPY_VALUES:
            raise ConfigurationError(
                f"{option}: {path!r} claims {count:,} values, more than the {MAX_NPY_VALUES:,} "
                "an input array may hold"
            )
        data_bytes = os.fstat(f.fileno()).st_size - f.tell()
        if data_bytes < count * dtype.itemsize:
            raise ConfigurationError(
                f"{option}: {path!r} is truncated: its header claims {count:,} values of {dtype}, "
                f"the file holds {max(data_bytes, 0):,} bytes of data"
            )
        arr = np.fromfile(f, dtype=dtype, count=count).reshape(shape, order="F" if fortran else "C")
    return arr


def load_q_batch(path: str, model: Model, *, deg: bool = False) -> NDArray[np.float64]:
    """A ``(B, n)`` batch of joint values from ``--q-file``."""
    arr = load_npy(path, "--q-file")
    if arr.ndim != 2 or arr.shape[1] != model.dof:
        raise ConfigurationError(
            f"--q-file: {path!r} must hold an array of shape (B, {model.dof}), got shape {arr.shape}"
        )
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ConfigurationError(f"--q-file: {path!r} holds {arr.dtype} values, expected real numbers")
    q = arr.astype(np.float64)
    if not np.isfinite(q).all():
        raise ConfigurationError(f"--q-file: {path!r} contains NaN or infinite values")
    if deg:
        revolute = np.array([j.type == "revolute" for j in model.joints], dtype=bool)
        q[:, revolute] = np.deg2rad(q[:, revolute])
    return q


def save_npy(path: str, arr: NDArray[Any], option: str = "--out") -> None:
    """Save an array to exactly ``path``, which must end in ``.npy`` (numpy would otherwise append
    it and write another file than the one named); an unwritable path is a :class:`ModmanError`."""
    if not path.lower().endswith(".npy"):
        raise ConfigurationError(f"{option}: {path!r} must end in .npy (the file written is .npy)")
    try:
        with open(path, "wb") as f:
            np.save(f, arr)
    except OSError as exc:
        raise ModmanError(f"{option}: cannot write {path!r}: {exc.strerror or exc}") from None


def rich_console() -> Any:
    """The rich console for human-readable output on stdout.

    rich falls back to 80 columns when stdout is not a terminal, which wraps every table; piped
    output gets 120.
    """
    from rich.console import Console

    return Console(highlight=False, width=None if sys.stdout.isatty() else 120)


def strict_json(doc: Any) -> Any:
    """``doc`` with every NaN or infinite float replaced by ``null``, and, when there was one, a
    top-level ``"non_finite"`` list of where (JSON has no NaN or Infinity: strict parsers refuse
    them). Inputs are bounded so that results stay finite; this is the last guard."""
    where: list[str] = []

    def walk(x: Any, at: str) -> Any:
        if isinstance(x, float):
            if math.isfinite(x):
                return x
            where.append(at)
            return None
        if isinstance(x, dict):
            return {k: walk(v, f"{at}.{k}") for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [walk(v, f"{at}[{i}]") for i, v in enumerate(x)]
        return x

    out = walk(doc, "$")
    if where and isinstance(out, dict):
        out["non_finite"] = where[:100]
    return out


def emit_json(doc: Any) -> None:
    """Print one strict JSON document on stdout (see :func:`strict_json`)."""
    try:
        text = json.dumps(doc, allow_nan=False)
    except ValueError:  # a non-finite float somewhere: null it and say where
        text = json.dumps(strict_json(doc), allow_nan=False)
    sys.stdout.write(text + "\n")


def matrix(a: NDArray[np.float64]) -> list[Any]:
    """A numpy array as row-major nested lists of Python floats."""
    return np.asarray(a, dtype=np.float64).tolist()  # type: ignore[no-any-return]
