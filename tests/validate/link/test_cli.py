"""``trajbench robot``: the server as a subprocess on 127.0.0.1, keys, ping; the key off argv."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tests.validate.link.cases import KEY, running_server, short_plan
from trajbench.cli import main
from trajbench.validate.link.client import stream_plan
from trajbench.validate.link.keys import KEY_ENV, write_key_file

START_TIMEOUT_S = 60.0
"""Longest wait for the server subprocess to print its address (imports MuJoCo, compiles)."""

EXIT_TIMEOUT_S = 10.0
"""Longest wait for the server subprocess to exit after SIGTERM."""

URL = re.compile(r"on (udp://\S+) ")


@pytest.fixture
def key_file(tmp_path) -> Path:
    return write_key_file(tmp_path / "link.key", KEY)


def _start(args: list[str], env: dict[str, str]) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "trajbench.cli", "robot", "serve", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    first: list[str] = []
    reader = threading.Thread(target=lambda: first.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(START_TIMEOUT_S)
    match = URL.search(first[0]) if first else None
    if match is None:
        proc.kill()
        raise AssertionError(f"server did not start: {first} {proc.stderr.read()}")
    return proc, match.group(1)


def _stop(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=EXIT_TIMEOUT_S)
    assert proc.returncode == 0, out
    return out


def test_served_subprocess_streams_a_plan_and_keeps_the_key_off_argv(key_file) -> None:
    plan = short_plan(1.0)
    home = ",".join(f"{v:.6f}" for v in np.rad2deg(plan.q[0]))
    env = {k: v for k, v in os.environ.items() if k != KEY_ENV}
    args = ["--key-file", str(key_file), "--port", "0", "--lockstep", "--home", home]
    proc, url = _start(args, env)
    try:
        cmdline = Path(f"/proc/{proc.pid}/cmdline").read_bytes()
        assert KEY.hex().encode() not in cmdline and KEY not in cmdline
        result = stream_plan(plan, url, key=KEY)
        assert result.stats.acked == result.stats.sent
        assert result.executed.n_samples == plan.n_samples
    finally:
        out = _stop(proc)
    assert f"applied {result.stats.sent}" in out, out
    assert re.search(r"^robot: [\d:.]+ session [0-9a-f]{16} opened by 127\.0\.0\.1:\d+ ", out, re.M)
    assert re.search(rf"ended \(STOP\): {result.stats.sent} setpoints applied, 0 refused", out), out


def test_there_is_no_key_option() -> None:
    runner = CliRunner()
    help_text = runner.invoke(main, ["robot", "serve", "--help"]).output
    assert "--key-file" in help_text
    assert not re.search(r"--key[\s=,]", help_text)
    result = runner.invoke(main, ["robot", "serve", "--key", KEY.hex()])
    assert result.exit_code == 2 and "No such option" in result.output


def test_serve_without_a_key_is_an_input_error(monkeypatch) -> None:
    monkeypatch.delenv(KEY_ENV, raising=False)
    result = CliRunner().invoke(main, ["robot", "serve", "--port", "0", "--duration-s", "0"])
    assert result.exit_code == 2
    assert "TRAJBENCH_LINK_KEY" in result.output


def test_keygen_and_ping(tmp_path, monkeypatch) -> None:
    runner = CliRunner()
    path = tmp_path / "new.key"
    assert runner.invoke(main, ["robot", "keygen", str(path)]).exit_code == 0
    assert oct(path.stat().st_mode & 0o777) == "0o600"
    assert runner.invoke(main, ["robot", "keygen", str(path)]).exit_code == 2, "no overwrite"
    env = {k: v for k, v in os.environ.items() if k != KEY_ENV}
    proc, url = _start(["--key-file", str(path), "--port", "0"], env)
    try:
        monkeypatch.setenv(KEY_ENV, path.read_text().splitlines()[-1])
        ping = runner.invoke(main, ["robot", "ping", url])
        assert ping.exit_code == 0, ping.output
        assert "100 Hz, real time, watchdog 50 ms" in ping.output
        monkeypatch.setenv(KEY_ENV, KEY.hex())  # another key: no answer
        wrong = runner.invoke(main, ["robot", "ping", url, "--timeout-s", "0.3"])
        assert wrong.exit_code == 1 and "no answer" in wrong.output
    finally:
        out = _stop(proc)
    assert re.search(r"bad_auth [1-9]", out), out


def test_proxy_command_forwards(key_file, monkeypatch) -> None:
    env = {k: v for k, v in os.environ.items() if k != KEY_ENV}
    proc, url = _start(["--key-file", str(key_file), "--port", "0"], env)
    target = url.removeprefix("udp://")
    proxy = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "trajbench.cli",
            "robot",
            "proxy",
            "--listen",
            "127.0.0.1:0",
            "--target",
            target,
            "--loss",
            "0.0",
            "--duration-s",
            "30",
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = proxy.stdout.readline()
        proxy_url = re.search(r"(udp://\S+)", line).group(1)
        monkeypatch.setenv(KEY_ENV, KEY.hex())
        ping = CliRunner().invoke(main, ["robot", "ping", proxy_url])
        assert ping.exit_code == 0, ping.output
    finally:
        proxy.send_signal(signal.SIGTERM)
        out, _ = proxy.communicate(timeout=EXIT_TIMEOUT_S)
        _stop(proc)
    assert "proxy: up: received" in out and proxy.returncode == 0


def _zero_key_file(tmp_path) -> str:
    path = tmp_path / "zero.key"
    path.write_text("00" * 32 + "\n")
    path.chmod(0o600)
    return str(path)


BAD_OPTIONS = {
    "serve port above 65535": ["serve", "--port", "70000"],
    "serve negative port": ["serve", "--port", "-1"],
    "serve huge port": ["serve", "--port", "99999999999999999999"],
    "serve empty host": ["serve", "--host", "", "--port", "0"],
    "serve unknown host": ["serve", "--host", "nohost.invalid", "--port", "0"],
    "serve NaN duration": ["serve", "--port", "0", "--duration-s", "nan"],
    "serve infinite duration": ["serve", "--port", "0", "--duration-s", "inf"],
    "serve negative duration": ["serve", "--port", "0", "--duration-s", "-1"],
    "serve NaN rate": ["serve", "--port", "0", "--rate", "nan"],
    "serve rate below range": ["serve", "--port", "0", "--rate", "50"],
    "serve huge watchdog": ["serve", "--port", "0", "--watchdog-ms", "1e300"],
    "serve negative watchdog": ["serve", "--port", "0", "--watchdog-ms", "-5"],
    "serve huge buffer": ["serve", "--port", "0", "--buffer-ms", "1e300"],
    "serve NaN buffer": ["serve", "--port", "0", "--buffer-ms", "nan"],
    "serve bad home": ["serve", "--port", "0", "--home", "a,b,c,d"],
    "serve missing key file": ["serve", "--port", "0", "--key-file", "{tmp}/none.key"],
    "serve key file under a file": ["serve", "--port", "0", "--key-file", "{key}/sub"],
    "serve key file is a folder": ["serve", "--port", "0", "--key-file", "{tmp}"],
    "serve binary key file": ["serve", "--port", "0", "--key-file", "{binary}"],
    "serve all-zero key": ["serve", "--port", "0", "--key-file", "{zero}"],
    "proxy negative seed": ["proxy", "--listen", "127.0.0.1:0", "--target", "127.0.0.1:9",
                            "--seed", "-1"],
    "proxy unknown target": ["proxy", "--listen", "127.0.0.1:0", "--target", "nohost.invalid:9"],
    "proxy port above 65535": ["proxy", "--listen", "127.0.0.1:70000", "--target", "127.0.0.1:9"],
    "proxy NaN duration": ["proxy", "--listen", "127.0.0.1:0", "--target", "127.0.0.1:9",
                           "--duration-s", "nan"],
    "proxy negative duration": ["proxy", "--listen", "127.0.0.1:0", "--target", "127.0.0.1:9",
                                "--duration-s", "-1"],
    "proxy huge delay": ["proxy", "--listen", "127.0.0.1:0", "--target", "127.0.0.1:9",
                         "--delay-ms", "1e300"],
    "proxy loss above one": ["proxy", "--listen", "127.0.0.1:0", "--target", "127.0.0.1:9",
                             "--loss", "1.5"],
    "keygen into a missing folder": ["keygen", "{tmp}/missing/link.key"],
    "keygen under a file": ["keygen", "{key}/sub"],
    "keygen empty path": ["keygen", ""],
    "keygen into a folder": ["keygen", "{tmp}"],
    "ping unknown host": ["ping", "udp://nohost.invalid:9870"],
    "ping bad IPv6 literal": ["ping", "udp://[zz]:9870"],
    "ping broadcast address": ["ping", "udp://255.255.255.255:9870"],
    "ping port above 65535": ["ping", "udp://127.0.0.1:70000"],
    "ping infinite timeout": ["ping", "udp://127.0.0.1:9", "--timeout-s", "inf"],
    "ping NaN timeout": ["ping", "udp://127.0.0.1:9", "--timeout-s", "nan"],
    "ping negative timeout": ["ping", "udp://127.0.0.1:9", "--timeout-s", "-1"],
    "ping rate below range": ["ping", "udp://127.0.0.1:9", "--rate", "5"],
    "ping NaN rate": ["ping", "udp://127.0.0.1:9", "--rate", "nan"],
    "ping all-zero key": ["ping", "udp://127.0.0.1:9", "--key-file", "{zero}"],
}  # fmt: skip
"""Bad values of every ``trajbench robot`` option: each must be one line on stderr and exit 2."""


@pytest.mark.parametrize("args", BAD_OPTIONS.values(), ids=BAD_OPTIONS.keys())
def test_bad_robot_options_are_one_line_and_exit_2(args, key_file, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(KEY_ENV, KEY.hex())
    binary = tmp_path / "binary.key"
    binary.write_bytes(bytes(range(256)))
    binary.chmod(0o600)
    names = {"tmp": tmp_path, "key": key_file, "binary": binary, "zero": _zero_key_file(tmp_path)}
    argv = ["robot", *(a.format(**names) for a in args)]
    if argv[1] in ("serve", "proxy") and "--duration-s" not in argv:
        argv += ["--duration-s", "0"]  # a value wrongly accepted must not serve forever
    before = sorted(p.name for p in tmp_path.rglob("*"))
    result = CliRunner().invoke(main, argv, catch_exceptions=False)
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("trajbench: error: "), result.stderr
    assert "Traceback" not in result.output and not result.stdout.strip(), result.output
    assert sorted(p.name for p in tmp_path.rglob("*")) == before, "nothing written"


def test_all_zero_key_is_refused_with_a_reason(tmp_path) -> None:
    result = CliRunner().invoke(
        main, ["robot", "serve", "--port", "0", "--key-file", _zero_key_file(tmp_path)]
    )
    assert result.exit_code == 2
    assert "all-zero" in result.stderr and "robot keygen" in result.stderr, result.stderr


def test_readable_key_file_is_a_clean_one_line_warning(key_file, monkeypatch) -> None:
    key_file.chmod(0o644)
    monkeypatch.delenv(KEY_ENV, raising=False)
    argv = ["robot", "ping", "udp://127.0.0.1:9", "--key-file", str(key_file), "--timeout-s", "0.2"]
    result = CliRunner().invoke(main, argv, catch_exceptions=False)
    warning = [ln for ln in result.stderr.splitlines() if "chmod 600" in ln]
    assert warning == [f"trajbench: warning: key file {key_file} is readable by group or others; "
                       f"run: chmod 600 {key_file}"], result.stderr  # fmt: skip
    assert "UserWarning" not in result.stderr and "keys.py" not in result.stderr, result.stderr


def test_ping_with_the_wrong_key_says_it_looks_like_no_robot(monkeypatch) -> None:
    with running_server(lockstep=True) as server:
        monkeypatch.setenv(KEY_ENV, bytes(range(1, 33)).hex())  # not the server's key
        result = CliRunner().invoke(main, ["robot", "ping", server.url, "--timeout-s", "0.3"])
        assert server.counters.bad_auth >= 1, result.output
    assert result.exit_code == 1
    assert "no answer" in result.stderr and "wrong key" in result.stderr, result.stderr
