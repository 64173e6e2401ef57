"""``rho-bench data fetch`` / ``data list`` and the crowd-data manifest.

Small files written here with a manifest passed by ``--manifest`` drive ``--from`` (a good, a
missing, a corrupt file, a mirror with a missing and with a corrupt copy), downloads from ``file://``
URLs (a plain file and a member of a zip), and the offline path (``urlopen`` raising). The shipped
manifest is checked against the shared folder's ``SHA256SUMS`` and ``README.md``, and the real data
are restored into an empty folder from the data folder in force (marker ``data``). The test-side
rule (a ``data`` test skips naming ``rho-bench data fetch ...``, fails under
``RHO_BENCH_REQUIRE_DATA=1``) runs in a child pytest.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path
from urllib import error as urlerror

import pytest

from memory.data_folder import ENV_DATA, data_root, resolve_data_root, shared_data_dir, user_data_dir
from rho_bench.cli import main
from rho_bench.worlds.data_manifest import MANIFEST_PATH, load_manifest
from rho_bench.worlds.datasets import RECORDED_DATASETS

ROOT = Path(__file__).resolve().parent.parent


def _sha(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def _manifest(path: Path, files: dict[str, dict[str, bytes | str]]) -> Path:
    """Write a manifest of ``{"<dataset>/<name>": {"data": bytes, "url": str, ...}}`` to ``path``."""
    datasets: dict[str, list[dict]] = {}
    for key, spec in files.items():
        ds, name = key.split("/")
        data = spec["data"]
        assert isinstance(data, bytes)
        e = {"name": name, "sha256": _sha(data), "bytes": len(data), "url": spec.get("url", f"file:///x/{name}")}
        e.update({k: v for k, v in spec.items() if k in ("archive_sha256", "member")})
        datasets.setdefault(ds, []).append(e)
    path.write_text(json.dumps({"format": 1, "datasets": datasets}))
    return path


FILES = {f"toy/{n}.txt": (f"{n} 1 2 3\n" * (10 + i)).encode() for i, n in enumerate("abcde")}


@pytest.fixture
def toy(tmp_path):
    """A manifest of five small files, a mirror and a data folder.

    Data folder: ``a`` good, ``b`` missing, ``c`` corrupt, ``d`` missing, ``e`` missing.
    Mirror: ``a``, ``b``, ``c`` good, ``d`` absent, ``e`` corrupt.
    """
    man = _manifest(tmp_path / "m.json", {k: {"data": v} for k, v in FILES.items()})
    mirror, dest = tmp_path / "mirror", tmp_path / "data"
    (mirror / "toy").mkdir(parents=True)
    (dest / "toy").mkdir(parents=True)
    for k in ("a", "b", "c"):
        (mirror / f"toy/{k}.txt").write_bytes(FILES[f"toy/{k}.txt"])
    (mirror / "toy/e.txt").write_bytes(b"not e\n")
    (dest / "toy/a.txt").write_bytes(FILES["toy/a.txt"])
    (dest / "toy/c.txt").write_bytes(FILES["toy/c.txt"][:-3] + b"XY\n")
    return man, mirror, dest


def test_fetch_from_a_mirror_keeps_good_writes_missing_replaces_corrupt(toy, capsys):
    man, mirror, dest = toy
    a_before = (dest / "toy/a.txt").stat()
    rc = main(["data", "fetch", "--manifest", str(man), "--from", str(mirror), "--to", str(dest)])
    out, err = capsys.readouterr()
    assert rc == 2
    done = re.finditer(r"^(kept|written|replaced|failed)\s+(\S+)", out, re.M)
    lines = {m.group(2): m.group(1) for m in done}
    assert lines == {"toy/a.txt": "kept", "toy/b.txt": "written", "toy/c.txt": "replaced",
                     "toy/d.txt": "failed", "toy/e.txt": "failed"}  # fmt: skip
    assert "was corrupt" in next(ln for ln in out.splitlines() if "toy/c.txt" in ln)
    assert "5 files: 1 kept, 1 written, 1 replaced, 2 failed" in out
    assert len(err.strip().splitlines()) == 1
    assert "toy/d.txt: not in the mirror" in err and "toy/e.txt" in err and "sha256" in err
    for k in ("a", "b", "c"):
        assert (dest / f"toy/{k}.txt").read_bytes() == FILES[f"toy/{k}.txt"]
    assert not (dest / "toy/d.txt").exists() and not (dest / "toy/e.txt").exists()
    assert (dest / "toy/a.txt").stat().st_mtime_ns == a_before.st_mtime_ns  # a good file is left alone
    assert sorted(p.name for p in (dest / "toy").iterdir()) == ["a.txt", "b.txt", "c.txt"]  # no temp left


def test_fetch_from_a_complete_mirror_exits_0_and_list_shows_present(toy, capsys):
    man, mirror, dest = toy
    (mirror / "toy/d.txt").write_bytes(FILES["toy/d.txt"])
    (mirror / "toy/e.txt").write_bytes(FILES["toy/e.txt"])
    assert main(["data", "fetch", "--manifest", str(man), "--from", str(mirror), "--to", str(dest)]) == 0
    capsys.readouterr()
    assert main(["data", "list", "--manifest", str(man), "--dir", str(dest), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["counts"] == {"present": 5, "missing": 0, "corrupt": 0}
    assert main(["data", "fetch", "--manifest", str(man), "--from", str(mirror), "--to", str(dest)]) == 0
    assert "5 files: 5 kept, 0 written, 0 replaced, 0 failed" in capsys.readouterr().out


def test_list_statuses(toy, capsys):
    man, _, dest = toy
    assert main(["data", "list", "--manifest", str(man), "--dir", str(dest), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["folder"] == str(dest) and got["origin"] == "given"
    status = {f"{r['dataset']}/{r['name']}": r["status"] for r in got["files"]}
    assert status == {"toy/a.txt": "present", "toy/b.txt": "missing", "toy/c.txt": "corrupt",
                      "toy/d.txt": "missing", "toy/e.txt": "missing"}  # fmt: skip
    assert got["counts"] == {"present": 1, "missing": 3, "corrupt": 1}
    c = next(r for r in got["files"] if r["name"] == "c.txt")
    assert c["sha256"] == _sha((dest / "toy/c.txt").read_bytes()) != c["expected_sha256"]
    assert main(["data", "list", "--manifest", str(man), "--dir", str(dest)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^corrupt\s+toy/c\.txt\s+sha256 ", out, re.M)
    assert f"rho-bench data fetch --to {dest}" in out


def test_list_uses_the_readers_folder(toy, capsys, monkeypatch):
    man, _, dest = toy
    monkeypatch.setenv(ENV_DATA, str(dest))
    assert main(["data", "list", "--manifest", str(man), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["folder"] == str(dest) == str(data_root()) and got["origin"] == "$RHO_BENCH_DATA"


def test_download_a_file_and_a_zip_member(tmp_path, capsys):
    plain = b"frame ped x y\n" * 50
    member = b"TRACK.R1=[[1 2 3];];\n" * 40
    (tmp_path / "src").mkdir()
    (tmp_path / "src/plain.txt").write_bytes(plain)
    with zipfile.ZipFile(tmp_path / "src/day.zip", "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("tracks.day.txt", member)
    zsha = _sha((tmp_path / "src/day.zip").read_bytes())
    man = _manifest(
        tmp_path / "m.json",
        {
            "set/plain.txt": {"data": plain, "url": (tmp_path / "src/plain.txt").as_uri()},
            "set/tracks.day.txt": {"data": member, "url": (tmp_path / "src/day.zip").as_uri(),
                                   "archive_sha256": zsha, "member": "tracks.day.txt"},
        },
    )  # fmt: skip
    dest = tmp_path / "data"
    assert main(["data", "fetch", "--manifest", str(man), "--to", str(dest)]) == 0
    out = capsys.readouterr().out
    assert "extracted tracks.day.txt from" in out and "downloaded from" in out
    assert (dest / "set/plain.txt").read_bytes() == plain
    assert (dest / "set/tracks.day.txt").read_bytes() == member
    # an archive whose sha256 is not the manifest's is refused, nothing is written
    (dest / "set/tracks.day.txt").unlink()
    with zipfile.ZipFile(tmp_path / "src/day.zip", "a") as zf:
        zf.writestr("other.txt", b"x")
    assert main(["data", "fetch", "--manifest", str(man), "--to", str(dest)]) == 2
    out, err = capsys.readouterr()
    assert "set/tracks.day.txt" in err and "the archive" in err and not (dest / "set/tracks.day.txt").exists()


def test_offline_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    def offline(*_a, **_k):
        raise urlerror.URLError(OSError(-3, "Temporary failure in name resolution"))

    monkeypatch.setattr("urllib.request.urlopen", offline)
    dest = tmp_path / "data"
    assert main(["data", "fetch", "eth_ucy", "--to", str(dest)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "eth_ucy/biwi_eth.txt: cannot download https://raw.githubusercontent.com/" in err
    assert "Temporary failure in name resolution" in err and "--from DIR" in err
    assert not dest.exists()


def test_a_timeout_while_reading_is_the_offline_error(tmp_path, capsys, monkeypatch):
    class Stalls:
        def read(self, _n):
            raise TimeoutError("timed out")

        def close(self):
            pass

    monkeypatch.setattr("urllib.request.urlopen", lambda *_a, **_k: Stalls())
    man = _manifest(tmp_path / "m.json", {"set/x.txt": {"data": b"x", "url": "https://example.invalid/x.txt"}})
    assert main(["data", "fetch", "--manifest", str(man), "--to", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "set/x.txt: cannot download https://example.invalid/x.txt" in err
    assert not list((tmp_path / "d").rglob("*.part"))


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["data", "fetch", "no_such_set"], ["'no_such_set'", "atc_20121024", "edinburgh_forum", "eth_ucy"]),
        (["data", "list", "eth", "--json"], ["'eth'", "eth_ucy"]),
        (["data", "fetch", "--from", "/no/such/mirror"], ["--from", "/no/such/mirror"]),
    ],
)
def test_bad_input_exits_2_naming_it(argv, names, capsys, tmp_path):
    dest = tmp_path / "d"
    assert main([*argv, "--to" if argv[1] == "fetch" else "--dir", str(dest)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(n in err[0] for n in names), err
    assert not dest.exists()


def test_a_timeout_of_zero_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["data", "fetch", "--timeout", "0"])
    assert exc.value.code == 2 and "--timeout: must be > 0" in capsys.readouterr().err


def test_a_bad_manifest_is_named(tmp_path, capsys):
    p = tmp_path / "m.json"
    entry = {"name": "a", "sha256": "zz", "bytes": 1, "url": ""}
    p.write_text(json.dumps({"format": 1, "datasets": {"x": [entry]}}))
    assert main(["data", "list", "--manifest", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "x/a" in err and "sha256" in err


def test_the_default_folder_rule(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV_DATA, str(tmp_path / "given"))
    assert resolve_data_root() == (tmp_path / "given", "$RHO_BENCH_DATA")
    monkeypatch.delenv(ENV_DATA)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert user_data_dir() == tmp_path / "xdg" / "rho-bench" / "crowds"
    expect = (shared_data_dir(), "../shared/data/crowds") if shared_data_dir().is_dir() else (
        user_data_dir(), "user data folder")  # fmt: skip
    assert resolve_data_root() == expect
    assert shared_data_dir() == ROOT.parent / "shared" / "data" / "crowds"


def test_the_manifest_ships_and_covers_every_recorded_dataset():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    shipped = pyproject["tool"]["setuptools"]["package-data"]["rho_bench"]
    assert MANIFEST_PATH.relative_to(ROOT / "rho_bench").as_posix() in shipped
    m = load_manifest()
    assert set(m.datasets) == set(RECORDED_DATASETS)
    assert len(m.files) == 24


def _sums_folder() -> Path | None:
    for d in (shared_data_dir(), data_root()):
        if (d / "SHA256SUMS").is_file() and (d / "README.md").is_file():
            return d
    return None


def test_the_manifest_agrees_with_the_shared_sums_and_readme():
    d = _sums_folder()
    if d is None:
        pytest.skip(f"no SHA256SUMS + README.md in {shared_data_dir()} or {data_root()} to check against")
    sums = {}
    for line in (d / "SHA256SUMS").read_text().splitlines():
        sha, rel = line.split(None, 1)
        sums[rel.removeprefix("./")] = sha
    m = load_manifest()
    assert {f.key: f.sha256 for f in m.files} == sums
    readme = (d / "README.md").read_text()
    raw = re.compile(r"https://raw\.githubusercontent\.com/([^/]+/[^/]+)/([0-9a-f]{40})/(.+)")
    for f in m.files:
        repo, commit, path = raw.fullmatch(f.url).groups()
        assert f"`{repo}`" in readme and f"`{commit}`" in readme, f.key
        folder, name = path.rsplit("/", 1)
        assert folder in readme, f.key
        assert name == f.name or name in readme, f.key  # a renamed file (the zip) is named in the README
        if f.member is not None:
            assert f"`{f.archive_sha256}`" in readme and f.member == f.name
        p = d / f.dataset / f.name
        if p.is_file():
            assert p.stat().st_size == f.size, f.key


@pytest.mark.data
def test_fetch_restores_every_real_file_into_an_empty_folder(tmp_path, capsys):
    src = data_root()
    dest = tmp_path / "crowds"
    assert main(["data", "fetch", "--from", str(src), "--to", str(dest)]) == 0
    assert "24 files: 0 kept, 24 written, 0 replaced, 0 failed" in capsys.readouterr().out
    hotel = dest / "eth_ucy" / "biwi_hotel.txt"
    hotel.write_bytes(hotel.read_bytes()[:-10])
    assert main(["data", "fetch", "eth_ucy", "--from", str(src), "--to", str(dest)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^replaced\s+eth_ucy/biwi_hotel\.txt\s+was corrupt", out, re.M)
    assert main(["data", "list", "--dir", str(dest), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["counts"] == {"present": 24, "missing": 0, "corrupt": 0}


_CHILD_TEST = '''
import pytest

NEEDS = pytest.mark.data("eth_ucy/biwi_eth.txt", "edinburgh_forum/tracks.24Aug.txt")

@NEEDS
def test_skips():
    pass

@pytest.fixture
def required(monkeypatch):
    monkeypatch.setenv("RHO_BENCH_REQUIRE_DATA", "1")

@NEEDS
def test_fails(required):
    pass

def test_needs_nothing():
    pass
'''


@pytest.mark.slow
def test_a_data_test_skips_with_the_command_or_fails_when_required(tmp_path):
    """A child pytest with the project's conftest and no data: the ``data`` test skips naming the
    command; the same test under ``RHO_BENCH_REQUIRE_DATA=1`` (set by a fixture, read when the test
    is called) fails with the same reason."""
    (tmp_path / "conftest.py").write_text((ROOT / "tests" / "conftest.py").read_text())
    (tmp_path / "test_child.py").write_text(_CHILD_TEST)
    (tmp_path / "pytest.ini").write_text("[pytest]\nmarkers =\n    data: needs recorded crowd data\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT), ENV_DATA: str(tmp_path / "no-data")}
    env.pop("RHO_BENCH_REQUIRE_DATA", None)
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-rsf", "-p", "no:cacheprovider", "-q", "test_child.py"],
        cwd=tmp_path, env=env, capture_output=True, text=True,
    )  # fmt: skip
    out = r.stdout + r.stderr
    assert r.returncode == 1 and "1 failed, 1 passed, 1 skipped" in r.stdout, out
    wanted = (
        "eth_ucy/biwi_eth.txt (missing), edinburgh_forum/tracks.24Aug.txt (missing); "
        "run `rho-bench data fetch edinburgh_forum eth_ucy` to get them"
    )
    skipped = [ln for ln in r.stdout.splitlines() if ln.startswith("SKIPPED")]
    failed = [ln for ln in r.stdout.splitlines() if ln.startswith("FAILED")]
    assert len(skipped) == 1 and wanted in skipped[0], out
    assert len(failed) == 1 and "test_fails" in failed[0] and "RHO_BENCH_REQUIRE_DATA is set" in r.stdout, out
