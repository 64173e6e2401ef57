"""The lean install: jupedsim comes without its viewer's PySide6 and VTK (README, ``.ci/run``), rho-bench
declares what ``import jupedsim`` needs, nothing else pulls PySide6 or VTK back, and a missing jupedsim
is one line naming the install command."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from rho_bench.report.constraints import dependency_closure
from rho_bench.worlds._check_jupedsim import INSTALL_JUPEDSIM

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
#: What jupedsim declares for its viewer (jupedsim_visualizer) only.
VIEWER = {"pyside6", "vtk"}
HEAVY = {"pyside6", "pyside6-essentials", "pyside6-addons", "pyside6-webengine", "shiboken6", "vtk"}


def _declared() -> list[Requirement]:
    reqs = [Requirement(r) for r in PROJECT["dependencies"]]
    for extra in PROJECT.get("optional-dependencies", {}).values():
        reqs += [Requirement(r) for r in extra]
    return reqs


def test_nothing_we_declare_pulls_the_viewer_back():
    names = {canonicalize_name(r.name) for r in _declared()}
    assert "jupedsim" not in names  # installed with --no-deps
    # followed through what is installed here, with every extra we name
    closure = dependency_closure([str(r) for r in _declared()])
    assert closure and not HEAVY & set(closure), sorted(HEAVY & set(closure))


def test_the_install_commands_install_jupedsim_without_deps():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    for text in (readme, ci):
        assert "--no-deps 'pyrvo>=0.4.3' 'jupedsim>=1.2'" in text
    assert INSTALL_JUPEDSIM == "pip install --no-deps 'jupedsim>=1.2'"


def _jupedsim_requires() -> list[str]:
    try:
        return metadata.requires("jupedsim") or []
    except metadata.PackageNotFoundError:
        return []


@pytest.mark.skipif(not _jupedsim_requires(), reason="jupedsim is not installed")
def test_what_jupedsim_needs_apart_from_its_viewer_is_our_dependency():
    ours = {canonicalize_name(Requirement(r).name): Requirement(r) for r in PROJECT["dependencies"]}
    needs = [Requirement(r) for r in _jupedsim_requires()]
    runtime = [r for r in needs if r.marker is None and canonicalize_name(r.name) not in VIEWER]
    assert {canonicalize_name(r.name) for r in runtime} >= {"numpy", "shapely"}
    for r in runtime:
        name = canonicalize_name(r.name)
        assert name in ours, f"jupedsim needs {r}; declare it in pyproject"
        installed = metadata.version(name)
        assert r.specifier.contains(installed) and ours[name].specifier.contains(installed)
    # and the package imports with them alone (the viewer's libraries never load)
    code = "import sys, jupedsim; print(sorted(m for m in ('PySide6', 'vtk') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


_WITHOUT_JUPEDSIM = "import sys; sys.modules['jupedsim'] = None\n"  # `import jupedsim` fails as if absent


def test_a_missing_jupedsim_is_one_line_naming_the_install_command():
    code = (
        _WITHOUT_JUPEDSIM + "from rho_bench.cli import main; raise SystemExit(main(['plan', '--seed', '1']))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and proc.stdout == ""
    err = proc.stderr.strip()
    assert err.count("\n") == 0 and err.startswith("rho-bench plan: error: jupedsim")
    assert INSTALL_JUPEDSIM in err
    code = _WITHOUT_JUPEDSIM + (
        "try:\n    import rho_bench.worlds\nexcept ModuleNotFoundError as e:\n    print(e.name, '|', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    name, _, msg = out.stdout.strip().partition(" | ")
    assert name == "jupedsim" and INSTALL_JUPEDSIM in msg
