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
``bandwidth_j1`` .. 4    Hz             one joint's loop bandwidth (0: ``bandwidth``)
``valve_delay``          s              dead time between the controller and the valve
``arm_mass``             1              the plant's arm mass over the controller model's
``sensor_noise``         rad            SD of white noise on the angles the controller reads
``noise_seed``           1              seed of that noise
=======================  =============  =====================================================

The same values apply to the four joints (the drives keep their own cylinders), except the
per-joint loop bandwidths. The defaults are the model's (:mod:`trajbench.validate.actuators`,
:mod:`trajbench.validate.controller`): ``DriveSettings()`` is the preset ``ideal``, a plant the
controller knows exactly. :data:`PRESETS` names the settings a study replays with;
:data:`DEFAULT_PRESET` (``calibrated``, tracking within the literature's band for pneumatic
rotary joints, ``docs/validation.md`` section 2c) is what the executed readings use when no
``--drive`` is given. Every MuJoCo replay stores its settings as rows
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
from trajbench.settings import near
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
    **{
        f"bandwidth_j{j}": DriveKey("Hz", 0.0, 50.0, False, f"J{j} loop bandwidth (0: bandwidth)")
        for j in range(1, 5)
    },
    "valve_delay": DriveKey("s", 0.0, 0.1, False, "dead time before the valve"),
    "arm_mass": DriveKey("1", 0.5, 2.0, False, "plant arm mass over the model's"),
    "sensor_noise": DriveKey("rad", 0.0, 0.01, False, "SD of the angle sensor noise"),
    "noise_seed": DriveKey("1", 0.0, 2.0**31 - 1, False, "seed of the sensor noise"),
}
"""The settable keys, their units and valid ranges."""

PRESET_KEY = "preset"
"""The key that names a preset (``--drive preset=ideal``); the other keys apply on top of it."""

