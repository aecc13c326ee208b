"""Time of ``trajbench report`` on a demo run: the report as it was, and as it is now.

Makes a demo run once (``trajbench run --planners quintic,spline,casadi-minjerk --no-report``:
3 subjects x 5 trials, plans in about 2 s), then times, interleaved and each in a fresh process
as a user runs it (imports included):

- ``before``: the report of the code at ``--before REV`` (default: the last commit whose report
  embedded PNG and wrote SVG and PDF files, with mathtext tick labels), run from a copy of that
  commit's tree made with ``git archive`` (skipped with ``--before none``);
- ``all formats``: this code with ``--formats svg,pdf,png``, every figure file asked for;
- ``serial``: this code's default with its figures drawn in the report's own process
  (``TRAJBENCH_REPORT_WORKERS=0``);
- ``default``: this code's default, the SVG alone (embedded and written), its pooled motion
  figures and subject sheets drawn by two forked worker processes;
- with ``--workers 1,3``, the default with that many figure workers as well.

Then the start-up of the CLI, ``trajbench --help`` (its imports), of the code as it was and now.

Prints per variant the wall time and the CPU time of the process (user + system; the machine
may be shared, and CPU time shows what load did to the wall time), median and minimum over the
repeats, and the files written; then the default's ratios to the others, from the medians. The
target: the default at most 0.2x the time of the report as it was.

Run: ``python benchmarks/report.py [--repeats 3] [--planners ...] [--before REV|none]
[--workers 1]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

BEFORE_REV = "fa009c899d5df585cd60eed8696784f6e0088b70"
"""The last commit of the report with PNG + SVG + PDF figures and mathtext tick labels."""

PLANNERS = "quintic,spline,casadi-minjerk"

WORKERS_ENV = "TRAJBENCH_REPORT_WORKERS"
"""The report's figure workers (0: none), as ``trajbench.report.workers`` reads it."""

TARGET = 0.2
"""The default's time, at most this fraction of the report as it was."""

PACKAGE_DIRS = {"planners": "planners", "metrics": "metrics", "resources": "data"}
"""Sub-packages of ``trajbench`` that live in other folders of the tree (pyproject's
``package-dir``)."""


@dataclass
class Variant:
    """One way of writing the report, and its measurements."""

    name: str
    command: list[str]
    env: dict[str, str] = field(default_factory=dict)
    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    files: str = ""


def _cli(extra_path: Path | None = None) -> list[str]:
    """The ``trajbench`` CLI as a command, of this tree or of the tree at ``extra_path``."""
    if extra_path is None:
        return [sys.executable, "-m", "trajbench.cli"]
    code = (
        f"import sys; sys.path.insert(0, {str(extra_path)!r}); import trajbench.cli as c; c.main()"
    )
    return [sys.executable, "-c", code]


def before_tree(rev: str, folder: Path) -> Path:
    """An importable copy of the package at commit ``rev``: ``folder/pkg/trajbench`` holding the
    commit's ``trajbench/`` with ``planners/``, ``metrics/`` and ``data/`` linked in as they
    are installed. Returns ``folder/pkg``."""
    src = folder / "src"
    src.mkdir(parents=True)
    archive = subprocess.run(
        ["git", "-C", str(REPO), "archive", rev, "trajbench", *PACKAGE_DIRS.values()],
        check=True,
        capture_output=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    package = folder / "pkg" / "trajbench"
    package.mkdir(parents=True)
    for entry in (src / "trajbench").iterdir():
        (package / entry.name).symlink_to(entry)
    for name, source in PACKAGE_DIRS.items():
        (package / name).symlink_to(src / source)
    probe = (f"import sys; sys.path.insert(0, {str(folder / 'pkg')!r});"
             " import trajbench.report.writer as w; print(w.__file__)")  # fmt: skip
    where = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True,
                           text=True).stdout.strip()  # fmt: skip
    if not where.startswith(str(folder)):
        sys.exit(f"the copy of {rev} is not the one imported ({where})")
    return folder / "pkg"


def as_schema_2(results: Path, copy: Path) -> Path:
    """A copy of a results folder as the report as it was reads it: schema version 2 (the
    experiment without its stored limits, the trials without their task) and each ppo run's
    parameters as they were stored then (``dt`` and the whole training config, which the typed
    settings now give). Returns the copy."""
    from trajbench.store import stored_settings

    shutil.copytree(results, copy)
    conn = sqlite3.connect(copy / "results.sqlite")
    with conn:
        conn.execute("ALTER TABLE experiment DROP COLUMN limits_json")
        conn.execute("ALTER TABLE trial DROP COLUMN task")
        conn.execute("UPDATE meta SET value = '2' WHERE key = 'schema_version'")
        rows = conn.execute("SELECT id, planner_id, params_json FROM run").fetchall()
        for run_id, planner_id, params in rows:
            settings = stored_settings(planner_id, json.loads(params))
            if settings is not None and hasattr(settings, "ppo_config"):
                old = {"dt": settings.dt, "config": settings.ppo_config().to_dict()}
                conn.execute("UPDATE run SET params_json = ? WHERE id = ?",
                             (json.dumps(old), run_id))  # fmt: skip
    conn.close()
    return copy


