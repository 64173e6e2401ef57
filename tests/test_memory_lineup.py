"""The memory line-up: its floor (no world imported), aliases declared as aliases, plug-in memories."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from memory import PPUM, FreMEn, Grid, OfflineMemory, OfflineOnly
from rho_bench.cli import main
from rho_bench.experiments.config import validate_specs
from rho_bench.experiments.spec import RunSpec
from rho_bench.memory_lineup import (
    CHOSEN_READING,
    MEMORIES,
    OLMS,
    PPUM_READINGS,
    PRINTED_READING,
    SHARED_READING,
    MemoryKind,
    build_memories,
)
from rho_bench.registry import Alias, Registry

ROOT = Path(__file__).resolve().parents[1]
GRID = Grid((0.0, 0.0), 1.0, (8, 8))

#: alias → target, as the line-up declares them (the targets are readings of the grid).
ALIASES = {
    "ppum": PRINTED_READING.name,
    "ppum-shared": SHARED_READING.name,
    "ppum-occupancy": "ppum-occ-eq26-g1-fresh",
    "ppum-ageing": "ppum-norm-eq26-g1-aged",
    "ppum-occupancy-ageing": "ppum-occ-eq26-g1-aged",
    "ppum-mean-balance": "ppum-norm-mean-g1-fresh",
    "ppum-occupancy-mean-balance": "ppum-occ-mean-g1-fresh",
    "ppum-chosen": CHOSEN_READING.name,
}


def _olm() -> OfflineMemory:
    frames = np.random.default_rng(3).poisson(0.3, (20, *GRID.shape)).astype(float)
    return OfflineMemory(GRID, FreMEn(order=0).fit(np.arange(20.0), frames))


def test_registry_alias_resolves_on_lookup_and_is_listed_as_one():
    reg: Registry[str] = Registry("thing", "rho_bench.h21_no_such_group")
    reg.alias("short", "long-name", "the old name")  # the target may come later
    reg.add("long-name", "entry")
    reg.add("other", "entry 2")
    assert reg.names() == ["short", "long-name", "other"]
    assert reg.get("short") == "entry" and "short" in reg and len(reg) == 3
    assert reg.aliases() == {"short": Alias("long-name", "the old name")}
    with pytest.raises(ValueError, match=r"^thing: 'short' is registered twice"):
        reg.add("short", "x")
    with pytest.raises(ValueError, match=r"^thing: 'other' is registered twice"):
        reg.alias("other", "long-name")


@pytest.mark.parametrize(
    ("target", "why"), [("missing", "not a built-in"), ("short", "an alias itself")]
)
def test_a_broken_alias_fails_its_lookup_naming_it(target, why):
    reg: Registry[str] = Registry("thing", "rho_bench.h21_no_such_group")
    reg.add("real", "entry")
    reg.alias("short", "real")
    reg.alias("bad", target)
    with pytest.raises(ValueError, match=rf"^thing: alias 'bad' points at '{target}', which is {why}$"):
        reg.get("real")


def test_the_line_up_declares_its_aliases_and_every_name_still_works():
    declared = {n: a.target for n, a in MEMORIES.aliases().items()}
    assert declared == ALIASES
    for name, target in ALIASES.items():
        assert MEMORIES.get(name) is MEMORIES.get(target)
        assert target not in MEMORIES.aliases()
    names = MEMORIES.names()
    assert len(names) == 44 and len(names) - len(declared) == 36  # 36 distinct memories
    assert {r.name for r in PPUM_READINGS} <= set(names) - set(declared)
    assert OLMS.aliases() == {}


def test_an_alias_builds_the_memory_its_old_definition_built():
    """The aliases replaced explicit definitions; those, written out, give the same maps."""
    olm = _olm()

    def wm():
        from memory import WorkingMemory

        return WorkingMemory(GRID, person_sigma=0.5)

    old = {
        "ppum": PPUM(olm, working_memory=wm()),
        "ppum-shared": PPUM(olm, normaliser="shared", working_memory=wm()),
        "ppum-occupancy": PPUM(olm, mode="occupancy", working_memory=wm()),
        "ppum-ageing": PPUM(olm, ageing_tau=30.0, working_memory=wm()),
        "ppum-occupancy-ageing": PPUM(olm, mode="occupancy", ageing_tau=30.0, working_memory=wm()),
        "ppum-mean-balance": PPUM(olm, balance_rule="mean", working_memory=wm()),
        "ppum-occupancy-mean-balance": PPUM(olm, mode="occupancy", balance_rule="mean", working_memory=wm()),
        "ppum-chosen": PPUM(olm, mode="peak", ageing_tau=30.0, working_memory=wm()),
    }
    new = build_memories(olm, list(old), person_sigma=0.5)
    fov = GRID.disc_mask([4.0, 4.0], 3.0)
    for t in range(4):
        for m in (*old.values(), *new.values()):
            m.observe([[4.2, 4.1], [5.5, 3.3]], fov, float(t))
    maps = {k: np.stack([m.distribution(5.0).values, m.distribution(60.0).values]) for k, m in old.items()}
    for name, m in new.items():
        got = np.stack([m.distribution(5.0).values, m.distribution(60.0).values])
        np.testing.assert_array_equal(got, maps[name], err_msg=name)
    assert not np.array_equal(maps["ppum"], maps["ppum-chosen"])  # two memories, two maps


def _listed_memories(capsys) -> dict[str, str]:
    """``rho-bench list``'s memories section: name → description."""
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    lines = out.split("memories:\n", 1)[1].split("\nolms:", 1)[0].splitlines()
    return {ln.split()[0]: ln.split(None, 1)[1] for ln in lines}


