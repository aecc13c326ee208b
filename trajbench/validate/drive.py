"""The pneumatic drive and its controller as a user sets them: valve, supply, gains, feed-forward.

:class:`DriveSettings` gathers the parameters a study of the executed motion varies (the drive
sweep of ``docs/validation.md``, ``benchmarks/drive_sweep.py``) and that ``trajbench validate
--drive KEY=VALUE`` and ``trajbench run --validate mujoco --drive KEY=VALUE`` set:

=======================  =============  =====================================================
key                      unit           what
=======================  =============  =====================================================
``valve_time_constant``  s              lag of the chamber pressure behind the valve opening
``supply_pressure``      Pa             supply gauge pressure (the torque limit scales with it)
``deadband``             1              spool overlap as a fraction of the command range
``conductance``          m^3/(s Pa)     valve port conductance at full opening (flow loss)
``bandwidth``            Hz             closed-loop natural frequency the PID gains are set for
``damping_ratio``        1              closed-loop damping ratio of the gain design
``feedforward``          1              share of the model-based feed-forward the controller
                                        applies (1: it knows the model exactly; 0: feedback
                                        only; 0.8: its model is 20 % short of the plant)
=======================  =============  =====================================================

The same values apply to the four joints (the drives keep their own cylinders). The defaults are
the model's (:mod:`trajbench.validate.actuators`, :mod:`trajbench.validate.controller`), so
``DriveSettings()`` replays exactly as before. Every MuJoCo replay stores its settings as rows
``exec_drive_KEY`` (joint ``all``) beside the executed motion, so a report can say which drive
an executed metric comes from.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from trajbench.errors import InputError
from trajbench.inputs import check_table
from trajbench.validate.actuators import (
    DEFAULT_DRIVES,
    DEFAULT_VALVE,
    SUPPLY_PRESSURE,
    PneumaticDrive,
)

FIELD = "--drive"
"""The option (and message source) of drive settings on the command line."""

ROW_PREFIX = "exec_drive_"
"""Prefix of the stored rows that record a replay's drive settings."""

PASCAL_PER_BAR = 1.0e5

BANDWIDTH_HZ = 8.0
"""Default closed-loop bandwidth of the pneumatic position loop [Hz] (the stiffest well-damped
setting with the default 25 ms valve, ``docs/validation.md`` section 3)."""

DAMPING = 1.0
"""Default damping ratio of the PID gain design [-]."""


@dataclass(frozen=True)
class DriveKey:
    """One settable drive parameter.

    Attributes:
        unit: its SI unit (``"1"``: dimensionless).
        low: the smallest valid value.
        high: the largest valid value.
        low_open: True when ``low`` itself is not valid (the value must exceed it).
        what: a few words on what it sets.
    """

    unit: str
    low: float
    high: float
    low_open: bool
    what: str

    def valid(self, value: float) -> bool:
        """True when ``value`` is finite and within the key's range."""
        if not math.isfinite(value) or value > self.high:
            return False
        return value > self.low if self.low_open else value >= self.low

    def range_text(self) -> str:
        """``(0, 1] s``."""
        unit = "" if self.unit == "1" else f" {self.unit}"
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]{unit}"


DRIVE_KEYS: dict[str, DriveKey] = {
    "valve_time_constant": DriveKey("s", 0.0, 1.0, True, "pressure lag behind the valve"),
    "supply_pressure": DriveKey("Pa", 0.0, 1.6e6, True, "supply gauge pressure"),
    "deadband": DriveKey("1", 0.0, 0.5, False, "valve spool overlap"),
    "conductance": DriveKey("m^3/(s Pa)", 0.0, 1.0e-6, True, "valve port conductance"),
    "bandwidth": DriveKey("Hz", 0.0, 50.0, True, "closed-loop bandwidth of the PID design"),
    "damping_ratio": DriveKey("1", 0.0, 5.0, True, "damping ratio of the PID design"),
    "feedforward": DriveKey("1", 0.0, 2.0, False, "share of the model feed-forward applied"),
}
"""The settable keys, their units and valid ranges."""

DRIVE_SCHEMA: dict[str, str] = {key: "number" for key in DRIVE_KEYS}
"""The keys as a :func:`trajbench.inputs.check_table` schema."""


