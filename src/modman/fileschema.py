"""Declarative file schemas: each file format is a tree of :mod:`msgspec` structs.

Every file reader of modman follows one pattern::

    class Goal(Schema, frozen=True):  # frozen again: mypy reads each class's own options
        label: ClassVar[tuple[str, ...]] = ("goal {name!r}", "goal {index}")  # how errors name it
        name: Name
        xyz: Vec3
        tol: Positive = 1e-3

    class TaskFile(Schema, frozen=True):
        schema: Literal["modman-task/1"]
        goals: NonEmpty[list[Goal]]

    task = convert(read_yaml(text, path.name), TaskFile, path.name, error=TaskError)

The struct says which keys exist, which are required, their types and ranges; msgspec checks
them in one pass, and :func:`convert` turns its first complaint into one line that names the file,
the place and the key, in modman's words: ``task.yaml, goal 'pick': 'tol' must be a positive
number, got -1``. Rules that tie fields together go in the struct's ``__post_init__``, raising
``ValueError`` with the message (the place is added; it must not start with ``Expected`` or
``Object``, which are msgspec's own). Mappings whose keys are names (module IDs, link names) are
converted value by value, so that the message names the key. With defaults before required
fields, a struct must list its required fields first. Examples: :mod:`modman.catalog.loader`,
:mod:`modman.assembly`.

Why msgspec rather than pydantic v2: both are declarative and fast, but importing msgspec costs
the CLI about 20 ms, pydantic (``BaseModel``) about 150 ms, on a ``modman codes`` start-up of
300-650 ms (measured in the same process, after what ``modman codes`` imports anyway: median of
15 runs each), and msgspec's frozen structs match the frozen dataclasses of the rest of the code.

Number rules are those of :mod:`modman.validate`: ``int``, ``float`` and numpy's integer and
floating scalars are numbers (:func:`plain` turns numpy scalars into Python ones first); bools,
text, NaN, infinities and integers beyond the float range are not. Integers are ``int`` (and numpy
integers), never floats or bools.
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Annotated, Any, BinaryIO, ClassVar, TypeVar

import msgspec
import numpy as np

from modman.errors import ModmanError, one_of
from modman.validate import shown

__all__ = [
    "ID_PATTERN",
    "MAX_FILE_BYTES",
    "NAME_PATTERN",
    "Finite",
    "Fraction",
    "Index",
    "Integer",
    "ModuleId",
    "Name",
    "NonEmpty",
    "NonNegative",
    "Positive",
    "Schema",
    "Vec3",
    "convert",
    "open_file",
    "plain",
    "read_text",
]

T = TypeVar("T")
E = TypeVar("E", bound=ModmanError)

_BIG = 1.7976931348623157e308  # the largest float: the bounds refuse NaN, inf and huge integers
Finite = Annotated[float, msgspec.Meta(ge=-_BIG, le=_BIG)]
"""A finite number."""
Positive = Annotated[float, msgspec.Meta(gt=0.0, le=_BIG)]
"""A finite number > 0."""
NonNegative = Annotated[float, msgspec.Meta(ge=0.0, le=_BIG)]
"""A finite number >= 0."""
Fraction = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
"""A number in [0, 1]."""
_INT64 = 2**63 - 1  # the bounds refuse 400-digit integers (msgspec takes any Python int)
Integer = Annotated[int, msgspec.Meta(ge=-_INT64 - 1, le=_INT64)]
"""An integer (not a bool, not a float such as ``3.0``)."""
Index = Annotated[int, msgspec.Meta(ge=0, le=_INT64)]
"""An integer >= 0: an index into a list (a port, an instance)."""
Vec3 = tuple[Finite, Finite, Finite]
"""Three finite numbers, given as a list."""
NAME_PATTERN = r"^[A-Za-z0-9_.\-]+$"
Name = Annotated[str, msgspec.Meta(pattern=NAME_PATTERN)]
"""A non-empty name of letters, digits, ``_``, ``-`` or ``.``."""
ID_PATTERN = r"^[0-9]{3}$"
ModuleId = Annotated[str, msgspec.Meta(pattern=ID_PATTERN)]
"""A catalog module ID: three digits, as text."""
NonEmpty = Annotated[T, msgspec.Meta(min_length=1)]
"""A list (or mapping) with at least one item."""

_PATTERN_TEXT = {
    NAME_PATTERN: "a non-empty name of letters, digits, '_', '-' or '.'",
    ID_PATTERN: 'a quoted three-digit module ID such as "002"',
}
"""How a message describes a string pattern; add a pattern here when a schema uses a new one."""


class Schema(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Base of every file schema: immutable, unknown keys refused (required fields come first).

    ``label`` names an item of a list in error messages: templates formatted with the item's
    ``index`` (0-based) and its keys, the first that formats is used (``"joint {name!r}"`` needs
    a text ``name``; ``"joint {index}"`` always works).
    """

    label: ClassVar[tuple[str, ...]] = ("item {index}",)


