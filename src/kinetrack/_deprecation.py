"""Old names kept for one release: a keyword renamed, a function moved. Each warns with
``DeprecationWarning`` naming the new spelling (numpy's and scikit-learn's practice)."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["config_from_settings", "moved", "renamed_keyword"]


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


def config_from_settings(cls: type, config: Any, settings: dict[str, Any], owner: str, renamed: dict[str, str] | None = None) -> Any:
    """The config of a stateful class: ``config`` (an instance of ``cls``, or None for the
    defaults), or, deprecated, one built from the flat keyword ``settings`` the class took
    before (``renamed`` maps an old keyword to its field's name), with a warning naming the new
    form. Both given is an error.

    Examples
    --------
    >>> import dataclasses, warnings
    >>> @dataclasses.dataclass(frozen=True)
    ... class C:
    ...     size: int = 1
    >>> config_from_settings(C, None, {}, "Thing")
    C(size=1)
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     config_from_settings(C, None, {"size": 3}, "Thing")
    C(size=3)
    >>> str(caught[0].message)
    'Thing(size=...) is deprecated: use Thing(C(size=...)); the old form goes in the next release'
    """
    if config is not None and not isinstance(config, cls):
        raise TypeError(f"config must be a {cls.__name__}; got {type(config).__name__}")
    if not settings:
        return cls() if config is None else config
    if config is not None:
        raise TypeError(f"{owner}() got a config and settings as keywords; give the config only")
    renamed = renamed or {}
    old = ", ".join(f"{k}=..." for k in settings)
    new = ", ".join(f"{renamed.get(k, k)}=..." for k in settings)
    warnings.warn(f"{owner}({old}) is deprecated: use {owner}({cls.__name__}({new})); the old form goes in the next release", DeprecationWarning, stacklevel=3)
    return cls(**{renamed.get(k, k): v for k, v in settings.items()})
