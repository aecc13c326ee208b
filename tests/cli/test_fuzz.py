"""Fuzzing every command with bad values (Hypothesis): no traceback ever reaches the user, the exit
code is 2 (bad input), and nothing is written.

Each example sets one option of an otherwise valid command to a value from a domain that is
never valid (a non-positive period, a missing file, random bytes as a database). The default suite
runs a short budget; ``-m slow`` runs a long one (``FUZZ_EXAMPLES_SLOW`` a case).
"""

from __future__ import annotations

import shutil
import string
import tempfile
from collections.abc import Callable
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import REPO
from trajbench import registry
from trajbench.cli import main

FUZZ_EXAMPLES = 8
"""Examples a case in the default suite."""

FUZZ_EXAMPLES_SLOW = 150
"""Examples a case under ``-m slow``."""

TRAIN = ("train-ppo", "--subjects", "DEMO01", "--no-progress")

BASE_RUN = ("run", "--planners", "quintic", "--subjects", "DEMO01", "--no-progress", "--no-report")

WORDS = st.text(alphabet=string.ascii_letters + string.digits + "-_./: ,", min_size=1, max_size=24)
NOT_A_NUMBER = WORDS.filter(lambda s: not _is_number(s))
JUNK_BYTES = st.binary(min_size=1, max_size=4096)
JUNK_TOML = st.text(max_size=400)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _not_a_planner(text: str) -> bool:
    names = {s.name for s in registry.specs(everything=True)} | {"all"}
    items = [t.strip() for t in text.split(",")]
    return not all(
        i in names or i in {s.id for s in registry.specs(everything=True)} for i in items
    )


class Sandbox:
    """A fresh folder an example: files the case writes, and the results folder it must not."""

    def __init__(self) -> None:
        self.root = Path(tempfile.mkdtemp(prefix="trajbench-fuzz-"))
        self.out = self.root / "out"

    def file(self, name: str, content: bytes | str) -> str:
        path = self.root / name
        if isinstance(content, str):
            path.write_text(content, encoding="utf-8")
        else:
            path.write_bytes(content)
        return str(path)

    def close(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)


def check_refused(make_args: Callable[[Sandbox], list[str]]) -> None:
    box = Sandbox()
    try:
        args = make_args(box)
        result = CliRunner().invoke(main, args)
        assert result.exception is None or isinstance(result.exception, SystemExit), (
            f"{args}: a traceback reached the user: {result.exception!r}"
        )
        assert result.exit_code == 2, f"{args}: exit {result.exit_code}: {result.output}"
        assert "Traceback" not in result.output, result.output
        assert not box.out.exists(), f"{args}: wrote {sorted(box.out.rglob('*'))}"
    finally:
        box.close()