MAX_FILE_BYTES = 16 << 20
"""Largest input file (catalog, assembly, task, waypoints) modman reads: 16 MiB, our bound (the
built-in catalog is 12 kB). Checked before reading, so ``--catalog /dev/zero`` is refused at once."""


@contextmanager
def open_file(path: str | os.PathLike[str], what: str, *, error: type[E]) -> Iterator[BinaryIO]:
    """The regular file ``path`` opened for binary reading (the arguments as in :func:`read_text`;
    ``what`` such as ``"--q-file: file"``).

    Raises:
        error: One line naming ``what`` and the path: the file does not exist or is not a regular
            file (a directory, a device, a FIFO: refused before it is opened), or an OS error while
            opening it or, inside the ``with`` block, reading it.
    """
    name = repr(str(path))
    try:
        info = os.stat(path)  # before open(): opening a FIFO would wait for a writer
        if not stat.S_ISREG(info.st_mode):
            raise error(f"cannot read {what} {name}: not a regular file")
        with open(path, "rb") as f:
            yield f
    except FileNotFoundError:
        raise error(f"{what} {name} does not exist") from None
    except OSError as exc:  # a directory is refused by the mode test above, not here
        raise error(f"cannot read {what} {name}: {exc.strerror or exc}") from None


def read_text(path: str | os.PathLike[str], what: str, *, error: type[E]) -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_FILE_BYTES`.

    Args:
        path: The file.
        what: What it is, for the message (``"catalog"``, ``"assembly file"``).
        error: The exception class to raise.

    Raises:
        error: The file does not exist, is not a regular file (a directory, a device such as
            ``/dev/zero``, a FIFO), is larger than the bound, or is not UTF-8 text.
    """
    name = repr(str(path))
    with open_file(path, what, error=error) as f:
        size = os.fstat(f.fileno()).st_size
        if size > MAX_FILE_BYTES:
            raise error(f"{what} {name} has {size:,} bytes, more than the {MAX_FILE_BYTES:,} read")
        data = f.read(MAX_FILE_BYTES + 1)  # the size a file reports may lie (/proc)
    if len(data) > MAX_FILE_BYTES:
        raise error(f"{what} {name} is larger than the {MAX_FILE_BYTES:,} bytes read")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"cannot read {what} {name}: not UTF-8 text (byte {exc.start})") from None


def plain(value: Any) -> Any:
    """``value`` with numpy scalars as Python ones (bools stay bools), through lists and mappings."""
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value


def convert(data: Any, schema: type[T], where: str, *, error: type[E]) -> T:
    """``data`` (as read from a file) checked against ``schema`` and converted to it.

    Args:
        data: Parsed YAML or JSON: mappings, lists, numbers, text.
        schema: A :class:`Schema` subclass (or any type msgspec converts to).
        where: The place of ``data`` for messages (``"task.yaml"``, ``"catalog.yaml, module '211'"``).
        error: The exception class to raise.

    Raises:
        ModmanError: (the ``error`` class) the first problem msgspec finds, as one line naming
            ``where``, the place inside and the key.
    """
    data = plain(data)
    try:
        return msgspec.convert(data, type=schema, strict=True)
    except msgspec.ValidationError as exc:
        raise error(_message(str(exc), data, schema, where)) from None


# --- error messages --------------------------------------------------------------------------

_TOKEN = re.compile(r"\.([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]|\[\.\.\.\]")
_STRUCTURAL = (
    "Expected ",
    "Number out of range",
    "Invalid enum value",
    "Invalid value",
)


def _message(text: str, data: Any, schema: type, where: str) -> str:
    problem, _, at = text.partition(" - at `")
    at = at.rstrip("`")
    if at.startswith("key` in `"):  # a mapping key of the wrong type
        at, key_problem = at[len("key` in `") :], True
    else:
        key_problem = False
    info: Any = msgspec.inspect.type_info(schema)
    parts: list[str] = []
    key: str | None = None
    value: Any = data
    tokens = [m.group(1) or m.group(2) or "..." for m in _TOKEN.finditer(at[1:] if at else "")]
    for n, token in enumerate(tokens):
        last = n == len(tokens) - 1
        info = _unwrap(info, value)
        if token.isdigit() and isinstance(info, msgspec.inspect.ListType | msgspec.inspect.TupleType):
            i = int(token)
            item = info.item_type if isinstance(info, msgspec.inspect.ListType) else info.item_types[i]
            value = value[i] if isinstance(value, list) and i < len(value) else None
            struct = _unwrap(item, value)
            tagged = _tagged(struct)
            if isinstance(struct, msgspec.inspect.StructType) or tagged:
                parts.append(_label(tagged[0].cls if tagged else struct.cls, i, value))
                key = None  # the item names the place: "joint 'q'", not "joints"
            elif key is not None and not last:
                key = f"{key}[{i}]"
            info = item
        elif token == "...":
            parts.append(f"{key} entry" if key else "entry")
            info = info.value_type if isinstance(info, msgspec.inspect.DictType) else info
            value = None
        elif _tagged(info) and token == _tagged(info)[0].tag_field:  # a tag no struct has
            value = value.get(token) if isinstance(value, Mapping) else None
            return _join(where, parts, f"{token!r} {shown(value)} is not {one_of(_tags(info))}")
        elif isinstance(info, msgspec.inspect.StructType):
            if key is not None:
                parts.append(key)
            field = next((f for f in info.fields if f.encode_name == token or f.name == token), None)
            key = field.encode_name if field is not None else token
            value = value.get(key) if isinstance(value, Mapping) else None
            if field is None:  # the tag of a tagged union ('type')
                tags = _tags(info)
                return _join(where, parts, f"{key!r} {shown(value)} is not {one_of(tags)}")
            info = field.type
    if key_problem:
        return _join(
            where,
            [*parts, *([key] if key else [])],
            "a key is not text (quote keys that YAML reads as numbers, e.g. 002, or as true/false)",
        )
    if not problem.startswith(_STRUCTURAL) and not problem.startswith("Object "):
        # a rule of a __post_init__: its message, at the struct it checks
        return _join(where, [*parts, *([key] if key else [])], problem)
    m = re.match(r"Object missing required field `(.+)`", problem)
    if m:
        return _join(where, [*parts, *([key] if key else [])], f"missing key {m.group(1)!r}")
    m = re.match(r"Object contains unknown field `(.+)`", problem)
    if m:
        struct = _unwrap(info, value)
        valid = [f.encode_name for f in struct.fields] if hasattr(struct, "fields") else []
        return _join(where, [*parts, *([key] if key else [])], f"unknown key {m.group(1)!r}, {one_of(valid)}")
    leaf = _unwrap(info, value)
    if isinstance(leaf, msgspec.inspect.LiteralType) and key is not None:
        return _join(where, parts, f"{key!r} {shown(value)} is not {one_of(map(str, leaf.values))}")
    said = f"{key!r} must be" if key is not None else "must be"
    return _join(where, parts, f"{said} {_describe(info)}, got {shown(value, 80)}")


