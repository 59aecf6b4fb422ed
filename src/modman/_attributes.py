"""Read-only array attributes declared in one line each (the controller's and the actuators' arrays)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, overload

from modman.typing import Array


class ArrayAttribute:
    """A read-only attribute whose value is ``get(obj)``; on the class, the descriptor itself.

    Where a class has many arrays that differ only by which one they read, one line each says
    that, where a property takes four.

    Args:
        get: Computes the value from the instance.
        doc: The attribute's docstring (shown by ``help`` and the API docs).
    """

    def __init__(self, get: Callable[[Any], Array], doc: str) -> None:
        self.get = get
        self.__doc__ = doc

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> ArrayAttribute: ...

    @overload
    def __get__(self, obj: object, owner: type | None = None) -> Array: ...

    def __get__(self, obj: object | None, owner: type | None = None) -> Array | ArrayAttribute:
        if obj is None:  # looked up on the class: the descriptor, so help() sees the docstring
            return self
        return self.get(obj)
