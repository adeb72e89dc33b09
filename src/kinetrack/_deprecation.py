"""Old names kept for one release: a keyword renamed, a function moved. Each warns with
``DeprecationWarning`` naming the new spelling (numpy's and scikit-learn's practice)."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["moved", "renamed_keyword"]


def renamed_keyword(function: str, old: str, new: str, old_value: Any, new_value: Any, default: Any) -> Any:
    """The value of a keyword argument renamed from ``old`` to ``new``: ``new_value`` unless
    only ``old`` was given (then with a warning); both given is an error.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     renamed_keyword("f", "iou", "min_iou", 0.3, 0.5, 0.5)
    0.3
    >>> str(caught[0].message)
    'f(iou=...) is deprecated: use f(min_iou=...); the old name goes in the next release'
    """
    if old_value is None:
        return new_value
    if new_value != default:
        raise TypeError(f"{function}() got both {old}= (deprecated) and {new}=; give {new}= only")
    warnings.warn(f"{function}({old}=...) is deprecated: use {function}({new}=...); the old name goes in the next release", DeprecationWarning, stacklevel=3)
    return old_value


def moved(old: str, new: str, target: Callable[[], Any]) -> Any:
    """``target()`` (the object at its new home), with a warning that ``old`` is now ``new``;
    for a module's ``__getattr__``."""
    warnings.warn(f"{old} is deprecated: use {new}; the old name goes in the next release", DeprecationWarning, stacklevel=3)
    return target()
