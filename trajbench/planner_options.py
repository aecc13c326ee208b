"""``--planner-opt PLANNER.KEY=VALUE``: constructor arguments of a planner from the command line,
checked against the planner's own parameters before anything runs.

``VALUE`` is read as a TOML value (``true``, ``2``, ``0.5``, ``"text"``, ``[1, 2]``); anything
that is not one is taken as a plain string (``quintic.velocity_rule=zero``). A dotted ``KEY``
(``ppo.paper_reward.lam=0.2``) sets a nested argument, as in a sweep file's ``[space]``; the planner
checks what is inside when it is constructed.
"""

from __future__ import annotations

import contextlib
import difflib
import inspect
import tomllib
from collections.abc import Iterable, Sequence
from typing import Any

from trajbench import registry
from trajbench.errors import InputError

FIELD = "--planner-opt"


def parse_value(text: str) -> Any:
    """A TOML value, or the text itself when it is not one."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def planner_parameters(spec: registry.PlannerSpec) -> list[str]:
    """The keyword parameters of a planner's constructor."""
    signature = inspect.signature(spec.load().__init__)
    return [
        name
        for name, p in signature.parameters.items()
        if name != "self" and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
    ]


def _hint(word: str, choices: Iterable[str]) -> str:
    near = difflib.get_close_matches(word, list(choices), n=3, cutoff=0.5)
    return f"; did you mean {' or '.join(repr(n) for n in near)}?" if near else ""


def _unknown(message: str, word: str, choices: list[str], option: str) -> InputError:
    """The error of an unknown name, with the valid names and the nearest."""
    return InputError(
        f"{message} (valid: {', '.join(choices)}){_hint(word, choices)}", field=FIELD, value=option
    )


def parse_planner_options(
    options: Sequence[str], planners: Sequence[str]
) -> dict[str, dict[str, Any]]:
    """Per planner name, the constructor arguments the options give.

    Args:
        options: ``PLANNER.KEY=VALUE`` strings (repeatable options, in order).
        planners: the selected planner ids or names (``("all",)`` for every planner).

    Returns:
        ``{planner name: {key: value}}``, nested for dotted keys.

    Raises:
        InputError: a malformed option, a planner not among the selected ones, a parameter the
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
            raise _unknown(f"{planner} has no parameter {head!r}", head, known, option)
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
