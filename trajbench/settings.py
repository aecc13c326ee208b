"""Typed settings: frozen dataclasses whose fields carry a unit, bounds or choices, converted and
checked once.

A planner's settings (and any other group of user-set values) are a subclass of
:class:`Settings`; every field is declared with :func:`setting`::

    @dataclass(frozen=True)
    class QuinticSettings(PlannerSettings):
        velocity_rule: str = setting("heuristic", choices=("heuristic", "zero"),
                                     doc="interior keypoint velocities")

Constructing one converts each value to its field's type by one rule (:func:`convert`):
booleans only from ``true``/``false``, numbers from numbers or numeric text, never NaN, bounds
inclusive, a choice from its list with the nearest suggested, so the same value is refused with the
same one-line :class:`~trajbench.errors.InputError` whatever route it came by (the command line, a
sweep file, Python). :meth:`Settings.from_dict` adds the check of unknown keys (with a
did-you-mean) and :meth:`Settings.to_dict` is its inverse: ``from_dict(s.to_dict()) == s``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import types
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Self, TypeVar

from trajbench.errors import InputError

META_KEY = "trajbench"
"""Key of a field's :class:`SettingInfo` in its dataclass field metadata."""

T = TypeVar("T")


@dataclass(frozen=True)
class SettingInfo:
    """What a setting is, beside its type and default.

    Attributes:
        unit: the unit of a number (``s``, ``rad``), or ``""``.
        doc: one line for ``trajbench list planners --settings``.
        bounds: inclusive ``(low, high)`` of a number (or of each item of a number tuple).
        choices: the valid values of a text setting.
        keys: for a mapping setting, a function returning its valid keys.
    """

    unit: str = ""
    doc: str = ""
    bounds: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    keys: Callable[[], Sequence[str]] | None = None


