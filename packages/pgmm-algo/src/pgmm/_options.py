"""Config fields from text and TOML values, and as ``argparse`` options.

:mod:`pgmm.config` declares the fields (type, default, one-line doc); this module reads those
declarations: :func:`coerce` turns a command-line text or a TOML / JSON value into the field's
type, :func:`config_from_mapping` builds a config from a table, and :func:`add_config_options`
makes every field an option (``--steps-per-task 1024``, ``--no-lr-decay``, choices from a
``Literal`` type). Errors name the field (``total_steps: ...``); the command line turns the name
into the option the user typed (:func:`flag`).
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import typing
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal, TypeVar

from pgmm.config import field_choices, field_docs, field_types

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")  # a config dataclass

# `--env` is what users type; the config field is `env_id`.
_ALIASES = {"env_id": ("--env", "--env-id")}


def flags(name: str) -> tuple[str, ...]:
    """The option strings of config field ``name`` (``total_steps`` -> ``--total-steps``)."""
    return _ALIASES.get(name, ("--" + name.replace("_", "-"),))


def flag(name: str) -> str:
    """The option the command line shows for config field ``name``."""
    return flags(name)[0]


def coerce(cls: type, name: str, value: Any) -> Any:
    """Field ``name`` of config class ``cls`` from command-line text or a TOML / JSON value.

    Text is parsed into the field's type: integers accept scientific notation (``5e6``) as long
    as the value is whole, tuples are comma-separated, ``none`` clears an optional field, and
    booleans are ``true``/``false`` (``yes``/``no``, ``on``/``off``, ``1``/``0``). A typed value
    must already have the field's type (a whole float counts as an integer: TOML's ``5e6``).
    Raises ``ValueError("name: expected ..., got ...")``.
    """
    try:
        return _coerce(field_types(cls)[name], value)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None


def _coerce(kind: Any, value: Any) -> Any:
    args = typing.get_args(kind)
    if type(None) in args:  # an optional field
        if value is None or (isinstance(value, str) and value.strip().lower() in ("none", "")):
            return None
        (kind,) = (a for a in args if a is not type(None))
        args = typing.get_args(kind)
    if value is None:
        raise ValueError("expected a value, got nothing")
    if typing.get_origin(kind) is tuple:
        if isinstance(value, str):
            items: list[Any] = [p for p in value.replace(" ", "").split(",") if p]
        elif isinstance(value, list | tuple):
            items = list(value)
        else:
            raise ValueError(f"expected a list, got {value!r}")
        return tuple(_coerce(args[0], item) for item in items)
    if kind is bool:
        return _boolean(value)
    if kind is int:
        return _whole_number(value)
    if kind is float:
        return _number(value)
    if not isinstance(value, str):
        raise ValueError(f"expected text, got {value!r}")
    # A choice (Literal) is checked by the config itself, which knows its choices.
    assert kind is str or typing.get_origin(kind) is Literal, kind
    return value


def _boolean(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        lowered = value.strip().lower()
        if lowered in ("1", "true", "yes", "on"):
            return True
        if lowered in ("0", "false", "no", "off"):
            return False
    raise ValueError(f"expected true or false, got {value!r}")


def _whole_number(value: Any) -> int:
    if isinstance(value, bool):
        raise ValueError(f"expected a whole number, got {value!r}")
    if isinstance(value, int):
        return value
    if isinstance(value, str):
        try:
            return int(value)  # exact, however large
        except ValueError:
            pass
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"expected a whole number, got {value!r}") from None
    if not number.is_integer():
        raise ValueError(f"expected a whole number, got {value!r}")
    return int(number)


def _number(value: Any) -> float:
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            raise ValueError(f"expected a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"expected a number, got {value!r}")
    return float(value)


def config_from_mapping(cls: type[T], values: Mapping[str, Any], *, where: str) -> T:
    """Build ``cls`` from a mapping (a TOML table, a saved config), rejecting unknown keys.

    Keys may be spelled with dashes (``steps-per-task``); ``where`` names the table in the
    error for an unknown key.
    """
    known = {f.name for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in values.items():
        name = key.replace("-", "_")
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"{where}: unknown setting {key!r}{hint}")
        kwargs[name] = coerce(cls, name, value)
    return cls(**kwargs)


def add_config_options(group: Any, cls: type, section: str) -> None:
    """One option per field of ``cls``, its value stored as text under ``"section.field"``.

    Booleans are ``--x`` / ``--no-x``; choice fields list their choices. An option not given
    is absent from the parsed namespace, so the layers below it (TOML, preset, defaults) show.
    """
    types, docs, choices = field_types(cls), field_docs(cls), field_choices(cls)
    for f in dataclasses.fields(cls):
        default = f.default
        shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
        common = {
            "dest": f"{section}.{f.name}",
            "default": argparse.SUPPRESS,
            "help": f"{docs[f.name]} (default: {shown})",
        }
        if types[f.name] is bool:
            group.add_argument(*flags(f.name), action=argparse.BooleanOptionalAction, **common)
        elif f.name in choices:
            group.add_argument(*flags(f.name), choices=choices[f.name], **common)
        else:
            group.add_argument(*flags(f.name), metavar=f.name.upper(), **common)