def timed_run(
    command: list[str], cwd: Path, env: dict[str, str] | None = None
) -> tuple[float, float]:
    """(wall [s], CPU of the child and its workers, user + system [s]) of one command, which
    must succeed; ``env`` is added to the environment."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True,
                          env={**os.environ, **(env or {})})  # fmt: skip
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        sys.exit(f"failed: {' '.join(command)}\n{done.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def describe_files(out: Path) -> str:
    """What a report wrote: the HTML's size and the figure files per format."""
    figures = sorted((out / "figures").iterdir()) if (out / "figures").is_dir() else []
    per_format: dict[str, int] = {}
    for path in figures:
        per_format[path.suffix[1:]] = per_format.get(path.suffix[1:], 0) + 1
    counts = ", ".join(f"{n} {fmt.upper()}" for fmt, n in sorted(per_format.items()))
    size = (out / "report.html").stat().st_size / 1e6
    return f"report.html {size:.1f} MB; figures/: {counts or 'none'}"


def _worker_counts(text: str) -> list[int]:
    """The worker counts of ``--workers`` ("1,3"), each a whole number >= 1."""
    counts = [part.strip() for part in text.split(",") if part.strip()]
    if not all(c.isdigit() and int(c) >= 1 for c in counts):
        sys.exit(f"--workers: comma-separated whole numbers >= 1, got {text!r}")
    return [int(c) for c in counts]


def main() -> None:
    """Make the demo run, time the report variants interleaved, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of each variant")
    parser.add_argument("--planners", default=PLANNERS, help="planners of the demo run")
    parser.add_argument("--before", default=BEFORE_REV, help="commit of the report as it was")
    parser.add_argument("--workers", default="",
                        help="comma-separated figure worker counts to time besides the default's"
                             " (e.g. 1,3)")  # fmt: skip
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="trajbench-report-bench-"))
    try:
        demo = work / "demo"
        wall, _cpu = timed_run([*_cli(), "run", "--planners", args.planners, "--no-report",
                                "--no-progress", "--out", str(demo)], work)  # fmt: skip
        print(f"demo run ({args.planners}): {wall:.1f} s")
        variants = []
        if args.before != "none":
            old = before_tree(args.before, work / "before")
            old_demo = as_schema_2(demo, work / "demo-schema-2")
            variants.append(Variant(f"before ({args.before[:7]}: PNG + SVG + PDF, mathtext)",
                                    [*_cli(old), "report", str(old_demo)]))  # fmt: skip
        every = [*_cli(), "report", str(demo), "--formats", "svg,pdf,png"]
        variants.append(Variant("all formats (--formats svg,pdf,png)", every))
        variants.append(Variant("serial (default, TRAJBENCH_REPORT_WORKERS=0)",
                                [*_cli(), "report", str(demo)], {WORKERS_ENV: "0"}))  # fmt: skip
        for count in _worker_counts(args.workers):
            variants.append(
                Variant(
                    f"default with {count} figure worker(s)",
                    [*_cli(), "report", str(demo)],
                    {WORKERS_ENV: str(count)},
                )
            )
        variants.append(Variant("default (SVG)", [*_cli(), "report", str(demo)]))
        helps = [Variant("now", [*_cli(), "--help"])]
        if args.before != "none":
            helps.insert(0, Variant(f"before ({args.before[:7]})", [*_cli(old), "--help"]))
        print(f"load average at the start: {os.getloadavg()[0]:.1f} ({os.cpu_count()} CPUs)")
        for repeat in range(args.repeats):
            for i, variant in enumerate(variants):
                out = work / f"out-{i}-{repeat}"
                wall, cpu = timed_run([*variant.command, "--out", str(out)], work, variant.env)
                variant.wall.append(wall)
                variant.cpu.append(cpu)
                variant.files = describe_files(out)
                shutil.rmtree(out)
            for variant in helps:
                wall, cpu = timed_run(variant.command, work)
                variant.wall.append(wall)
                variant.cpu.append(cpu)
        print(f"load average at the end: {os.getloadavg()[0]:.1f} ({os.cpu_count()} CPUs)")
        print(f"\n{'report':<48} {'wall med/min [s]':>17} {'CPU med/min [s]':>16}  files")
        for v in variants:
            print(f"{v.name:<48} {statistics.median(v.wall):>8.1f} /{min(v.wall):>6.1f}"
                  f"  {statistics.median(v.cpu):>8.1f} /{min(v.cpu):>5.1f}  {v.files}")  # fmt: skip
        columns = f"{'wall med/min [s]':>17} {'CPU med/min [s]':>16}"
        print(f"\n{'trajbench --help (start-up)':<48} {columns}")
        for v in helps:
            print(f"{v.name:<48} {statistics.median(v.wall):>8.2f} /{min(v.wall):>6.2f}"
                  f"  {statistics.median(v.cpu):>8.2f} /{min(v.cpu):>5.2f}")  # fmt: skip
        default = variants[-1]
        print()
        for other in variants[:-1]:
            wall_ratio = statistics.median(default.wall) / statistics.median(other.wall)
            cpu_ratio = statistics.median(default.cpu) / statistics.median(other.cpu)
            print(f"default / {other.name}: wall {wall_ratio:.2f}x, CPU {cpu_ratio:.2f}x")
        if args.before != "none":
            before = variants[0]
            for what, ours, theirs in (("wall", default.wall, before.wall),
                                       ("CPU", default.cpu, before.cpu)):  # fmt: skip
                ratio = statistics.median(ours) / statistics.median(theirs)
                verdict = "met" if ratio <= TARGET else "NOT met"
                print(f"target, default at most {TARGET}x the report as it was ({what}):"
                      f" {ratio:.2f}x, {verdict}")  # fmt: skip
    finally:
        if args.keep:
            print(f"kept: {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