def _join(where: str, parts: list[str], problem: str) -> str:
    return f"{', '.join([where, *parts])}: {problem}"


def _label(cls: type, index: int, value: Any) -> str:
    """The first of ``cls.label``'s templates whose keys the item has as text, formatted."""
    fields = value if isinstance(value, Mapping) else {}
    for template in getattr(cls, "label", ()):
        names = [name for name in re.findall(r"\{(\w+)", template) if name != "index"]
        if all(isinstance(fields.get(name), str) for name in names):
            return str(template.format(index=index, **{name: fields[name] for name in names}))
    return f"item {index}"


def _unwrap(info: Any, value: Any) -> Any:
    """The member of a union that ``value`` is meant for (None dropped; a tagged struct by tag)."""
    while isinstance(info, msgspec.inspect.UnionType):
        options = [t for t in info.types if not isinstance(t, msgspec.inspect.NoneType)]
        structs = [t for t in options if isinstance(t, msgspec.inspect.StructType) and t.tag_field]
        if structs and isinstance(value, Mapping):
            tag = value.get(structs[0].tag_field)
            match = [t for t in structs if t.tag == tag]
            if match:
                return match[0]
        if len(options) != 1:
            return info
        info = options[0]
    return info


def _tagged(info: Any) -> list[Any]:
    """The tagged structs of a union (``[]`` for anything else)."""
    types = info.types if isinstance(info, msgspec.inspect.UnionType) else ()
    return [t for t in types if isinstance(t, msgspec.inspect.StructType) and t.tag_field]


