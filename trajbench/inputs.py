"""Reading the user's input files strictly: TOML (profiles, marker sets, sweeps) and JSON
(baselines, trained-policy manifests).

One kind of error for every problem, naming the file and the key: a missing or unreadable file,
binary content, invalid syntax, an unknown key (with the nearest valid one suggested) and a value
of the wrong type. A misspelt key is never ignored: ``mn = 20`` in a patient profile would
otherwise leave the robot's full range in force.
"""

from __future__ import annotations

import difflib
import json
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from trajbench.errors import InputError

KINDS: dict[str, tuple[type, ...]] = {
    "number": (int, float),
    "integer": (int,),
    "string": (str,),
    "boolean": (bool,),
    "table": (dict,),
    "array": (list,),
    "null": (type(None),),
    "any": (object,),
}
"""The value kinds a schema may ask for (TOML's and JSON's types)."""


def _text(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{what} not found", source=str(path)) from None
    except IsADirectoryError:
        raise InputError(f"{what} is a folder, not a file", source=str(path)) from None
    except UnicodeDecodeError as exc:
        raise InputError(
            f"not a text file (byte {exc.start} is not UTF-8): expected a {what}", source=str(path)
        ) from None
    except OSError as exc:
        raise InputError(f"cannot read the {what}: {exc.strerror}", source=str(path)) from None


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """A TOML file as a dict.

    Args:
        path: the file.
        what: what the file is, for the message (e.g. ``"robot profile"``).

    Raises:
        InputError: naming the file when it is missing, unreadable, binary or not valid TOML.
    """
    path = Path(path)
    try:
        return tomllib.loads(_text(path, what))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", source=str(path)) from None


def read_json(path: str | Path, what: str) -> Any:
    """A JSON file's value.

    Raises:
        InputError: naming the file when it is missing, unreadable, binary or not valid JSON.
    """
    path = Path(path)
    try:
        return json.loads(_text(path, what))
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc}", source=str(path)) from None


def _is(value: Any, kind: str) -> bool:
    if kind not in KINDS:
        raise InputError(f"unknown kind {kind!r}; valid: {list(KINDS)}", field="kind")
    if isinstance(value, bool) and kind in ("number", "integer"):
        return False
    return isinstance(value, KINDS[kind])


def check_table(
    table: Any,
    schema: Mapping[str, str],
    *,
    source: str | None,
    where: str = "",
    required: tuple[str, ...] = (),
) -> dict[str, Any]:
    """Check one table of an input file against a schema, and return it.

    Args:
        table: the parsed table (must be a dict).
        schema: key -> kind (``number``, ``integer``, ``string``, ``boolean``, ``table``,
            ``array``, ``any``); ``"number|string"`` allows either.
        source: the file, for messages.
        where: the table's dotted path in the file (``rom.elbow_flex``), for messages.
        required: keys that must be present.

    Raises:
        InputError: for a table that is not one, an unknown key (naming the nearest valid key),
            a missing required key, or a value of another kind.
    """
    label = where or "the file's top level"
    if not isinstance(table, dict):
        raise InputError(
            f"expected a table, got {type(table).__name__} {table!r}",
            source=source,
            field=where or None,
        )
    for key in table:
        if key not in schema:
            near = difflib.get_close_matches(str(key), list(schema), n=1, cutoff=0.5)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise InputError(
                f"unknown key {key!r} in {label}{hint} (valid keys: {', '.join(schema)})",
                source=source,
                field=f"{where}.{key}" if where else str(key),
                value=key,
            )
    for key in required:
        if key not in table:
            raise InputError(
                f"missing key {key!r} in {label}", source=source, field=f"{where}.{key}".lstrip(".")
            )
    for key, value in table.items():
        kinds = schema[key].split("|")
        if not any(_is(value, kind) for kind in kinds):
            raise InputError(
                f"expected {' or '.join(kinds)}, got {type(value).__name__} {value!r}",
                source=source,
                field=f"{where}.{key}" if where else str(key),
                value=value,
            )
    return table
