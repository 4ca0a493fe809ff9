"""Names -> laws, scenarios and plants, filled through entry points.

Every name the command line, a scenario or a study accepts is looked up here. The built-in
laws, scenarios and plants are registered exactly as a researcher's own package registers
its own, in its ``pyproject.toml``:

.. code-block:: toml

    [project.entry-points."wmm.controllers"]
    impedance = "mylab.laws:Impedance"

Besides a registered name, ``module:attribute`` names any object that imports (``wmm
simulate --controller mylab.laws:Impedance``); :func:`register` adds one for the running
process (a notebook, a test). Lookups import nothing until a name is asked for, so ``wmm``
never imports ``controllers``: it finds them by name.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from wmm.exceptions import InvalidArgumentError

#: The kinds of things registered, and the entry-point group of each.
GROUPS = {"controllers": "wmm.controllers", "scenarios": "wmm.scenarios",
          "plants": "wmm.plants"}
_WHAT = {"controllers": "controller", "scenarios": "scenario", "plants": "plant"}
_REFERENCE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")

_registered: dict[str, dict[str, Any]] = {kind: {} for kind in GROUPS}
_loaded: dict[tuple[str, str], Any] = {}


class RegistryError(InvalidArgumentError):
    """A name that is not registered, or a ``module:attr`` that does not import."""


def _group(kind: str) -> str:
    try:
        return GROUPS[kind]
    except KeyError:
        raise InvalidArgumentError(f"kind: expected one of {sorted(GROUPS)}, got "
                                   f"{kind!r}") from None


def _entry_points(kind: str) -> dict[str, EntryPoint]:
    return {ep.name: ep for ep in entry_points(group=_group(kind))}


def names(kind: str) -> list[str]:
    """The registered names of ``kind`` (``"controllers"``, ``"scenarios"``, ``"plants"``).

    Entry points first, in the order their packages declare them, then those added with
    :func:`register`.
    """
    return list(dict.fromkeys([*_entry_points(kind), *_registered[kind]]))


def is_reference(name: str) -> bool:
    """Whether ``name`` has the ``module:attribute`` form."""
    return isinstance(name, str) and bool(_REFERENCE.match(name))


def register(kind: str, name: str, obj: Any) -> None:
    """Register ``obj`` as ``name`` of ``kind`` for this process (it shadows an entry point).

    Raises:
        InvalidArgumentError: An unknown kind, or a name that is empty or has a colon.
    """
    _group(kind)
    if not isinstance(name, str) or not name or ":" in name:
        raise InvalidArgumentError(f"name: expected a non-empty name without ':', got "
                                   f"{name!r}")
    _registered[kind][name] = obj
    _loaded.pop((kind, name), None)


def unregister(kind: str, name: str) -> None:
    """Remove a name added with :func:`register` (entry points stay)."""
    _group(kind)
    _registered[kind].pop(name, None)
    _loaded.pop((kind, name), None)


def load_reference(reference: str, what: str = "object") -> Any:
    """Import ``module:attribute`` (the attribute may be dotted) and return it.

    Raises:
        RegistryError: One line naming the module, the attribute and the error.
    """
    module_name, _, attribute = reference.partition(":")
    try:
        value: Any = importlib.import_module(module_name)
    except Exception as exc:  # an ImportError, or any error the module raises
        raise RegistryError(f"{what} {reference!r}: module {module_name!r} (for attribute "
                            f"{attribute!r}) does not import: {_one_line(exc)}") from exc
    for part in attribute.split("."):
        try:
            value = getattr(value, part)
        except AttributeError:
            raise RegistryError(f"{what} {reference!r}: module {module_name!r} has no "
                                f"attribute {attribute!r}") from None
    return value


def _one_line(exc: BaseException) -> str:
    """``Type: message``, on one line (a multi-line message keeps its first line)."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def get(kind: str, name: str, check: Callable[[Any], str | None] | None = None) -> Any:
    """Return what ``name`` names: a registered name or a ``module:attribute``.

    Args:
        kind: ``"controllers"``, ``"scenarios"`` or ``"plants"``.
        name: A registered name, or ``module:attribute``.
        check: Says why a loaded object does not qualify (None when it does).

    Raises:
        RegistryError: An unknown name (the known ones listed), an entry point or a
            reference that does not import, or an object ``check`` refuses.
    """
    what = _WHAT.get(kind, kind)
    key = (kind, name)
    if key in _loaded:
        return _loaded[key]
    _group(kind)
    if name in _registered[kind]:
        value = _registered[kind][name]
    elif is_reference(name):
        value = load_reference(name, what)
    else:
        point = _entry_points(kind).get(name) if isinstance(name, str) else None
        if point is None:
            raise RegistryError(f"unknown {name!r}: no {what} is registered under that name; "
                                f"known: {', '.join(names(kind))} (or name one as "
                                "module:attribute)")
        try:
            value = point.load()
        except Exception as exc:
            module_name, _, attribute = point.value.partition(":")
            raise RegistryError(f"{what} {name!r}: its entry point {point.value!r} (module "
                                f"{module_name.strip()!r}, attribute {attribute.strip()!r}) "
                                f"does not load: {_one_line(exc)}") from exc
    why = check(value) if check is not None else None
    if why:
        raise RegistryError(f"{what} {name!r}: {why}")
    _loaded[key] = value
    return value


__all__ = ["GROUPS", "RegistryError", "get", "is_reference", "load_reference", "names",
           "register", "unregister"]
