"""The connection-code protocol (paper section III-B, Fig. 8): syntax only.

Every connected module reports five digits: a three-digit module ID ``t``, the branch (tree) digit
``s`` and the offset digit ``d`` (1..4 for 0, 90, 180, 270 degrees; 0 for a base). A serial robot
is its codes joined by ``-``, base first; a tree is several such chains separated by ``;``.
Meaning (which module, which ports) needs a catalog and lives in :mod:`modman.assembly`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from modman.errors import CodeError

__all__ = ["ModuleCode", "format_chains", "parse_chains", "where"]

_FIVE = re.compile(r"^[0-9]{5}$")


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
        """Offset angle in radians, ``(d - 1) * 90`` degrees (0 for a base's ``d = 0``)."""
        return 0.0 if self.offset == 0 else (self.offset - 1) * math.pi / 2.0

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