def test_list_describes_each_memory_once_and_names_the_aliases(capsys):
    text = _listed_memories(capsys)
    assert list(text) == MEMORIES.names()
    for name, target in ALIASES.items():
        assert text[name].startswith(f"alias of {target}"), text[name]
    assert text["ppum"] == f"alias of {PRINTED_READING.name}: PPUM as printed"
    described = [d for n, d in text.items() if n not in ALIASES]
    assert len(described) == len(set(described)) == 36


def test_the_line_up_imports_no_world():
    # of rho_bench, only the line-up and the registry (which loads plug-ins through solvers.plugins)
    code = (
        "import sys, rho_bench.memory_lineup; "
        "print(sorted(m for m in sys.modules if m.startswith('rho_bench.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "['rho_bench.memory_lineup', 'rho_bench.registry']"


PLUGIN = """
from memory import OfflineOnly
from rho_bench.memory_lineup import MemoryKind


def memories():
    return {"h21-olm-only": MemoryKind("h21-olm-only", lambda olm, wm: OfflineOnly(olm), "plug-in: the OLM")}
"""


@pytest.fixture
def plugin_memory(tmp_path, monkeypatch):
    """Install the plug-in memory ``h21-olm-only`` as a real distribution (group ``rho_bench.memories``)."""
    d = tmp_path / "mods"
    d.mkdir()
    (d / "h21_memories.py").write_text(PLUGIN)
    info = d / "h21mem-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: h21mem\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[rho_bench.memories]\nh21 = h21_memories:memories\n")
    monkeypatch.syspath_prepend(str(d))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(d), str(ROOT)]))
    MEMORIES.refresh()
    yield "h21-olm-only"
    MEMORIES.refresh()


def test_a_plug_in_memory_is_built_validated_and_listed(plugin_memory, capsys):
    assert isinstance(MEMORIES.get(plugin_memory), MemoryKind) and MEMORIES.load_errors() == {}
    mem = build_memories(_olm(), [plugin_memory])[plugin_memory]
    assert isinstance(mem, OfflineOnly)
    run = {"experiment": "t", "task": "plan", "scenario": "case2", "planner": "astar", "seed": 0}
    spec = RunSpec(**run, memory=plugin_memory)
    validate_specs([spec])
    bad = RunSpec(**run, memory="h21-nope")
    with pytest.raises(ValueError, match=r"^memory: unknown 'h21-nope'"):
        validate_specs([bad])
    assert _listed_memories(capsys)[plugin_memory] == "plug-in: the OLM"