DRIVE_SCHEMA: dict[str, str] = {PRESET_KEY: "string", **{key: "number" for key in DRIVE_KEYS}}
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
        bandwidth_j1: J1's loop bandwidth [Hz] (0: ``bandwidth``); likewise ``bandwidth_j2``
            .. ``bandwidth_j4``.
        valve_delay: dead time between the controller's command and the valve [s] (hoses,
            fieldbus), rounded to whole control periods.
        arm_mass: the plant's arm mass over the arm mass of the controller's model [-]
            (feed-forward and gains keep the nominal arm; 1: they match).
        sensor_noise: SD of white noise on the joint angles the controller reads [rad]
            (independent per joint and control update; the velocity is read clean).
        noise_seed: seed of the sensor noise (a whole number).
        source: where the values came from, for messages (``--drive``).
    """

    valve_time_constant: float = DEFAULT_VALVE.time_constant
    supply_pressure: float = SUPPLY_PRESSURE
    deadband: float = DEFAULT_VALVE.deadband
    conductance: float = DEFAULT_VALVE.conductance
    bandwidth: float = BANDWIDTH_HZ
    damping_ratio: float = DAMPING
    feedforward: float = 1.0
    bandwidth_j1: float = 0.0
    bandwidth_j2: float = 0.0
    bandwidth_j3: float = 0.0
    bandwidth_j4: float = 0.0
    valve_delay: float = 0.0
    arm_mass: float = 1.0
    sensor_noise: float = 0.0
    noise_seed: float = 0.0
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
        if self.noise_seed != int(self.noise_seed):
            raise InputError(
                f"the noise seed must be a whole number, got {self.noise_seed:g}",
                field=f"{self.source}.noise_seed",
                value=self.noise_seed,
            )

    @property
    def bandwidths(self) -> tuple[float, float, float, float]:
        """Each joint's loop bandwidth [Hz], J1..J4 (``bandwidth`` where a joint's is 0)."""
        b = [getattr(self, f"bandwidth_j{j}") or self.bandwidth for j in range(1, 5)]
        return (b[0], b[1], b[2], b[3])

    @property
    def preset(self) -> str | None:
        """The name of the preset these settings are (None: none of :data:`PRESETS`)."""
        mine = self.values()
        return next((name for name, p in PRESETS.items() if p.values() == mine), None)

    def values(self) -> dict[str, float]:
        """Every key with its value (SI units), in :data:`DRIVE_KEYS` order."""
        return {key: float(getattr(self, key)) for key in DRIVE_KEYS}

    @property
    def is_default(self) -> bool:
        """True when every value is the model's default (the preset ``ideal``)."""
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
        """One line: ``preset calibrated: valve 25 ms, supply 6 bar, deadband 0.05, ...``."""
        v = self.values()
        bw = self.bandwidths
        loops = f"{bw[0]:g} Hz" if len(set(bw)) == 1 else "/".join(f"{b:g}" for b in bw) + " Hz"
        text = (
            f"valve lag {v['valve_time_constant'] * 1e3:g} ms, supply"
            f" {v['supply_pressure'] / PASCAL_PER_BAR:g} bar, deadband {v['deadband']:g},"
            f" conductance {v['conductance']:g} m^3/(s Pa), PID bandwidth {loops}"
            f" (damping {v['damping_ratio']:g}), feed-forward x{v['feedforward']:g}"
        )
        if v["valve_delay"]:
            text += f", valve dead time {v['valve_delay'] * 1e3:g} ms"
        if v["arm_mass"] != 1.0:
            text += f", arm mass x{v['arm_mass']:g} of the model's"
        if v["sensor_noise"]:
            text += (
                f", angle noise {math.degrees(v['sensor_noise']):.3g} deg SD"
                f" (seed {int(v['noise_seed'])})"
            )
        name = self.preset
        return f"preset {name}: {text}" if name else text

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
        one; missing keys keep the value of the preset ``preset = "NAME"`` when the table names
        one, else the default (``ideal``). ``source``/``where`` name the table in messages
        (``--drive``, or a table's dotted path).

        Raises:
            InputError: a table that is not one, an unknown key or preset, a value that is not
                a number or out of its range.
        """
        where = where or source
        checked = check_table(table, DRIVE_SCHEMA, source=None, where=where)
        name = checked.pop(PRESET_KEY, None)
        base = preset(name, field=f"{where}.{PRESET_KEY}").values() if name is not None else {}
        return cls(**{**base, **checked}, source=where)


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
        options: e.g. ``("valve_time_constant=0.08", "bandwidth=4")``, or a preset and changes
            to it, ``("preset=ideal", "feedforward=0.8")``; keys not given keep the preset's
            value (without ``preset``: the default, ``ideal``).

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
        check_table({key: 0.0}, dict.fromkeys(DRIVE_SCHEMA, "any"), source=None,
                    where=FIELD)  # fmt: skip
        if key in table:
            raise InputError("given twice", field=f"{FIELD}.{key}", value=option)
        table[key] = text.strip() if key == PRESET_KEY else _number(text.strip(), key, option)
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


PRESETS: dict[str, DriveSettings] = {
    "ideal": DriveSettings(source="preset ideal"),
    "calibrated": DriveSettings(
        bandwidth=2.29,
        bandwidth_j1=2.29,
        bandwidth_j2=2.29,
        bandwidth_j3=2.9,
        bandwidth_j4=7.73,
        feedforward=0.7,
        source="preset calibrated",
    ),
}
"""Named drive settings. ``ideal``: the model's drives with a controller that knows the plant
exactly and 8 Hz loops, which tracks the UE-ADL drinking plans 14-220 times tighter than
pneumatic rotary joints are reported to; ``calibrated``: settings found by the seeded search of
``benchmarks/drive_calibration.py`` so that the whole-motion RMS tracking error is 0.5-1 % of
each joint's excursion on the shared drinking trials (``docs/validation.md`` section 2c)."""

DEFAULT_PRESET = "calibrated"
"""The preset of the executed readings (``trajbench validate``, ``run --validate mujoco``,
``suite --validate mujoco``) when no ``--drive`` is given."""


def preset(name: str, *, field: str = f"{FIELD}.{PRESET_KEY}") -> DriveSettings:
    """The settings of a named preset.

    Raises:
        InputError: an unknown name (naming the presets and the nearest).
    """
    if name not in PRESETS:
        raise InputError(
            f"unknown drive preset {name!r}; presets: {', '.join(PRESETS)}{near(name, PRESETS)}",
            field=field,
            value=name,
        )
    return PRESETS[name]


def default_drive() -> DriveSettings:
    """The settings of the executed readings without ``--drive``: :data:`DEFAULT_PRESET`."""
    return PRESETS[DEFAULT_PRESET]