def setting(
    default: Any = dataclasses.MISSING,
    *,
    unit: str = "",
    doc: str = "",
    bounds: tuple[float, float] | None = None,
    choices: Sequence[str] | None = None,
    keys: Callable[[], Sequence[str]] | None = None,
    default_factory: Callable[[], Any] | None = None,
) -> Any:
    """A settings field with its unit, bounds or choices (see :class:`SettingInfo`)."""
    info = SettingInfo(unit, doc, bounds, tuple(choices) if choices else None, keys)
    meta = {META_KEY: info}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def near(word: str, choices: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the nearest of ``choices``, or ``""``."""
    close = difflib.get_close_matches(word, list(choices), n=3, cutoff=0.5)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def _fail(where: str, message: str, value: Any, hint: str = "") -> InputError:
    return InputError(f"{message}, got {value!r}{hint}", field=where, value=value)


def _number(value: Any, where: str, kind: type, info: SettingInfo) -> float | int:
    unit = f" [{info.unit}]" if info.unit else ""
    what = "an integer" if kind is int else "a number"
    number: float | int
    if isinstance(value, bool):
        raise _fail(where, f"must be {what}{unit}", value)
    if isinstance(value, int | float):
        number = value
    elif isinstance(value, str):
        try:
            number = int(value) if kind is int else float(value)
        except ValueError:
            raise _fail(where, f"must be {what}{unit}", value) from None
    else:
        raise _fail(where, f"must be {what}{unit}", value)
    if kind is int:
        if isinstance(number, float) and not number.is_integer():
            raise _fail(where, f"must be {what}{unit}", value)
        number = int(number)
    else:
        number = float(number)
        if math.isnan(number):
            raise _fail(where, f"must be {what}{unit}, not NaN", value)
    low, high = info.bounds if info.bounds else (-math.inf, math.inf)
    if not low <= number <= high:
        raise _fail(where, f"must be between {low:g} and {high:g}{unit}", value)
    return number


def convert(value: Any, kind: Any, info: SettingInfo, where: str) -> Any:
    """``value`` as a setting of type ``kind`` (a dataclass field's type), checked.

    Args:
        value: what the user gave (Python, TOML or command-line text).
        kind: ``bool``, ``int``, ``float``, ``str``, ``X | None``, ``tuple[float, ...]`` or
            ``Mapping[str, float]``.
        info: the field's unit, bounds and choices.
        where: the field's name in messages (``quintic.dt``).

    Raises:
        InputError: naming ``where``, what is valid and the value.
    """
    args = typing.get_args(kind)
    if typing.get_origin(kind) in (types.UnionType, typing.Union):
        if value is None:
            return None
        (inner,) = (a for a in args if a is not type(None))
        return convert(value, inner, info, where)
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise _fail(where, "must be true or false", value)
    if kind in (int, float):
        return _number(value, where, kind, info)
    if kind is str:
        if isinstance(value, os.PathLike):  # a folder or file setting given as a Path
            value = os.fspath(value)
        if not isinstance(value, str):
            raise _fail(where, "must be text", value)
        if info.choices is not None and value not in info.choices:
            valid = ", ".join(info.choices)
            raise _fail(where, f"must be one of {valid}", value, near(value, info.choices))
        return value
    origin = typing.get_origin(kind)
    if origin is tuple:
        if isinstance(value, str) or not isinstance(value, Sequence):
            raise _fail(where, f"must be a list of {len(args)} numbers", value)
        if len(value) != len(args):
            raise _fail(where, f"must be a list of {len(args)} numbers", value)
        return tuple(
            convert(v, a, info, f"{where}[{i}]")
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin in (Mapping, dict, typing.Mapping):
        if args[1] is Any:  # a free-form table (a complete solver config from Python)
            value = value.to_dict() if hasattr(value, "to_dict") else value
            if not isinstance(value, Mapping):
                raise _fail(where, "must be a table", value)
            return dict(value)
        if not isinstance(value, Mapping):
            raise _fail(where, "must be a table of names and numbers", value)
        allowed = list(info.keys()) if info.keys else None
        out = {}
        for key, item in value.items():
            if allowed is not None and key not in allowed:
                names = ", ".join(allowed)
                hint = near(key, allowed)
                raise _fail(f"{where}.{key}", f"is not a setting (valid: {names})", item, hint)
            out[str(key)] = convert(item, args[1], SettingInfo(), f"{where}.{key}")
        return out
    raise TypeError(f"{where}: settings of type {kind!r} are not supported")


@dataclass(frozen=True)
class Settings:
    """Base of every group of typed settings (a frozen dataclass).

    Subclasses declare their fields with :func:`setting` and set :attr:`owner`, the prefix of
    their fields in messages (``quintic`` gives ``quintic.dt``). Values are converted and checked
    in ``__post_init__``; :meth:`check` adds rules between fields.
    """

    owner: ClassVar[str] = "settings"
    noun: ClassVar[str] = "setting"  # what a field is called in messages ("option" for a table)

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            info = f.metadata.get(META_KEY, SettingInfo())
            value = convert(getattr(self, f.name), hints[f.name], info, self.where(f.name))
            object.__setattr__(self, f.name, value)
        self.check()

    def check(self) -> None:
        """Rules between fields (raise :class:`InputError`); none by default."""

    @classmethod
    def where(cls, name: str) -> str:
        """A field's name in messages: ``owner.name``."""
        return f"{cls.owner}.{name}"

    @classmethod
    def names(cls) -> list[str]:
        """The fields' names, in declaration order."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], *, owner: str | None = None) -> Self:
        """Settings from a mapping (missing keys take their defaults).

        Args:
            values: field name -> value.
            owner: the prefix of names in messages (default :attr:`owner`).

        Raises:
            InputError: an unknown key (with the nearest names) or a bad value.
        """
        if not isinstance(values, Mapping):
            raise InputError(f"settings must be a table, got {values!r}", field=owner or cls.owner)
        names = cls.names()
        for key in values:
            if key not in names:
                label = owner or cls.owner
                raise InputError(
                    f"{label} has no {cls.noun} {key!r} (valid: {', '.join(names)})"
                    f"{near(key, names)}",
                    field=f"{label}.{key}",
                    value=values[key],
                )
        try:
            return cls(**dict(values))
        except InputError as exc:  # name the field as the caller knows it (ppo-ablation-full.dt)
            prefix = f"{cls.owner}."
            if owner and owner != cls.owner and exc.field and exc.field.startswith(prefix):
                field = f"{owner}.{exc.field[len(prefix) :]}"
                raise InputError(exc.detail, field=field, value=exc.value) from None
            raise

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (tuples as lists), the inverse of :meth:`from_dict`."""

        def plain(v: Any) -> Any:
            if isinstance(v, tuple):
                return [plain(i) for i in v]
            if isinstance(v, Mapping):
                return {k: plain(i) for k, i in v.items()}
            return v

        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def changed(self, **changes: Any) -> Self:
        """A copy with ``changes`` applied (checked as at construction)."""
        return type(self).from_dict({**self.to_dict(), **changes})

    @classmethod
    def describe(cls) -> list[dict[str, str]]:
        """Per field: name, type, unit, default, valid values and the one-line doc."""
        hints = typing.get_type_hints(cls)
        rows = []
        for f in dataclasses.fields(cls):
            info = f.metadata.get(META_KEY, SettingInfo())
            if f.default is not dataclasses.MISSING:
                default: Any = f.default
            elif f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
            else:
                default = "(required)"
            if info.choices:
                valid = " | ".join(info.choices)
            elif info.bounds:
                valid = f"[{info.bounds[0]:g}, {info.bounds[1]:g}]"
            elif info.keys:
                valid = "keys: " + ", ".join(info.keys())
            else:
                valid = ""
            rows.append({"name": f.name, "type": _type_name(hints[f.name]), "unit": info.unit,
                         "default": _show(default), "valid": valid, "doc": info.doc})  # fmt: skip
        return rows


def _type_name(kind: Any) -> str:
    if isinstance(kind, type):
        return kind.__name__
    return str(kind).replace("typing.", "").replace("collections.abc.", "")


def _show(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, str) else str(value)
