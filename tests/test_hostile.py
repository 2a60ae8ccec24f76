"""Hostile invocations of the command line (issue 10).

Each case runs ``python -m optimizer.cli ...`` in a fresh folder holding the user's files
and asserts what a user must be able to trust: the exit status, exactly one line on stderr,
no traceback, nothing written and nothing of the user's changed.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LEAP = (ROOT / "problems" / "leap.toml").read_text()


def snapshot(folder: Path) -> dict[str, str]:
    """Every file and folder under ``folder``: path -> content hash (or "dir", "link")."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(folder))
            if p.is_symlink():
                out[rel] = "link:" + os.readlink(p)
            elif p.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def cli(*args: str, cwd: Path, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "optimizer.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env=env, **kwargs)


def refused(*args: str, cwd: Path, status: int = 2, match: str = "") -> str:
    """Run a hostile invocation; assert it is refused cleanly and changes nothing. Returns stderr."""
    before = snapshot(cwd)
    res = cli(*args, cwd=cwd)
    assert res.returncode == status, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("mcsynth: "), res.stderr
    assert match in res.stderr, res.stderr
    assert snapshot(cwd) == before
    return res.stderr


@pytest.fixture
def home(tmp_path: Path) -> Path:
    """A user's folder: a thesis in ``precious/``, notes, a file where a folder could be."""
    (tmp_path / "precious").mkdir()
    (tmp_path / "precious" / "thesis.txt").write_text("thesis\n")
    (tmp_path / "notes.txt").write_text("notes\n")
    return tmp_path


# --------------------------------------------------------------------------- 1. --out destroys nothing


@pytest.mark.parametrize("verb", [
    ["solve", "leap", "--solver", "recursion"],
    ["compare", "leap", "--solvers", "recursion"],
    ["moments", "brachiation_two_hand"],
    ["sweep", "swing", "--tension", "400:500:50", "--workers", "1"],
])
def test_a_users_folder_is_never_replaced(home, verb):
    refused(*verb, "--out", "precious", cwd=home, match="precious holds files mcsynth did not write")


@pytest.mark.parametrize("target", ["notes.txt", "precious/thesis.txt"])
def test_a_file_is_never_turned_into_a_folder(home, target):
    refused("solve", "leap", "--solver", "recursion", "--out", target, cwd=home, match="is a file")


@pytest.mark.parametrize("verb", [["solve", "leap", "--solver", "recursion"],
                                  ["sweep", "swing", "--tension", "400:500:50", "--workers", "1"]])
def test_out_under_a_file_is_one_line(home, verb):
    refused(*verb, "--out", "notes.txt/x", cwd=home, match="is a file, not a folder")


@pytest.mark.parametrize("target", [".", "..", "./", "precious/.."])
def test_out_the_current_folder_or_above_is_refused(home, target):
    refused("solve", "leap", "--solver", "recursion", "--out", target, cwd=home, match="current folder")


def test_the_default_result_folder_is_not_replaced_when_it_is_the_users(home):
    mine = home / "results" / "leap" / "recursion"
    mine.mkdir(parents=True)
    (mine / "draft.md").write_text("mine\n")
    refused("solve", "leap", "--solver", "recursion", cwd=home, match="did not write")


def test_a_symbolic_link_is_not_replaced(home):
    (home / "link").symlink_to(home / "precious")
    refused("solve", "leap", "--solver", "recursion", "--out", "link", cwd=home, match="symbolic link")


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs /proc")
def test_an_unwritable_out_is_refused_before_solving(home):
    refused("solve", "leap", "--solver", "recursion", "--out", "/proc/mcsynth/out", cwd=home,
            match="cannot write in /proc")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_a_read_only_parent_is_refused_before_solving(home):
    (home / "ro").mkdir()
    os.chmod(home / "ro", 0o555)
    try:
        refused("solve", "leap", "--solver", "recursion", "--out", "ro/out", cwd=home, match="permission denied")
    finally:
        os.chmod(home / "ro", 0o755)


@pytest.mark.parametrize("name", ["../../evil", "a/b", "..", ".hidden", "", "-rf"])
def test_a_problem_name_that_is_not_a_folder_name_is_refused(home, name):
    problem = home / "evil.toml"
    problem.write_text(LEAP.replace('name = "leap"', f'name = "{name}"', 1))
    assert f'name = "{name}"' in problem.read_text()
    refused("solve", "evil.toml", "--solver", "recursion", cwd=home, match="name ")
    refused("show", "evil.toml", cwd=home, match="name ")


def test_our_own_result_folder_is_replaced(home):
    """The other side of the rule: a folder mcsynth wrote is replaced by the next run."""
    for _ in range(2):
        res = cli("solve", "leap", "--solver", "recursion", "--out", "mine", cwd=home)
        assert res.returncode == 0, res.stderr
    assert (home / "mine" / "solution.json").is_file()
    assert (home / "precious" / "thesis.txt").read_text() == "thesis\n"
    assert sorted(p.name for p in home.iterdir()) == ["mine", "notes.txt", "precious"]
