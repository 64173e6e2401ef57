"""Every stored row says which code made it: ``git_commit`` and ``git_dirty``."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from rho_bench.experiments.environment import environment_info, git_state

needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _git(cwd, *args: str) -> str:
    return subprocess.run(["git", "-C", str(cwd), *args], check=True, capture_output=True, text=True).stdout


@needs_git
def test_git_state_reads_commit_and_dirty(tmp_path):
    _git(tmp_path, "init", "-q")
    (tmp_path / "a.txt").write_text("one\n")
    _git(tmp_path, "add", "a.txt")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "one")
    head = _git(tmp_path, "rev-parse", "HEAD").strip()
    assert git_state(tmp_path) == (head, False)
    (tmp_path / "untracked.txt").write_text("not part of the code\n")
    assert git_state(tmp_path) == (head, False)  # untracked files do not make a tree dirty
    (tmp_path / "a.txt").write_text("two\n")
    assert git_state(tmp_path) == (head, True)


def test_git_state_outside_a_checkout(tmp_path):
    assert git_state(tmp_path / "nowhere") == ("", None)


def test_rows_carry_the_commit():
    env = environment_info()
    assert set(env) >= {"git_commit", "git_dirty"}
    commit, _ = git_state()
    assert env["git_commit"] == commit  # nobody commits while the tests run
    assert env["git_dirty"] in (True, False, None)
    if commit:
        assert len(commit) == 40 and int(commit, 16) >= 0