@dataclass(frozen=True)
class DriveSettings:
    """The drive and controller parameters of a pneumatic replay (module docstring for units).

    Attributes:
        valve_time_constant: pressure lag tau_p [s].
        supply_pressure: supply gauge pressure p_s [Pa].
        deadband: spool overlap d [-], 0 <= d <= 0.5.
        conductance: port conductance at full opening G [m^3/(s Pa)].
        bandwidth: closed-loop natural frequency of the gain design [Hz].
        damping_ratio: closed-loop damping ratio of the gain design [-].
        feedforward: share of the model-based feed-forward applied [-] (1: exact model).
        source: where the values came from, for messages (``--drive``).
    """

    valve_time_constant: float = DEFAULT_VALVE.time_constant
    supply_pressure: float = SUPPLY_PRESSURE
    deadband: float = DEFAULT_VALVE.deadband
    conductance: float = DEFAULT_VALVE.conductance
    bandwidth: float = BANDWIDTH_HZ
    damping_ratio: float = DAMPING
    feedforward: float = 1.0
    source: str = field(default=FIELD, compare=False)

    def __post_init__(self) -> None:
        for key, spec in DRIVE_KEYS.items():
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(
                    f"must be a number [{spec.unit}], got {value!r}",
                    field=f"{self.source}.{key}",
                    value=value,
                )
            if not spec.valid(float(value)):
                raise InputError(
                    f"{spec.what} must be in {spec.range_text()}, got {value:g}",
                    field=f"{self.source}.{key}",
                    value=value,
                )
            object.__setattr__(self, key, float(value))

    def values(self) -> dict[str, float]:
        """Every key with its value (SI units), in :data:`DRIVE_KEYS` order."""
        return {key: float(getattr(self, key)) for key in DRIVE_KEYS}

    @property
    def is_default(self) -> bool:
        """True when every value is the model's default."""
        return self.values() == DriveSettings().values()

    def changed(self) -> dict[str, float]:
        """The keys whose value differs from the default."""
        default = DriveSettings().values()
        return {k: v for k, v in self.values().items() if v != default[k]}

    def drives(self, base: Sequence[PneumaticDrive] = DEFAULT_DRIVES) -> tuple[PneumaticDrive, ...]:
        """The four joints' drives with this valve and supply pressure (cylinders kept)."""
        valve = replace(
            DEFAULT_VALVE,
            conductance=self.conductance,
            deadband=self.deadband,
            time_constant=self.valve_time_constant,
        )
        return tuple(replace(d, valve=valve, supply_pressure=self.supply_pressure) for d in base)

    def rows(self) -> list[tuple[str, str, float]]:
        """The settings as stored rows ``("all", "exec_drive_KEY", value)``."""
        return [("all", ROW_PREFIX + key, value) for key, value in self.values().items()]

    def describe(self) -> str:
        """One line: ``valve 25 ms, supply 6 bar, deadband 0.05, ...``."""
        v = self.values()
        return (
            f"valve lag {v['valve_time_constant'] * 1e3:g} ms, supply"
            f" {v['supply_pressure'] / PASCAL_PER_BAR:g} bar, deadband {v['deadband']:g},"
            f" conductance {v['conductance']:g} m^3/(s Pa), PID bandwidth {v['bandwidth']:g} Hz"
            f" (damping {v['damping_ratio']:g}), feed-forward x{v['feedforward']:g}"
        )

    @classmethod
    def of_drives(cls, drives: Sequence[PneumaticDrive]) -> DriveSettings | None:
        """The settings of drives that share one valve and supply pressure, with the default
        controller (None when the joints' valves or pressures differ)."""
        shared = {(d.valve, d.supply_pressure) for d in drives}
        if len(shared) != 1:
            return None
        valve, pressure = shared.pop()
        try:
            return cls(
                valve_time_constant=valve.time_constant,
                supply_pressure=pressure,
                deadband=valve.deadband,
                conductance=valve.conductance,
                source="the model's drives",
            )
        except InputError:  # drives beyond the settable ranges: not recorded
            return None

    @classmethod
    def from_table(cls, table: Any, *, source: str = FIELD, where: str = "") -> DriveSettings:
        """Settings from a parsed table ``{key: number}``: unknown keys name the nearest valid
        one; missing keys keep their default. ``source``/``where`` name the table in messages
        (``--drive``, or a table's dotted path).

        Raises:
            InputError: a table that is not one, an unknown key, a value that is not a number
                or out of its range.
        """
        checked = check_table(table, DRIVE_SCHEMA, source=None, where=where or source)
        return cls(**checked, source=where or source)


def _number(text: str, key: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(
            f"must be a number [{DRIVE_KEYS[key].unit}], got {text!r}",
            field=f"{FIELD}.{key}",
            value=option,
        ) from None
    return value


def parse_drive_options(options: Sequence[str]) -> DriveSettings:
    """Drive settings from ``KEY=VALUE`` strings (``--drive``, repeatable).

    Args:
        options: e.g. ``("valve_time_constant=0.08", "bandwidth=4")``; no options: defaults.

    Raises:
        InputError: an option without ``=``, an unknown key (naming the nearest), a key given
            twice, a value that is not a number or out of its range.
    """
    table: dict[str, Any] = {}
    for option in options:
        key, sep, text = option.partition("=")
        key = key.strip()
        if not (sep and key and text.strip()):
            raise InputError(
                f"expected KEY=VALUE, got {option!r} (e.g. valve_time_constant=0.08; keys:"
                f" {', '.join(DRIVE_KEYS)})",
                field=FIELD,
                value=option,
            )
        check_table({key: 0.0}, DRIVE_SCHEMA, source=None, where=FIELD)  # did you mean
        if key in table:
            raise InputError("given twice", field=f"{FIELD}.{key}", value=option)
        table[key] = _number(text.strip(), key, option)
    return DriveSettings.from_table(table)


def settings_of_rows(rows: dict[str, float]) -> DriveSettings | None:
    """The settings recorded by :meth:`DriveSettings.rows` (``{name: value}``), or None when a
    key is missing (an execution without them, e.g. over the link)."""
    values = {}
    for key in DRIVE_KEYS:
        name = ROW_PREFIX + key
        if name not in rows or not math.isfinite(rows[name]):
            return None
        values[key] = rows[name]
    return DriveSettings(**values, source="stored execution")
