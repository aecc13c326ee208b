"""The ``trajbench robot`` commands: serve a simulated robot, run the fault proxy, make a key, ping.

Registered in ``trajbench.cli``. The key is read from ``--key-file`` or
``$TRAJBENCH_LINK_KEY``: there is deliberately no option that takes the key itself.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import sys
import time
from collections.abc import Callable
from typing import Any, TypeVar

import click

from trajbench.cli_support import handle_errors

F = TypeVar("F", bound=Callable[..., Any])

DEFAULT_PORT = 9870
"""UDP port of ``trajbench robot serve`` by default."""

_KEY_HELP = "Key file (hex key; `trajbench robot keygen`). Default: $TRAJBENCH_LINK_KEY."


def _degrees(text: str | None, field: str) -> Any:
    """Four comma-separated angles in degrees as radians, shape (4,); None stays None."""
    import numpy as np

    from trajbench.errors import InputError
    from trajbench.types import N_JOINTS

    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != N_JOINTS:
        raise InputError(
            f"expected {N_JOINTS} comma-separated angles in degrees, got {text!r}",
            field=field,
            value=text,
        )
    return np.deg2rad(values)


LINK_LOGGER = "trajbench.validate.link"
"""The logger the link's modules log under (the server's events, the key file's warning)."""


