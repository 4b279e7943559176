"""The registry of controllers: factories by name, and the compositions ``NAME+WRAPPER``.

A factory is registered under a lower-case name (``register``); ``make("NAME", **params)``
calls it. A composition (``register_composition``) wraps any controller: the module that
defines the wrapper registers it (``controllers.gravity`` registers ``"gravity"``), so
``make("psd+gravity")`` is ``GravityCompensated(make("psd"))`` without this module importing
any controller.

Each controller has one name (the one tables, metrics and resolved scenario files show); a
factory may also be registered under aliases (``register("gpc-full", aliases=("gpc",))``) that
resolve to it. Names of installed plug-ins and ``"package.module:factory"`` are resolved by
``controllers.plugins``, on top of this registry.
"""

from __future__ import annotations

import difflib
from typing import Any, Callable

from sliding_star.controllers.api import Controller
from sliding_star.errors import ParameterError

__all__ = ["Factory", "aliases", "aliases_of", "available", "canonical", "factory", "is_registered", "make", "register",
           "register_composition", "split"]

Factory = Callable[..., Controller]
Wrapper = Callable[[Controller], Controller]
_REGISTRY: dict[str, Factory] = {}
_COMPOSITIONS: dict[str, Wrapper] = {}
_ALIASES: dict[str, str] = {}


def _check_name(name: str) -> None:
    if not name or "+" in name or name != name.lower():
        raise ParameterError(f"controller name must be lower case without '+', got {name!r}")


def register(name: str, aliases: tuple[str, ...] = ()) -> Callable[[Factory], Factory]:
    """Decorator registering a controller factory under ``name`` (lower case, no '+'), and
    under each of ``aliases`` (other names resolving to ``name``)."""
    for n in (name, *aliases):
        _check_name(n)

    def deco(factory: Factory) -> Factory:
        _REGISTRY[name] = factory
        for a in aliases:
            _ALIASES[a] = name
        return factory

    return deco


def register_composition(name: str, wrapper: Wrapper) -> Wrapper:
    """Register ``wrapper(controller) -> controller`` as the composition ``"NAME+name"``."""
    _check_name(name)
    _COMPOSITIONS[name] = wrapper
    return wrapper


def available() -> list[str]:
    """Names of the registered controllers (a '+gravity' suffix composes gravity compensation)."""
    return sorted(_REGISTRY)


def canonical(name: str) -> str:
    """The registered name of ``name`` if it is an alias, else ``name`` unchanged."""
    return _ALIASES.get(name, name)


def aliases_of(name: str) -> tuple[str, ...]:
    """The aliases registered for ``name``."""
    return tuple(sorted(a for a, n in _ALIASES.items() if n == name))


def aliases() -> list[str]:
    """Every registered alias."""
    return sorted(_ALIASES)


def is_registered(name: str) -> bool:
    """Whether ``name`` (without ``+``) is a registered name or alias."""
    return canonical(name) in _REGISTRY


def split(name: str) -> tuple[str, Wrapper | None]:
    """The registered base name and the composition's wrapper (None without '+')."""
    base, plus, extra = name.partition("+")
    if not plus:
        return base, None
    if extra not in _COMPOSITIONS:
        known = " or ".join(f"'NAME+{c}'" for c in sorted(_COMPOSITIONS)) or "none"
        raise ParameterError(f"unknown controller composition {name!r}: only {known} is defined")
    return base, _COMPOSITIONS[extra]


def factory(name: str) -> Factory:
    """The factory registered for ``name`` (the part before any ``+gravity``).

    Raises
    ------
    ParameterError
        Unknown name (with a did-you-mean) or an unknown composition.
    """
    if not isinstance(name, str):
        raise ParameterError(f"controller name must be a string such as 'gpc-full', got {name!r}")
    base = canonical(split(name)[0])
    if base not in _REGISTRY:
        close = difflib.get_close_matches(base, available(), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(f"unknown controller {base!r}{hint}; known: {', '.join(available())}")
    return _REGISTRY[base]


def make(name: str, **params: Any) -> Controller:
    """Make a controller by name.

    ``"NAME+gravity"`` wraps controller NAME with gravity compensation (``GravityCompensated``).

    Parameters
    ----------
    name : str
        Registered name, optionally with ``+gravity``.
    **params
        Parameters of the controller's factory.

    Raises
    ------
    ParameterError
        Unknown name (with a did-you-mean) or parameters the factory does not take.
    """
    make_one = factory(name)
    _, wrapper = split(name)
    try:
        ctrl = make_one(**params)
    except TypeError as exc:
        raise ParameterError(f"controller {name!r}: {exc}") from None
    return wrapper(ctrl) if wrapper is not None else ctrl
