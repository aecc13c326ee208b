"""The built wheel holds every module and resource of the source tree, and each module imports from
it in a fresh virtual environment (not through the editable install's import hook, which would
find a package that ``pyproject.toml`` forgot to list)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

from tests.helpers import REPO

IMPORT_ALL = """
import importlib, pkgutil, sys
import trajbench
assert trajbench.__file__.startswith(sys.argv[1]), trajbench.__file__
names = [m.name for m in pkgutil.walk_packages(trajbench.__path__, "trajbench.")]
for name in names:
    importlib.import_module(name)
print(len(names))
"""


def _package_folders() -> list[str]:
    """The source folders pyproject's ``package-dir`` maps into the package."""
    doc = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    return sorted(set(doc["tool"]["setuptools"]["package-dir"].values()))


def _source_files() -> set[str]:
    """Installed paths (``trajbench/planners/quintic.py``) of every module and resource the
    source tree maps into the package, from pyproject's ``package-dir`` and ``package-data``."""
    doc = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    setuptools = doc["tool"]["setuptools"]
    mapped = setuptools["package-dir"]
    data = setuptools.get("package-data", {})
    out: set[str] = set()
    for package, folder in sorted(mapped.items(), key=lambda kv: kv[0].count(".")):
        root = REPO / folder
        inner = {p.split(".", 1)[1] for p in mapped if p != package and p.startswith("trajbench.")}
        for path in root.rglob("*"):
            rel = path.relative_to(root)
            if package == "trajbench" and rel.parts and rel.parts[0] in inner:
                continue  # a mapped sub-package: counted from its own folder
            if "__pycache__" in rel.parts or not path.is_file():
                continue
            sub = ".".join([package, *rel.parent.parts]) if rel.parent.parts else package
            patterns = data.get(sub, [])
            if path.suffix == ".py" or any(path.match(p) for p in patterns):
                out.add("/".join([*package.split("."), *rel.parts]))
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    source = tmp_path_factory.mktemp("source")  # a clean copy: setuptools reuses a build/ folder
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, source / name)
    for folder in {f for f in _package_folders()}:
        shutil.copytree(REPO / folder, source / folder,
                        ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    env = {**os.environ, "PIP_NO_INPUT": "1"}
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(out), str(source)],
        check=True, cwd=source, env=env, timeout=300,
    )  # fmt: skip
    (found,) = out.glob("trajbench-*.whl")
    return found


def test_the_wheel_holds_every_module_and_resource(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as zf:
        inside = {n for n in zf.namelist() if not n.startswith("trajbench-")}
    missing = sorted(_source_files() - inside)
    assert not missing, f"not in the wheel (add the package to pyproject's packages): {missing}"


def test_every_module_imports_from_the_wheel_in_a_fresh_venv(wheel: Path, tmp_path: Path) -> None:
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    where = "import sysconfig; print(sysconfig.get_path('purelib'))"
    site = subprocess.run([str(python), "-c", where], check=True, capture_output=True,
                          text=True).stdout.strip()  # fmt: skip
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)  # a pure-Python wheel installs by unpacking it into site-packages
    # The dependencies come from this interpreter's site-packages as a plain path: its .pth
    # files (the editable install's import hook among them) are not run.
    (Path(site) / "deps.pth").write_text(sysconfig.get_path("purelib") + "\n", encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    result = subprocess.run([str(python), "-c", IMPORT_ALL, site], capture_output=True,
                            text=True, cwd=tmp_path, env=env, timeout=300)  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert int(result.stdout.split()[-1]) > 100, result.stdout