class _EchoHandler(logging.Handler):
    """Log records as the ``robot`` commands print: events on stdout (``robot: HH:MM:SS.mmm
    ...``, flushed at once), warnings on stderr as ``trajbench: warning: ...``; one line each."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message = " ".join(record.getMessage().split())
            if record.levelno >= logging.WARNING:
                click.echo(f"trajbench: warning: {message}", err=True)
            else:
                stamp = time.strftime("%H:%M:%S", time.localtime(record.created))
                click.echo(f"robot: {stamp}.{int(record.msecs):03d} {message}")
                sys.stdout.flush()
        except Exception:
            self.handleError(record)


@click.group(name="robot")
@click.pass_context
def robot(ctx: click.Context) -> None:
    """The robot link: a simulated robot, a fault-injecting proxy, keys."""
    logger = logging.getLogger(LINK_LOGGER)
    handler, level, propagate = _EchoHandler(), logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False  # its warnings are printed here, not again by the command's handler

    def restore() -> None:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate

    ctx.call_on_close(restore)


@robot.command()
@click.option(
    "--sim",
    type=click.Choice(["mujoco"]),
    default="mujoco",
    show_default=True,
    help="What runs behind the link: the MuJoCo model with pneumatic drives.",
)
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to bind.")
@click.option("--port", type=int, default=DEFAULT_PORT, show_default=True, help="UDP port.")
@click.option(
    "--rate",
    type=float,
    default=100.0,
    show_default=True,
    help="Stream rate [Hz], 100-1000; clients must stream at it.",
)
@click.option("--key-file", default=None, metavar="FILE", help=_KEY_HELP)
@click.option(
    "--lockstep",
    is_flag=True,
    help="Advance the simulation one period per setpoint (deterministic) instead of "
    "with the wall clock.",
)
@click.option(
    "--watchdog-ms",
    type=float,
    default=50.0,
    show_default=True,
    help="Watchdog W (at most 2000): the arm stops in the first period that begins more than W "
    "after the period of the newest applied setpoint began.",
)
@click.option(
    "--buffer-ms",
    type=float,
    default=10.0,
    show_default=True,
    help="Real time: jitter buffer (at most 500); a setpoint arriving after its period began "
    "is late (dropped).",
)
@click.option(
    "--home",
    default=None,
    metavar="DEG,DEG,DEG,DEG",
    help="Start posture J1..J4 in degrees (default: mid range of motion).",
)
@click.option("--profile", default="rehab4dof", show_default=True, help="Robot profile.")
@click.option(
    "--patient",
    type=click.Path(dir_okay=False),
    default=None,
    help="Patient profile TOML: narrows the range of motion and speeds enforced.",
)
@click.option("--duration-s", type=float, default=None,
              help="Exit after this long [s], at most 366 days.")  # fmt: skip
@handle_errors
def serve(sim: str, host: str, port: int, rate: float, key_file: str | None, lockstep: bool,
          watchdog_ms: float, buffer_ms: float, home: str | None, profile: str,
          patient: str | None, duration_s: float | None) -> None:  # fmt: skip
    """Run a simulated robot behind the link until Ctrl-C (or SIGTERM).

    Prints one line per session, refused HELLO, refusal burst and watchdog trip, and the
    counters when it stops.
    """
    from trajbench.robot import load_profile, resolve_limits
    from trajbench.validate.link.keys import load_key
    from trajbench.validate.link.protocol import check_rate
    from trajbench.validate.link.server import LinkServer
    from trajbench.validate.link.service import check_duration
    from trajbench.validate.link.sim import SimRobot
    from trajbench.validate.mujoco_model import ExoModel

    duration_s = check_duration(duration_s)
    key = load_key(key_file)
    rate = check_rate(rate, "rate")
    prof = load_profile(profile)
    limits = resolve_limits(profile, patient)
    robot_sim = SimRobot(ExoModel(profile=prof, limits=limits), 1.0 / rate,
                         home=_degrees(home, "home"))  # fmt: skip
    server = LinkServer(robot_sim, key, host=host, port=port, lockstep=lockstep,
                        watchdog_s=watchdog_ms / 1e3, buffer_s=buffer_ms / 1e3)  # fmt: skip
    signal.signal(signal.SIGTERM, lambda *_: server.request_stop())
    mode = "lock-step" if lockstep else "real time"
    click.echo(f"robot: {sim} on {server.url} ({mode}, {rate:g} Hz, watchdog {watchdog_ms:g} ms)")
    sys.stdout.flush()
    with contextlib.suppress(KeyboardInterrupt):
        server.serve(duration_s)
    counters = ", ".join(f"{k} {v}" for k, v in vars(server.counters).items())
    click.echo(f"robot: stopped; {counters}; overruns {server.overruns}")
    server.close()


@robot.command()
@click.option(
    "--listen",
    required=True,
    metavar="HOST:PORT",
    help="Where clients send to (port 0: any free port).",
)
@click.option("--target", required=True, metavar="HOST:PORT", help="The robot.")
@click.option("--loss", type=float, default=0.0, show_default=True, help="Drop probability.")
@click.option("--delay-ms", type=float, default=0.0, show_default=True, help="Added delay.")
@click.option(
    "--jitter-ms",
    type=float,
    default=0.0,
    show_default=True,
    help="Half-width of the uniform delay jitter.",
)
@click.option(
    "--reorder",
    type=float,
    default=0.0,
    show_default=True,
    help="Probability that a datagram is sent after the next one.",
)
@click.option(
    "--corrupt",
    type=float,
    default=0.0,
    show_default=True,
    help="Probability that one bit is flipped.",
)
@click.option(
    "--cutoff-after-s",
    type=float,
    default=None,
    help="Drop everything this long after the first datagram.",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the fault draws.")
@click.option("--duration-s", type=float, default=None,
              help="Exit after this long [s], at most 366 days.")  # fmt: skip
@handle_errors
def proxy(listen: str, target: str, loss: float, delay_ms: float, jitter_ms: float,
          reorder: float, corrupt: float, cutoff_after_s: float | None, seed: int,
          duration_s: float | None) -> None:  # fmt: skip
    """Forward link datagrams with injected loss, delay, jitter, reordering, corruption, cut-off."""
    from trajbench.validate.link.protocol import parse_host_port
    from trajbench.validate.link.proxy import FaultProxy, Faults
    from trajbench.validate.link.service import check_duration

    duration_s = check_duration(duration_s)
    faults = Faults(loss=loss, delay_s=delay_ms / 1e3, jitter_s=jitter_ms / 1e3, reorder=reorder,
                    corrupt=corrupt, cutoff_after_s=cutoff_after_s, seed=seed)  # fmt: skip
    fp = FaultProxy(parse_host_port(listen, "listen", any_port=True),
                    parse_host_port(target, "target"), faults)  # fmt: skip
    signal.signal(signal.SIGTERM, lambda *_: fp.request_stop())
    click.echo(f"proxy: {fp.url} -> {target} (seed {seed})")
    sys.stdout.flush()
    with contextlib.suppress(KeyboardInterrupt):
        fp.serve(duration_s)
    for direction, st in fp.stats.items():
        click.echo(f"proxy: {direction}: " + ", ".join(f"{k} {v}" for k, v in st.as_dict().items()))
    fp.close()


@robot.command()
@click.argument("key_file")
@handle_errors
def keygen(key_file: str) -> None:
    """Write a new random key to KEY_FILE (mode 0600; never overwrites)."""
    from trajbench.validate.link.keys import write_key_file

    click.echo(f"key: {write_key_file(key_file)}")


@robot.command()
@click.argument("address")
@click.option("--key-file", default=None, metavar="FILE", help=_KEY_HELP)
@click.option("--rate", type=float, default=100.0, show_default=True, help="Stream rate [Hz].")
@click.option("--timeout-s", type=float, default=1.0, show_default=True)
@handle_errors
def ping(address: str, key_file: str | None, rate: float, timeout_s: float) -> None:
    """Open and close a session with the robot at ADDRESS (udp://HOST:PORT); print its answer."""
    import numpy as np

    from trajbench.validate.link.client import LinkClient
    from trajbench.validate.link.keys import load_key
    from trajbench.validate.link.protocol import COUNTER_NAMES, AckFlag

    with LinkClient(address, load_key(key_file), timeout_s=timeout_s) as link:
        ack = link.open(rate)
        link.send_stop()
    mode = "lock-step" if ack.flags & AckFlag.LOCKSTEP else "real time"

    def deg(values: Any, digits: int = 2) -> str:
        return ", ".join(f"{v:.{digits}f}" for v in np.rad2deg(values))

    ranges = ", ".join(f"{lo:g}..{hi:g}" for lo, hi in zip(np.rad2deg(ack.q_min).round(3),
                                                          np.rad2deg(ack.q_max).round(3),
                                                          strict=True))  # fmt: skip
    counters = ", ".join(f"{k} {v}" for k, v in zip(COUNTER_NAMES, ack.counters, strict=True))
    click.echo(f"robot at {address}: {ack.rate_hz:g} Hz, {mode}, watchdog "
               f"{ack.watchdog_ns / 1e6:g} ms, buffer {ack.buffer_ns / 1e6:g} ms, lead "
               f"{ack.lead_ns / 1e6:g} ms; "
               f"q = [{deg(ack.q)}] deg; range [{ranges}] deg; V_max [{deg(ack.v_max, 1)}] deg/s; "
               f"{counters}")  # fmt: skip
