"""The README's commands work in the order the README gives them, each run in a short form
(fewer planners, subjects and trials; the robot server in lock-step on a free port)."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
import threading
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from tests.helpers import REPO
from trajbench.cli import main

README = REPO / "README.md"
BASELINE = REPO / "reports" / "baseline" / "demo.json"
SERVER_START_TIMEOUT_S = 60.0
DEMO_FILE = REPO / "data" / "demo" / "DEMO01DR1angles.csv"
"""One demo trial, for the commands that train a policy per trial."""


def readme_commands() -> list[str]:
    """The ``trajbench`` commands of the README's "Using it" block, in order (``a && b`` is two,
    a trailing ``&`` stays on the command)."""
    text = README.read_text(encoding="utf-8")
    block = text.split("## Using it", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    out = []
    for line in block.splitlines():
        line = re.sub(r"\s+#\s.*$", "", line).strip()
        if line.startswith("trajbench"):
            out += [part.strip() for part in line.split(" && ")]
    return out


def _has(args: list[str], flag: str) -> bool:
    return flag in args


def _replace(args: list[str], flag: str, value: str) -> list[str]:
    if flag in args:
        i = args.index(flag)
        return [*args[: i + 1], value, *args[i + 2 :]]
    return [*args, flag, value]


def short_form(args: list[str], shared: Path, tmp: Path) -> list[str]:
    """The short version of one README command (the same command and options, less work)."""
    args = [a.replace("../shared/data", str(shared)) for a in args]
    args = [re.sub(r"^examples/", f"{REPO}/examples/", a) for a in args]
    command = args[1]
    if command == "run":
        if _has(args, "--planners") and args[args.index("--planners") + 1] == "all":
            args = _replace(args, "--planners", "quintic,spline")
        dataset = args[args.index("--dataset") + 1] if _has(args, "--dataset") else "demo"
        if dataset == "demo" and not _has(args, "--ablation"):
            args += ["--subjects", "DEMO01"]
        if dataset.startswith("ue-adl:"):
            args += ["--subjects", "ADL001", "--side", "R"]
        if _has(args, "--ablation"):  # four policies a trial: one trial, the quick budget
            args = _replace(_replace(args, "--profile", "quick"), "--dataset", str(DEMO_FILE))
        args += ["--no-report", "--no-progress"]  # the README's `report` command writes it
    elif command == "validate":
        args += ["--no-progress", "--no-render", "--no-report"]  # `report` is tested once
        if _has(args, "--link"):  # streaming is in real plan time: the one-trial table run
            args = [*[a if a != "reports/latest" else "reports/table" for a in args],
                    "--planners", "spline"]  # fmt: skip
    elif command == "sweep":
        doc = tomllib.loads(Path(args[2]).read_text(encoding="utf-8"))
        doc["seeds"] = 1
        doc["dataset"] = str(DEMO_FILE)  # one trial
        doc.pop("subjects", None)
        top = [f"{k} = {json.dumps(v)}" for k, v in doc.items() if k != "space"]
        space = [f'"{k}" = {json.dumps(v[:1])}' for k, v in doc["space"].items()]  # one point
        small = tmp / "sweep.toml"
        small.write_text("\n".join([*top, "[space]", *space]) + "\n", encoding="utf-8")
        args = [*args[:2], str(small), *args[3:]]
        args = [*_replace(args, "--workers", "1"), "--no-progress"]
    elif command == "suite":  # one task, one subject and arm, two planners
        args = _replace(_replace(args, "--planners", "quintic,spline"), "--tasks", "drinking")
        args += ["--subjects", "ADL001", "--side", "R", "--no-progress"]
    elif command == "train-ppo":
        args = [*_replace(args, "--dataset", str(DEMO_FILE)), "--no-progress"]
    return args


def test_the_readme_lists_commands() -> None:
    commands = readme_commands()
    assert len(commands) >= 15
    wanted = {"run", "check", "report", "export", "validate", "robot", "sweep", "train-ppo",
              "data", "list", "suite"}  # fmt: skip
    assert {c.split()[1] for c in commands} >= wanted


def test_the_run_before_the_gate_validates_as_its_baseline_did() -> None:
    """The committed baseline holds MuJoCo metrics: the README's run before `check` must
    replay its plans on MuJoCo, or the gate fails with nothing wrong."""
    doc = json.loads(BASELINE.read_text(encoding="utf-8"))
    sources = {m.split(":")[0] for p in doc["planners"].values() for m in p["metrics"] if ":" in m}
    commands = readme_commands()
    check = next(i for i, c in enumerate(commands) if c.split()[1] == "check")
    run = next(c for c in reversed(commands[:check]) if c.split()[1] == "run")
    for source in sources:
        assert f"--validate {source}" in run, (source, run)


def _start_server(args: list[str]) -> tuple[subprocess.Popen[str], str]:
    """``trajbench robot serve`` in lock-step on a free port; (process, its address)."""
    cmd = [sys.executable, "-m", "trajbench.cli", *args[1:], "--port", "0", "--lockstep",
           "--duration-s", "240"]  # fmt: skip
    server = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    first: list[str] = []
    stdout = server.stdout
    reader = threading.Thread(target=lambda: first.append(stdout.readline() if stdout else ""))
    reader.start()
    reader.join(SERVER_START_TIMEOUT_S)
    match = re.search(r"udp://[0-9.]+:[0-9]+", first[0] if first else "")
    assert match, f"server did not start: {first}"
    return server, match.group(0)


def test_every_readme_command_in_order(shared_data: Path, tmp_path: Path,
                                       monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    baseline = tmp_path / "baseline.json"
    server: subprocess.Popen[str] | None = None
    address = ""
    try:
        for line in readme_commands():
            args = shlex.split(line.rstrip("&").strip())
            if args[1:3] == ["robot", "serve"]:
                server, address = _start_server(args)
                continue
            args = short_form(args, shared_data, tmp_path)
            if address:
                args = [a.replace("udp://127.0.0.1:9870", address) for a in args]
            if args[1] == "check":  # the committed baseline is of the full run
                args = _replace(args, "--baseline", str(baseline))
                update = CliRunner().invoke(main, [*args[1:], "--update"])
                assert update.exit_code == 0, update.output
            result = CliRunner().invoke(main, args[1:])
            assert result.exit_code == 0, f"{' '.join(args)}\n{result.output}"
    finally:
        if server is not None:
            server.terminate()
            server.communicate(timeout=10)
    assert (tmp_path / "reports" / "latest" / "figures" / "fig-angles.pdf").is_file()
    assert (tmp_path / "reports" / "latest" / "trajectories" / "index.csv").is_file()
    assert (tmp_path / "a.csv").is_file()
