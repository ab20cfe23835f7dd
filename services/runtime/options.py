"""Typed service options: declared once as a frozen dataclass, resolved once, read as fields.

A service declares::

    @dataclasses.dataclass(frozen=True)
    class Options:
        threshold: float = 0.5          # what it means, with its unit
        cameras: list | None = None

        def __post_init__(self):        # optional: cross-field checks, raise ConfigError
            ...

    OPTIONS = Options

The runtime merges the defaults, the graph's ``options:`` (config/pipeline.yaml) and the command
line's ``--set service.key=value`` in that order (:func:`resolve`), refuses unknown keys, converts
each value to its field's type (``"0.5"`` → 0.5 for a float, ``"true"`` → True for a bool, an int
for a float) and hands the service one frozen instance as ``ctx.options``.  Nothing casts an option
at its use site.  :func:`parse_assignments` is the one parser of ``KEY=VALUE`` text (``--set``,
``--option`` and the benches' flags).
"""
from __future__ import annotations

import dataclasses
import json
import types
import typing
from typing import Any

import yaml

from .errors import ConfigError

_NONE_WORDS = ("none", "null", "~", "")


def is_options_class(spec: Any) -> bool:
    """True when ``spec`` is a dataclass type usable as a service's ``OPTIONS``."""
    return isinstance(spec, type) and dataclasses.is_dataclass(spec)


def known_keys(spec: Any) -> list[str]:
    """The option names of an options class (or the keys of a legacy dict of defaults)."""
    if is_options_class(spec):
        return [f.name for f in dataclasses.fields(spec)]
    return list(spec)


def _convert(value: Any, kind: Any, where: str) -> Any:
    """``value`` as the annotated type ``kind`` (raises ConfigError naming ``where``)."""
    origin = typing.get_origin(kind)
    if kind is Any or kind is object:
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(kind)
        if value is None or (isinstance(value, str) and value.strip().lower() in _NONE_WORDS
                             and type(None) in args and str not in args):
            if type(None) in args:
                return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(f"{where}: {value!r} is none of {_type_name(kind)}")
    if origin is typing.Literal:
        choices = typing.get_args(kind)
        if value in choices:
            return value
        raise ConfigError(f"{where}: {value!r} is not one of {', '.join(map(repr, choices))}")
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in ("true", "yes", "on", "1", "false", "no", "off", "0"):
            return value.strip().lower() in ("true", "yes", "on", "1")
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise ConfigError(f"{where}: {value!r} is not true or false")
    if kind in (int, float):
        if isinstance(value, bool):
            raise ConfigError(f"{where}: {value!r} is not a number")
        try:
            number = kind(value) if not isinstance(value, str) else kind(float(value)) if kind is float else int(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: {value!r} is not {'an integer' if kind is int else 'a number'}") from None
        if kind is int and isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"{where}: {value!r} is not an integer")
        return number
    if kind is str:
        if isinstance(value, (str, int, float)) and not isinstance(value, bool):
            return str(value)
        raise ConfigError(f"{where}: {value!r} is not text")
    base = origin or kind
    if base in (list, tuple):
        if isinstance(value, (list, tuple)):
            return base(value)
        raise ConfigError(f"{where}: {value!r} is not a list")
    if base is dict:
        if isinstance(value, dict):
            return dict(value)
        raise ConfigError(f"{where}: {value!r} is not a map of key: value")
    if isinstance(base, type) and not isinstance(value, base):
        raise ConfigError(f"{where}: {value!r} is not {_type_name(kind)}")
    return value


def _type_name(kind: Any) -> str:
    return getattr(kind, "__name__", None) or str(kind).replace("typing.", "")


