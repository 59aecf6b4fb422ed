"""Read-only attributes declared in one line each: :class:`Attribute`.

Where a class has several read-only values that each come from one expression (a private field,
a column of an output array), one line each says that, where a property takes four::

    class Ticker:
        period = Attribute[float](lambda self: self._period, "Seconds between ticks.")
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar, overload

__all__ = ["Attribute"]

T = TypeVar("T")


class Attribute(Generic[T]):
    """A read-only attribute whose value is ``get(obj)``; on the class, the descriptor itself.

    Args:
        get: Computes the value from the instance.
        doc: The attribute's docstring (shown by ``help`` and the API docs).
    """

    def __init__(self, get: Callable[[Any], T], doc: str) -> None:
        self.get = get
        self.__doc__ = doc
        self.name = "attribute"

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> Attribute[T]: ...

    @overload
    def __get__(self, obj: object, owner: type | None = None) -> T: ...

    def __get__(self, obj: object | None, owner: type | None = None) -> T | Attribute[T]:
        if obj is None:  # looked up on the class: the descriptor, so help() sees the docstring
            return self
        return self.get(obj)

    def __set__(self, obj: object, value: object) -> None:
        # a data descriptor, as a property: assigning to it is refused, not shadowed
        raise AttributeError(f"{type(obj).__name__}.{self.name} is read-only")
