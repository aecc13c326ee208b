"""What the ``trajbench`` commands share: error handling and exit codes, and option groups.

Sub-command modules (``trajbench.report.cli``, ``trajbench.data.markers.cli``,
``trajbench.validate.link.cli``) import from here, not from ``trajbench.cli``, which imports them.

Exit codes: 0 success, 1 a regression or failed check, 2 bad input (one line on stderr naming the
file, field and value; nothing written), 130 interrupted.
"""

from __future__ import annotations

import functools
import logging
import os
import sqlite3
import sys
import unicodedata
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from trajbench.errors import InputError, MissingDependencyError, TrajbenchError
from trajbench.interrupts import Interrupted

F = TypeVar("F", bound=Callable[..., Any])

EXIT_INPUT = 2
EXIT_INTERRUPTED = 130


class WarningEcho(logging.Handler):
    """Warnings of trajbench's modules as the commands print them: one line on stderr,
    ``trajbench: warning: ...`` (instead of Python's bare last-resort output)."""

    def emit(self, record: logging.LogRecord) -> None:
        """Print one record."""
        try:
            text = one_line(" ".join(record.getMessage().split()))
            click.echo(f"trajbench: warning: {text}", err=True)
        except Exception:
            self.handleError(record)


def echo_warnings() -> None:
    """Print the ``trajbench`` loggers' warnings as :class:`WarningEcho` lines (once)."""
    logger = logging.getLogger("trajbench")
    if not any(isinstance(h, WarningEcho) for h in logger.handlers):
        handler = WarningEcho(level=logging.WARNING)
        logger.addHandler(handler)


def one_line(text: str) -> str:
    """``text`` with every control or line-breaking character escaped (a newline as the two
    characters backslash and n, ESC as backslash x1b, U+2028 as backslash u2028), so that a
    message stays one line whatever the names it quotes (a file name may hold a newline or a
    terminal escape)."""
    return "".join(
        c.encode("unicode_escape").decode("ascii")
        if unicodedata.category(c) in ("Cc", "Zl", "Zp")
        else c
        for c in text
    )


def _fail(message: str, code: int) -> None:
    click.echo(f"trajbench: error: {one_line(message)}", err=True)
    sys.exit(code)


def handle_errors(fn: F) -> F:
    """Turn trajbench errors into one line on stderr and the documented exit code."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except (InputError, MissingDependencyError) as exc:
            _fail(str(exc), EXIT_INPUT)
        except sqlite3.DatabaseError as exc:  # a damaged results file, found while reading it
            _fail(f"the results database cannot be read ({exc}); it may be damaged", EXIT_INPUT)
        except TrajbenchError as exc:
            _fail(str(exc), 1)
        except Interrupted as exc:
            _fail(exc.message, EXIT_INTERRUPTED)
        except KeyboardInterrupt:
            _fail("interrupted", EXIT_INTERRUPTED)

    return wrapper  # type: ignore[return-value]


EXIT_FAILED = 1
"""Exit code of a command some of whose items could not be done (runs not validated, sweep
points without a result) or of a failed check."""


def exit_if_failed(failed: int, total: int, what: str) -> None:
    """Exit with :data:`EXIT_FAILED` and a count on stderr when ``failed`` of ``total`` items
    could not be done (``what`` says what, e.g. "runs could not be validated on mujoco")."""
    if failed:
        click.echo(f"trajbench: {failed} of {total} {what}", err=True)
        sys.exit(EXIT_FAILED)


def check_output(path: str | Path) -> Path:
    """A command's ``--out`` file, checked before any work: its folder must exist (a file output
    never creates folders; a results folder does, see ``run --out``).

    Raises:
        InputError: when the folder does not exist, or ``path`` is a folder.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError("is a folder; give a file name", source=str(path), field="out")
    if not path.parent.is_dir():
        raise InputError(f"the folder {path.parent} does not exist", source=str(path), field="out")
    return path