def resolve(service: str, spec: Any, *layers: dict | None, where: str = "config/pipeline.yaml"):
    """Merge option layers over ``spec``'s defaults, checked and converted, into one instance.

    Args:
        service: the service's name (for messages).
        spec: its ``OPTIONS``: an options dataclass (a legacy ``dict`` of defaults is merged as a dict).
        layers: ``{key: value}`` maps applied in order (the graph's options, then ``--set``).
        where: where the layers came from, for messages.
    Returns:
        an instance of ``spec`` (or a dict for a dict ``spec``).
    Raises:
        ConfigError naming the service, the key and what was wrong with it.
    """
    keys = known_keys(spec)
    merged: dict[str, Any] = {}
    for layer in layers:
        if layer is None:
            continue
        if not isinstance(layer, dict):
            raise ConfigError(f"service {service!r}: options in {where} must be a map of key: value, "
                              f"got {layer!r}")
        for key, value in layer.items():
            if key not in keys:
                moved = (getattr(spec, "MOVED", None) or {}).get(key)   # an options class's old keys
                hint = f"; it moved to service {moved!r} (--set {moved}.{key}=...)" if moved else ""
                raise ConfigError(f"service {service!r}: unknown option {key!r} (from {where} or --set){hint}; "
                                  f"known options: {', '.join(sorted(keys)) or 'none'}")
            merged[key] = value
    if not is_options_class(spec):
        for key, value in merged.items():
            _check_like_default(value, spec[key], f"service {service!r} option {key!r} (in {where} or --set)")
        return {**spec, **merged}
    hints = typing.get_type_hints(spec)
    converted = {k: _convert(v, hints.get(k, Any), f"service {service!r} option {k!r} (in {where} or --set)")
                 for k, v in merged.items()}
    try:
        return spec(**converted)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"service {service!r}: bad options ({exc})") from exc


def _check_like_default(value: Any, default: Any, where: str) -> None:
    """A legacy dict of defaults has no types: a value must at least be of its default's kind (a
    number for a number, text for text, true/false for a bool); None and maps/lists pass."""
    if value is None or default is None:
        return
    if isinstance(default, bool):
        ok, kind = isinstance(value, bool), "true or false"
    elif isinstance(default, (int, float)):
        ok, kind = isinstance(value, (int, float)) and not isinstance(value, bool), "a number"
    elif isinstance(default, str):
        ok, kind = isinstance(value, str), "text"
    else:
        return
    if not ok:
        raise ConfigError(f"{where}: {value!r} is not {kind} (default {default!r})")


def as_dict(options: Any) -> dict:
    """An options instance (or dict) as a plain dict, e.g. for logging or a core taking a dict."""
    if dataclasses.is_dataclass(options) and not isinstance(options, type):
        return dataclasses.asdict(options)
    return dict(options)


def parse_value(text: str, where: str) -> Any:
    """One value as YAML (number, string, true/false, list or map); ConfigError otherwise."""
    try:
        value = yaml.safe_load(text)
        json.dumps(value)
    except (yaml.YAMLError, TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {text!r} is not a plain YAML value (number, string, "
                          f"true/false, list or map): {exc}") from None
    return value


def parse_assignments(items: list[str] | None, flag: str = "--set", scoped: bool = False) -> dict:
    """``KEY=VALUE`` items (``SERVICE.KEY=VALUE`` when ``scoped``) → ``{key: value}``
    (``{service: {key: value}}``), each value read as YAML.  The one parser of such flags.

    Raises:
        ConfigError naming the item and the expected form.
    """
    out: dict = {}
    for item in items or []:
        lhs, sep, text = item.partition("=")
        if not sep or not lhs or (scoped and "." not in lhs):
            form = "SERVICE.KEY=VALUE, e.g. --set blob-tracker.markers=false" if scoped else "KEY=VALUE"
            raise ConfigError(f"{flag} {item!r}: expected {form}")
        value = parse_value(text, f"{flag} {item!r}")
        if scoped:
            service, key = lhs.split(".", 1)
            out.setdefault(service, {})[key] = value
        else:
            out[lhs] = value
    return out
