"""Read-only attributes declared in one line each: :class:`Attribute`.

Where a class has several read-only values that each come from one expression (a private field,
a column of an output array), one line each says that, where a property takes four::

    class Ticker:
        period = Attribute[float](lambda self: self._period, "Seconds between ticks.")
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Generic, TypeVar, overload

__all__ = ["Attribute"]

T = TypeVar("T")


class Attribute(property, Generic[T]):
    """A read-only attribute whose value is ``get(obj)``; on the class, the descriptor itself.

    A :class:`property` (its C ``__get__``, its "has no setter" refusal of an assignment, its
    ``help``), typed: ``Attribute[float](get, doc)`` reads as a ``float`` on an instance.

    Args:
        get: Computes the value from the instance.
        doc: The attribute's docstring (shown by ``help`` and the API docs).
    """

    def __init__(self, get: Callable[[Any], T], doc: str) -> None:
        super().__init__(get, None, None, doc)
        # a property subclass's own docstring would shadow the one given (CPython 3.11 keeps it)
        self.__doc__ = doc

    if TYPE_CHECKING:  # the types of the inherited __get__

        @overload  # type: ignore[override]
        def __get__(self, obj: None, owner: type | None = None) -> Attribute[T]: ...

        @overload
        def __get__(self, obj: object, owner: type | None = None) -> T: ...

        def __get__(self, obj: object | None, owner: type | None = None) -> T | Attribute[T]: ...