def _tags(info: Any) -> list[str]:
    return [str(t.tag) for t in getattr(info, "types", [info]) if getattr(t, "tag", None) is not None]


def _describe(info: Any) -> str:
    """What a value of type ``info`` must be, in words."""
    ins = msgspec.inspect
    if isinstance(info, ins.UnionType):
        options = [t for t in info.types if not isinstance(t, ins.NoneType)]
        tagged = [t for t in options if isinstance(t, ins.StructType) and t.tag_field]
        if tagged and len(tagged) == len(options):
            return f"a mapping with '{tagged[0].tag_field}' {one_of(_tags(info))}"
        return " or ".join(_describe(t) for t in options)
    if isinstance(info, ins.FloatType | ins.IntType):
        kind = "number" if isinstance(info, ins.FloatType) else "integer"
        low = info.gt if info.gt is not None else info.ge
        high = info.lt if info.lt is not None else info.le
        edge = _BIG if kind == "number" else _INT64  # bounds that only refuse huge values
        low = None if low is not None and low <= -edge else low
        high = None if high is not None and high >= edge else high
        if low == 0 and high is None:
            return f"a {'positive' if info.gt is not None else 'non-negative'} {kind}"
        article = "a" if kind == "number" else "an"
        if low is not None and high is not None:
            return f"{article} {kind} in {'(' if info.gt is not None else '['}{low:g}, {high:g}]"
        if low is not None:
            return f"{article} {kind} {'>' if info.gt is not None else '>='} {low:g}"
        if high is not None:
            return f"{article} {kind} <= {high:g}"
        return "a finite number" if kind == "number" else "an integer"
    if isinstance(info, ins.StrType):
        return _PATTERN_TEXT.get(info.pattern or "", "text")
    if isinstance(info, ins.BoolType):
        return "true or false"
    if isinstance(info, ins.LiteralType):
        return one_of(map(str, info.values))
    if isinstance(info, ins.TupleType):
        numbers = all(isinstance(t, ins.FloatType | ins.IntType) for t in info.item_types)
        return f"a list of {len(info.item_types)} {'numbers' if numbers else 'values'}"
    if isinstance(info, ins.ListType):
        what = "a non-empty list" if info.min_length else "a list"
        item = info.item_type
        if isinstance(item, ins.StrType) and item.pattern in _PATTERN_TEXT:
            return f"{what} of names"
        if isinstance(item, ins.IntType):
            return f"{what} of integers"
        if isinstance(item, ins.FloatType):
            return f"{what} of numbers"
        return what
    if isinstance(info, ins.StructType):
        return f"a mapping with keys {', '.join(f.encode_name for f in info.fields)}"
    if isinstance(info, ins.DictType):
        return "a non-empty mapping" if info.min_length else "a mapping"
    return "valid"