def write_output(path: str | Path, text: str) -> Path:
    """Write a command's output file whole (a temporary file renamed into place, so a failed
    write leaves no partial file).

    Raises:
        InputError: when the folder does not exist or is not writable, or ``path`` is a folder.
    """
    path = check_output(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write: {exc.strerror}", source=str(path), field="out") from None
    return path


def split_list(value: str | None) -> tuple[str, ...] | None:
    """``"a, b"`` -> ``("a", "b")``; None or an empty list -> None."""
    if value is None:
        return None
    items = tuple(v.strip() for v in value.split(",") if v.strip())
    return items or None


def _compose(*decorators: Callable[[F], F]) -> Callable[[F], F]:
    """One decorator that applies ``decorators`` as if they were stacked in this order."""

    def apply(fn: F) -> F:
        for decorator in reversed(decorators):
            fn = decorator(fn)
        return fn

    return apply


dataset_options = _compose(
    click.option("--dataset", default="demo", show_default=True,
                 help="'demo' (bundled), 'ue-adl:DIR', 'markers:FILE[,static=FILE]', or a file or "
                 "folder (UE-ADL csv, table csv/xlsx, .mot)."),
    click.option("--subjects", default=None, help="Comma-separated subject ids (ADL001,ADL002)."),
    click.option("--side", type=click.Choice(["L", "R"]), default=None,
                 help="Only trials of this recorded arm."),
    click.option("--keypoints", "n_keypoints", type=int, default=20, show_default=True,
                 help="Keypoints K extracted per trial."),
)  # fmt: skip
"""The data options shared by ``run`` and ``train-ppo``."""

executor_options = _compose(
    click.option("--executor", type=click.Choice(["local", "ray"]), default="local",
                 show_default=True, help="Where runs execute: a local process pool, or Ray."),
    click.option("--workers", type=int, default=1, show_default=True,
                 help="Worker processes (local) or CPUs of a local Ray instance."),
    click.option("--ray-address", default=None,
                 help="An existing Ray cluster (ray://host:10001); default: start a local one."),
    click.option("--resume", is_flag=True, default=False,
                 help="Continue unfinished work in --out with the same options (the missing runs "
                 "of an experiment; the points of a sweep not yet complete)."),
)  # fmt: skip
"""The execution options shared by ``run`` and ``sweep`` (docs/sweeps.md)."""

plants_option = click.option(
    "--plants", type=click.IntRange(0, 64), default=0, show_default=True,
    help="Also replay every plan on a seeded family of N plausible plants around the drive"
    " (valve lag and dead time, loop bandwidth, feed-forward, arm mass +-20 %, sensor noise);"
    " the claims check says on how many each verdict holds (docs/validation.md).",
)  # fmt: skip
"""``--plants N``: the plant family of ``validate``, ``run --validate mujoco`` and ``suite``."""

execution_options = _compose(
    click.option("--mode", type=click.Choice(["pneumatic", "servo"]), default="pneumatic",
                 show_default=True, help="MuJoCo actuation: pneumatic drives, or ideal servos."),
    click.option("--link", default=None, metavar="udp://HOST:PORT",
                 help="The robot to stream to over the link (docs/link.md)."),
    click.option("--key-file", type=click.Path(dir_okay=False), default=None,
                 help="The link's shared key file (else $TRAJBENCH_LINK_KEY)."),
    click.option("--drive", "drive_opts", multiple=True, metavar="KEY=VALUE",
                 help="A pneumatic drive or controller setting of the MuJoCo replay (repeatable):"
                 " preset=ideal|calibrated (default calibrated), valve_time_constant [s],"
                 " supply_pressure [Pa], deadband, conductance [m^3/(s Pa)], bandwidth [Hz],"
                 " bandwidth_j1..4, damping_ratio, feedforward (share, 0..2), valve_delay [s],"
                 " arm_mass, sensor_noise [rad], noise_seed; see docs/validation.md."),
    plants_option,
)  # fmt: skip
"""How plans are executed, shared by ``run --validate`` and ``validate``."""

progress_option = click.option(
    "--progress/--no-progress", default=True, show_default=True, help="Progress bars on stderr."
)

experiment_option = click.option(
    "--experiment", type=int, default=None, help="Experiment id (default: the newest)."
)
"""The experiment of a results database a command reads."""


def results_arguments(fn: F) -> F:
    """The RESULTS argument (a results folder or its results.sqlite) and ``--experiment``."""
    return click.argument("results", type=click.Path(dir_okay=True))(experiment_option(fn))


def profile_option(help: str) -> Callable[[F], F]:
    """``--profile quick|paper``: the training budget of learning planners, the same setting as
    ``--planner-opt ppo.profile`` (None: not given, so that the two routes can be told apart)."""
    return click.option("--profile", type=click.Choice(["quick", "paper"]), default=None,
                        help=f"{help} [default: quick].")  # fmt: skip


def planner_opt_option(help: str, metavar: str = "PLANNER.KEY=VALUE") -> Callable[[F], F]:
    """``--planner-opt PLANNER.KEY=VALUE`` (repeatable), parsed by
    :func:`trajbench.planner_options.parse_planner_options`."""
    return click.option("--planner-opt", "planner_opts", multiple=True, metavar=metavar,
                        help=help)  # fmt: skip


units_option = click.option(
    "--units",
    default="deg",
    show_default=True,
    metavar="deg|rad",
    help="Units of angles (and their derivatives) in the report and the summary.",
)
"""The display units of ``run``, ``report`` and ``validate`` (checked by the command itself, so
that a bad value is one line and exit 2, like every other bad input)."""
