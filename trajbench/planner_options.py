"""A planner's settings from every route, resolved once: :func:`resolve` for the registry's fixed
settings, the experiment's ``dt`` and training profile and the user's overrides, and
:func:`parse_planner_options` for ``--planner-opt PLANNER.KEY=VALUE``.

``VALUE`` is read as a TOML value (``true``, ``2``, ``0.5``, ``"text"``, ``[1, 2]``); anything
that is not one is taken as a plain string (``quintic.velocity_rule=zero``). A dotted ``KEY``
(``ppo.paper_reward.lam=0.2``) sets a nested setting, as in a sweep file's ``[space]``. Every
value is converted and checked by the planner's settings class (:mod:`trajbench.settings`), the
same for the command line, a sweep file, ``train-ppo`` and :func:`trajbench.compare`.
"""

from __future__ import annotations

import contextlib
import tomllib
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from trajbench import registry
from trajbench.errors import InputError
from trajbench.settings import near

if TYPE_CHECKING:
    from trajbench.planners.base import PlannerSettings

FIELD = "--planner-opt"


def parse_value(text: str) -> Any:
    """A TOML value, or the text itself when it is not one."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def planner_parameters(spec: registry.PlannerSpec) -> list[str]:
    """The names of a planner's settings."""
    return spec.settings_type().names()


def _unknown(message: str, word: str, choices: list[str], option: str) -> InputError:
    """The error of an unknown name, with the valid names and the nearest."""
    return InputError(
        f"{message} (valid: {', '.join(choices)}){near(word, choices)}", field=FIELD, value=option
    )


def resolve(
    spec: registry.PlannerSpec,
    *,
    dt: float | None = None,
    profile: str | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> PlannerSettings:
    """A planner's settings from every route, each field from one route only.

    Args:
        spec: the planner's registry entry (its ``kwargs`` are settings the id fixes, such as the
            ablation of ``ppo-ablation-tracking``).
        dt: the experiment's sample period [s] (a planner's own ``dt`` override wins).
        profile: the experiment's training budget, for planners with a ``profile`` setting.
        overrides: the user's settings of this planner (``--planner-opt``, a sweep point,
            ``planner_options=``), nested for dotted names.

    Returns:
        The planner's settings, converted and checked.

    Raises:
        InputError: a bad value, an unknown name (with the nearest), a field the id fixes, or
            the training budget given both as the profile and as the planner's own setting.
        MissingDependencyError: a planner whose settings need its missing dependencies.
    """
    kind = spec.settings_type()
    overrides = dict(overrides or {})
    for key, value in overrides.items():
        if key in spec.kwargs:
            raise InputError(
                f"{spec.id} fixes {key}={spec.kwargs[key]!r}; it cannot be set", value=value,
                field=f"{spec.name}.{key}",
            )  # fmt: skip
    values: dict[str, Any] = dict(spec.kwargs)
    if dt is not None:
        values["dt"] = dt
    if profile is not None and "profile" in kind.names():
        if "profile" in overrides:
            raise InputError(
                f"the training budget is given twice: profile {profile!r} and "
                f"{spec.name}.profile={overrides['profile']!r}; give one",
                field=f"{spec.name}.profile",
                value=overrides["profile"],
            )
        values["profile"] = profile
    return kind.from_dict({**values, **overrides}, owner=spec.name)


def parse_planner_options(
    options: Sequence[str], planners: Sequence[str]
) -> dict[str, dict[str, Any]]:
    """Per planner name, the constructor arguments the options give.

    Args:
        options: ``PLANNER.KEY=VALUE`` strings (repeatable options, in order).
        planners: the selected planner ids or names (``("all",)`` for every planner).

    Returns:
        ``{planner name: {key: value}}``, nested for dotted keys (values as given: :func:`resolve`
        converts and checks them).

    Raises:
        InputError: a malformed option, a planner not among the selected ones, a setting the
            planner does not have (with the nearest names), or a key given twice.
    """
    specs = {s.name: s for s in registry.resolve(list(planners))}
    out: dict[str, dict[str, Any]] = {}
    for option in options:
        target, sep, text = option.partition("=")
        planner, dot, key = target.strip().partition(".")
        if not (sep and dot and planner and key):
            raise InputError(
                "expected PLANNER.KEY=VALUE (e.g. toppra.hold_duration=true)",
                field=FIELD,
                value=option,
            )
        if planner not in specs:
            with contextlib.suppress(InputError):
                planner = registry.spec(planner).name  # an id such as quintic-v1
        if planner not in specs:
            raise _unknown(f"planner {planner!r} is not among the planners run", planner,
                           list(specs), option)  # fmt: skip
        head, *rest = key.split(".")
        known = planner_parameters(specs[planner])
        if head not in known:
            raise _unknown(f"{planner} has no setting {head!r}", head, known, option)
        node = out.setdefault(planner, {})
        for part in [head, *rest][:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise InputError(f"{part!r} is set twice", field=FIELD, value=option)
        leaf = [head, *rest][-1]
        if leaf in node:
            raise InputError(f"{planner}.{key} is given twice", field=FIELD, value=option)
        node[leaf] = parse_value(text.strip())
    return out