CASES: dict[str, tuple[st.SearchStrategy, Callable[[Sandbox, object], list[str]]]] = {
    "run --planners": (
        WORDS.filter(_not_a_planner),
        lambda b, v: [*BASE_RUN, "--planners", str(v), "--out", str(b.out)],
    ),
    "run --seeds": (
        st.integers(max_value=0).map(str) | NOT_A_NUMBER,
        lambda b, v: [*BASE_RUN, "--seeds", str(v), "--out", str(b.out)],
    ),
    "run --dt": (
        st.floats(max_value=0.0).map(str) | st.sampled_from(["nan", "inf", "-inf"]) | NOT_A_NUMBER,
        lambda b, v: [*BASE_RUN, "--dt", str(v), "--out", str(b.out)],
    ),
    "run --keypoints": (
        st.integers(max_value=1).map(str) | st.integers(10**6, 10**9).map(str) | NOT_A_NUMBER,
        lambda b, v: [*BASE_RUN, "--keypoints", str(v), "--out", str(b.out)],
    ),
    "run --dataset": (
        WORDS.filter(lambda s: s.strip() not in ("demo", "")),
        lambda b, v: [*BASE_RUN, "--dataset", f"{b.root}/{v}", "--out", str(b.out)],
    ),
    "run --subjects": (
        WORDS.filter(lambda s: "DEMO0" not in s),
        lambda b, v: [*BASE_RUN, "--subjects", str(v), "--out", str(b.out)],
    ),
    "run --side": (
        WORDS.filter(lambda s: s not in ("L", "R")),
        lambda b, v: [*BASE_RUN, "--side", str(v), "--out", str(b.out)],
    ),
    "run --patient (bytes)": (
        JUNK_BYTES,
        lambda b, v: [*BASE_RUN, "--patient", b.file("p.toml", v), "--out", str(b.out)],
    ),
    "run --patient (TOML)": (
        JUNK_TOML.filter(lambda s: s.strip() != ""),
        lambda b, v: [*BASE_RUN, "--patient", b.file("p.toml", v), "--out", str(b.out)],
    ),
    "run --robot": (
        JUNK_BYTES,
        lambda b, v: [*BASE_RUN, "--robot", b.file("r.toml", v), "--out", str(b.out)],
    ),
    "run --workers": (
        st.integers(max_value=0).map(str) | NOT_A_NUMBER,
        lambda b, v: [*BASE_RUN, "--workers", str(v), "--out", str(b.out)],
    ),
    "run --validate mujoco --drive": (
        WORDS,
        lambda b, v: [*BASE_RUN, "--validate", "mujoco", "--drive", str(v), "--out", str(b.out)],
    ),
    "run --out under a file": (
        WORDS,
        lambda b, v: [*BASE_RUN, "--out", str(Path(b.file("f", "x")) / "sub" / str(v).strip("/"))],
    ),
    "export RESULTS (bytes)": (
        JUNK_BYTES,
        lambda b, v: ["export", b.file("results.sqlite", v), "--out", str(b.out / "m.csv")],
    ),
    "report RESULTS (bytes)": (
        JUNK_BYTES,
        lambda b, v: ["report", b.file("results.sqlite", v), "--out", str(b.out)],
    ),
    "check --baseline (bytes)": (
        JUNK_BYTES,
        lambda b, v: ["check", str(REPO / "no-results-here"), "--baseline", b.file("b.json", v)],
    ),
    "validate RESULTS (bytes)": (
        JUNK_BYTES,
        lambda b, v: ["validate", b.file("results.sqlite", v)],
    ),
    "sweep CONFIG (TOML)": (
        JUNK_TOML,
        lambda b, v: ["sweep", b.file("s.toml", v), "--out", str(b.out)],
    ),
    "train-ppo --ablation": (
        WORDS.filter(lambda s: s not in ("tracking", "full")),
        lambda b, v: [*TRAIN, "--ablation", str(v), "--out", str(b.out)],
    ),
    "data angles MARKERS (bytes)": (
        JUNK_BYTES,
        lambda b, v: ["data", "angles", b.file("m.csv", v), "--out", str(b.out / "a.csv")],
    ),
    "robot serve --port": (
        st.integers(65536, 10**7).map(str) | st.integers(max_value=-1).map(str) | NOT_A_NUMBER,
        lambda b, v: ["robot", "serve", "--port", str(v), "--duration-s", "0.1"],
    ),
}


def _run_case(name: str, examples: int) -> None:
    strategy, make = CASES[name]

    quiet = [HealthCheck.too_slow, HealthCheck.filter_too_much]

    @settings(max_examples=examples, deadline=None, derandomize=True, database=None,
              suppress_health_check=quiet)  # fmt: skip
    @given(value=strategy)
    def fuzz(value: object) -> None:
        check_refused(lambda box: make(box, value))

    fuzz()


@pytest.mark.parametrize("name", list(CASES))
def test_bad_values_are_refused(name: str) -> None:
    _run_case(name, FUZZ_EXAMPLES)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_bad_values_are_refused_long(name: str) -> None:
    _run_case(name, FUZZ_EXAMPLES_SLOW)
