"""The connection-code protocol (paper section III-B, Fig. 8): syntax only.

Every connected module reports five digits: a three-digit module ID ``t``, the branch (tree) digit
``s`` and the offset digit ``d`` (1..4 for 0, 90, 180, 270 degrees; 0 for a base). A serial robot
is its codes joined by ``-``, base first; a tree is several such chains separated by ``;``.
Meaning (which module, which ports) needs a catalog and lives in :mod:`modman.assembly`.

Provenance: the five digits and their order (ID, tree ID, offset angle) are the paper's
(section III-B, Fig. 8); how the fifth digit codes the angle is **our choice**: the paper says the
connector locks every 90 degrees and that the digit is the offset angle, not which digit is which
angle. We read ``d = 1..4`` as ``(d - 1) * 90`` degrees and ``d = 0`` as "no offset" (the base),
which Fig. 8's example (``00010-21114-00212-...``) is consistent with but does not fix. The mapping
is :data:`OFFSET_DEGREES` (with :func:`offset_digit`, :func:`offset_degrees`) and
:attr:`ModuleCode.phi`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from modman.errors import CodeError

__all__ = [
    "MAX_CODE_ENTRIES",
    "MAX_MODULES",
    "OFFSET_DEGREES",
    "ModuleCode",
    "format_chains",
    "offset_degrees",
    "offset_digit",
    "parse_chains",
    "where",
]

_FIVE = re.compile(r"^[0-9]{5}$")

MAX_MODULES = 256
"""Most module instances in one assembly (our bound; the paper's connector carries up to 7 joints,
its arms have 7 to 15 modules). Every reader and writer of codes, assembly files and the bus
enforces it, so whatever modman writes it reads, recursive walks stay far from Python's recursion
limit, and building a model stays a matter of milliseconds."""
MAX_CODE_ENTRIES = 4 * MAX_MODULES
"""Most five-digit entries in one code string: chains repeat their shared prefix, so a tree of
:data:`MAX_MODULES` modules may take more entries than it has modules."""

OFFSET_DEGREES = (0, 90, 180, 270)
"""The offset angle of digit ``d = 1..4`` is ``OFFSET_DEGREES[d - 1]`` (our mapping, see above).
The connector mates at these four angles (section II-A); files and the bus give the angle."""


def offset_digit(degrees: int) -> int:
    """The offset digit ``d`` (1..4) of an angle in :data:`OFFSET_DEGREES`."""
    return OFFSET_DEGREES.index(degrees) + 1


def offset_degrees(digit: int) -> int:
    """The angle (degrees) of offset digit ``d`` (1..4)."""
    return OFFSET_DEGREES[digit - 1]


@dataclass(frozen=True, slots=True)
class ModuleCode:
    """One module's five-digit connection code.

    Attributes:
        module_id: Three-digit module ID ``t``.
        branch: Branch digit ``s`` (0..9).
        offset: Offset digit ``d`` (0..9 as typed; 1..4 are valid after the base, 0 for the base).
    """

    module_id: str
    branch: int
    offset: int

    def __str__(self) -> str:
        return f"{self.module_id}{self.branch}{self.offset}"

    @property
    def phi(self) -> float:
        """Offset angle in radians, ``(d - 1) * 90`` degrees (0 for a base's ``d = 0``).

        Our mapping of the digit to the angle; the paper does not give one (module docstring).
        """
        return 0.0 if self.offset == 0 else math.radians(offset_degrees(self.offset))

    @classmethod
    def parse(cls, text: str, *, chain: int = 0, position: int = 0) -> ModuleCode:
        """Parse five digits; ``chain`` and ``position`` (0-based) only name the place in errors."""
        token = text.strip()
        if not _FIVE.match(token):
            problem = (
                f"has {len(token)} characters"
                if (token.isascii() and token.isdigit()) or not token
                else "contains characters other than digits 0-9"
            )
            raise CodeError(
                f"{where(chain, position, token)}: a module code is five digits, this one {problem}"
            )
        return cls(module_id=token[:3], branch=int(token[3]), offset=int(token[4]))


def where(chain: int, position: int, code: ModuleCode | str | None = None) -> str:
    """Human-readable place of a code, 1-based: ``chain 1, module 3 ('00212')``."""
    text = f"chain {chain + 1}, module {position + 1}"
    return f"{text} ({str(code)!r})" if code is not None else text


def parse_chains(text: str) -> tuple[tuple[ModuleCode, ...], ...]:
    """Split a code string into chains of :class:`ModuleCode`, keeping the typed order.

    Raises:
        CodeError: Empty input, an empty chain or module, or a code that is not five digits.
    """
    if not isinstance(text, str):
        raise CodeError(f"connection codes must be a string, got {type(text).__name__}")
    if not text.strip():
        raise CodeError("empty connection code string")
    entries = text.count("-") + text.count(";") + 1  # counted before any parsing: bounded work
    if entries > MAX_CODE_ENTRIES:
        raise CodeError(
            f"connection codes hold {entries:,} entries, more than the {MAX_CODE_ENTRIES:,} a code string "
            f"may hold (an assembly has at most {MAX_MODULES} modules)"
        )
    chains = []
    for c, chain_text in enumerate(text.split(";")):
        if not chain_text.strip():
            raise CodeError(f"chain {c + 1} is empty (two ';' in a row, or a ';' at an end)")
        tokens = chain_text.split("-")
        chains.append(tuple(ModuleCode.parse(tok, chain=c, position=p) for p, tok in enumerate(tokens)))
    return tuple(chains)


def format_chains(chains: Iterable[Sequence[ModuleCode]]) -> str:
    """Join chains of codes: ``-`` within a chain, ``;`` between chains."""
    return ";".join("-".join(str(code) for code in chain) for chain in chains)
