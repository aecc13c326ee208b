"""The errors trajbench raises.

Every error about user input names where the bad value came from (file, field, joint) and what
would be valid, so that the CLI can print it as one line and exit with code 2.
"""

from __future__ import annotations


class TrajbenchError(Exception):
    """Base class of every error trajbench raises on purpose."""


class InputError(TrajbenchError, ValueError):
    """Bad user input: a file, a field or a value that cannot be used.

    Args:
        message: what is wrong and what would be valid.
        source: the file (or other origin) the value came from, if any.
        field: the column, key or option that holds the value, if any.
        joint: the joint name the value belongs to, if any.
        value: the offending value, if any.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        field: str | None = None,
        joint: str | None = None,
        value: object = None,
    ) -> None:
        self.source = source
        self.field = field
        self.joint = joint
        self.value = value
        self.detail = message
        where = [
            f"{label} {item!s}"
            for label, item in (("file", source), ("field", field), ("joint", joint))
            if item is not None
        ]
        prefix = f"{', '.join(where)}: " if where else ""
        super().__init__(prefix + message)


class InvalidTrajectoryError(InputError):
    """A trajectory that cannot be one: wrong shape, too few samples, non-finite values, bad dt.

    Raised by :class:`trajbench.types.Trajectory`; the planner base class records a plan that
    raises it as ``invalid_output``.
    """


class UnknownPlannerError(InputError, KeyError):
    """A planner id that is not registered (the message suggests the nearest ids)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]


class MissingDependencyError(TrajbenchError, ImportError):
    """An optional dependency is not installed; the message says which extra installs it."""


class PlanFailure(TrajbenchError):
    """Raised inside a planner's ``_plan`` to report a failure as a status, not a crash.

    Args:
        status: the :class:`trajbench.types.Status` to record.
        message: why the planner failed, in words a user can act on.
        info: solver details to store with the run (iterations, return codes, ...).
    """

    def __init__(self, status: object, message: str, info: dict | None = None) -> None:
        self.status = status
        self.info = dict(info or {})
        super().__init__(message)
