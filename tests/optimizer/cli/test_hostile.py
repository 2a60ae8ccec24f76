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
from builders import REPO as ROOT
from builders import interrupted_before_the_command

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
@pytest.mark.slow
def test_a_users_folder_is_never_replaced(home, verb):
    refused(*verb, "--out", "precious", cwd=home, match="precious holds files mcsynth did not write")


@pytest.mark.parametrize("target", ["notes.txt", "precious/thesis.txt"])
@pytest.mark.slow
def test_a_file_is_never_turned_into_a_folder(home, target):
    refused("solve", "leap", "--solver", "recursion", "--out", target, cwd=home, match="is a file")


@pytest.mark.parametrize("verb", [["solve", "leap", "--solver", "recursion"],
                                  ["sweep", "swing", "--tension", "400:500:50", "--workers", "1"]])
@pytest.mark.slow
def test_out_under_a_file_is_one_line(home, verb):
    refused(*verb, "--out", "notes.txt/x", cwd=home, match="is a file, not a folder")


@pytest.mark.parametrize("target", [".", "..", "./", "precious/.."])
@pytest.mark.slow
def test_out_the_current_folder_or_above_is_refused(home, target):
    refused("solve", "leap", "--solver", "recursion", "--out", target, cwd=home, match="current folder")


@pytest.mark.slow
def test_the_default_result_folder_is_not_replaced_when_it_is_the_users(home):
    mine = home / "results" / "leap" / "recursion"
    mine.mkdir(parents=True)
    (mine / "draft.md").write_text("mine\n")
    refused("solve", "leap", "--solver", "recursion", cwd=home, match="did not write")


@pytest.mark.slow
def test_a_symbolic_link_is_not_replaced(home):
    (home / "link").symlink_to(home / "precious")
    refused("solve", "leap", "--solver", "recursion", "--out", "link", cwd=home, match="symbolic link")


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs /proc")
@pytest.mark.slow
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
@pytest.mark.slow
def test_a_problem_name_that_is_not_a_folder_name_is_refused(home, name):
    problem = home / "evil.toml"
    problem.write_text(LEAP.replace('name = "leap"', f'name = "{name}"', 1))
    assert f'name = "{name}"' in problem.read_text()
    refused("solve", "evil.toml", "--solver", "recursion", cwd=home, match="name ")
    refused("show", "evil.toml", cwd=home, match="name ")


@pytest.mark.slow
def test_our_own_result_folder_is_replaced(home):
    """The other side of the rule: a folder mcsynth wrote is replaced by the next run."""
    for _ in range(2):  # (the figures are no part of the rule)
        res = cli("solve", "leap", "--solver", "recursion", "--out", "mine", "--no-figures", cwd=home)
        assert res.returncode == 0, res.stderr
    assert (home / "mine" / "solution.json").is_file()
    assert (home / "precious" / "thesis.txt").read_text() == "thesis\n"
    assert sorted(p.name for p in home.iterdir()) == ["mine", "notes.txt", "precious"]


# --------------------------------------------------------------------------- 3. stopping


def _interrupt(args: list[str], cwd: Path, after: str | float) -> tuple[subprocess.CompletedProcess, float, list[str]]:
    """Start the command in its own process group (as a terminal runs it), send SIGINT to the
    whole group (as Ctrl-C does) once stderr shows ``after`` (or after that many seconds),
    and return the finished process, the seconds it took to stop and the stderr lines
    written after the signal."""
    import signal
    import time

    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "optimizer.cli", *args], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    if isinstance(after, str):
        for line in proc.stderr:
            if after in line:
                break
        else:
            raise AssertionError(f"{after!r} never appeared; exit {proc.wait()}")
    else:
        time.sleep(after)
    sent = time.perf_counter()
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    stopped = time.perf_counter() - sent
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), stopped, err.splitlines()




#: [s] a bound on stopping after Ctrl-C, loose enough for a loaded 2-core CI machine; the
#: watchdog stops the process 1 s after the signal if the main thread has not
STOP_BOUND_S = 15.0


@pytest.mark.slow
def test_ctrl_c_during_ipopt_stops_without_a_second_attempt(home):
    """IPOPT ends a Ctrl-C as NonIpopt_Exception_Thrown; the solve used to run again with
    IPOPT's defaults, write its result and exit 0."""
    before = snapshot(home)
    res, stopped, after = _interrupt(["-v", "solve", "stairs", "--nodes", "400", "--out", "o"], home,
                                     after="built NLP of stairs")
    assert res.returncode == 130, (res.returncode, res.stdout, res.stderr)
    assert after[-1:] == ["mcsynth: interrupted"], res.stderr
    # -v logs what IPOPT printed, but no second attempt and no CasADi warning about the Ctrl-C
    assert not [line for line in after if "again" in line or "KeyboardInterrupt" in line], res.stderr
    assert stopped < STOP_BOUND_S
    assert snapshot(home) == before  # nothing written, no staging folder left


@pytest.mark.parametrize("delay", [0.15, 0.4, 1.0, 2.5])
@pytest.mark.slow
def test_ctrl_c_at_any_moment_is_one_line_and_writes_nothing(home, delay):
    """Early start-up (imports), the figure workers starting, the recursion baseline, the
    NLP's build: exit 130 (or killed by the signal before Python handles it), one line at
    most, no traceback from this process or its workers."""
    before = snapshot(home)
    res, stopped, after = _interrupt(["solve", "stairs", "--nodes", "400", "--out", "o"], home, after=delay)
    assert res.returncode in (130, -2), (res.returncode, res.stderr)
    assert res.stderr in ("", "mcsynth: interrupted\n") or interrupted_before_the_command(res.stderr), res.stderr
    assert stopped < STOP_BOUND_S
    assert snapshot(home) == before


@pytest.mark.slow
def test_ctrl_c_while_the_figures_are_drawn_leaves_no_staging_folder(home):
    before = snapshot(home)
    res, stopped, after = _interrupt(["-v", "solve", "leap", "--solver", "recursion", "--out", "o"], home,
                                     after="writing o")
    assert res.returncode in (0, 130), res.stderr  # the figures may all be done already
    assert "Traceback" not in res.stderr
    now = snapshot(home)
    if res.returncode == 130:
        assert after == ["mcsynth: interrupted"] and now == before
    else:
        assert sorted(set(now) - set(before))[0] == "o"
    assert not [p for p in now if p.startswith(".")]


# --------------------------------------------------------------------------- 3. one line, not a traceback


@pytest.mark.parametrize("verb", [["list"], ["show", "stairs"], ["solve", "leap", "--solver", "recursion",
                                                                 "--out", "o"]])
@pytest.mark.slow
def test_a_closed_output_pipe_is_one_line(home, verb):
    """``mcsynth show stairs | head -2``: the reader goes away before the output is written."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "optimizer.cli", *verb], cwd=home, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # as `head` does once it has its lines
    err = proc.stderr.read()
    proc.wait(timeout=300)
    assert proc.returncode == 141, err
    assert err == "mcsynth: standard output was closed before everything was printed\n", err


@pytest.mark.parametrize("old, new, match", [
    ("nodes_per_phase = 100", "nodes_per_phase = 100000000", "solver.nodes_per_phase must be <= 20000"),
    ("nodes_per_phase = 100", "nodes_per_phase = 10000", "solver.nodes_per_phase must be <= 6666 for 3 phases"),
    ("min_duration = 0.15", "min_duration = 1000", "phases[1].min_duration must be < 120 s"),
    ("max_steps = 200000", "max_steps = 1000000000", "baseline.max_steps must be <= 5000000"),
])
@pytest.mark.slow
def test_sizes_no_machine_can_hold_are_refused_by_show(home, old, new, match):
    text = LEAP if old in LEAP else LEAP + "\n[solver]\nnodes_per_phase = 100\n"
    assert old in text
    (home / "big.toml").write_text(text.replace(old, new, 1))
    refused("show", "big.toml", cwd=home, match=match)
    refused("solve", "big.toml", "--out", "o", cwd=home, match=match)


def test_a_floor_longer_than_a_prescribed_phase_is_refused(home):
    swing = (ROOT / "problems" / "swing.toml").read_text()
    first_phase = swing.index("[[phases]]")
    text = swing[:first_phase] + swing[first_phase:].replace("[[phases]]", "[[phases]]\nmin_duration = 50", 1)
    (home / "slow.toml").write_text(text)
    refused("show", "slow.toml", cwd=home, match="phases[0].min_duration must be <= the phase's duration")


@pytest.mark.slow
def test_nodes_on_the_command_line_have_the_same_budget(home):
    refused("solve", "leap", "--nodes", "9000", "--out", "o", cwd=home, match="--nodes must be <= 6666")


@pytest.mark.parametrize("solvers, match", [(",", "--solvers must name at least one solver"),
                                            ("recursion,recursion", "--solvers names a solver twice"),
                                            ("recursion,magic", "unknown solver 'magic'")])
@pytest.mark.slow
def test_compare_needs_real_solvers(home, solvers, match):
    refused("compare", "leap", "--solvers", solvers, "--out", "o", cwd=home, match=match)


# --------------------------------------------------------------------------- 4. no option silently ignored

ARC_LINE = (ROOT / "problems" / "arc_line.toml").read_text()


@pytest.mark.parametrize("args, match", [
    (["leap", "--grid-points", "500"], "--grid-points is an option of --solver qp; the nlp solver does not use it"),
    (["leap", "--switch-s", "0.3,0.4"], "--switch-s is an option of --solver qp; the nlp solver does not use it"),
    (["leap", "--solver", "qp", "--nodes", "50"], "--nodes is an option of --solver nlp"),
    (["leap", "--solver", "recursion", "--tolerance", "1e-6"], "--tolerance is an option of --solver nlp"),
    (["leap", "--solver", "qp", "--rule", "least_effort"], "--rule is an option of --solver recursion"),
    (["leap", "--epsilon", "0.002"], "--epsilon is an option of --solver recursion"),
    (["swing", "--solver", "qp", "--switch-s", "1.0"], "--switch-s does not apply: swing is a prescribed motion"),
])
@pytest.mark.slow
def test_an_option_the_solver_does_not_read_is_refused(home, args, match):
    refused("solve", *args, "--out", "o", cwd=home, match=match)


@pytest.mark.slow
def test_switch_points_fixed_by_the_file_are_not_silently_kept(home):
    fixed = ARC_LINE.replace("switch_points = true", "switch_points = false", 1)
    first = fixed.index("[[phases]]")
    fixed = fixed[:first] + fixed[first:].replace("[[phases]]", "[[phases]]\ns_end = 0.5", 1)
    (home / "fixed.toml").write_text(fixed)
    assert cli("show", "fixed.toml", cwd=home).returncode == 0
    refused("solve", "fixed.toml", "--solver", "qp", "--switch-s", "0.4", "--out", "o", cwd=home,
            match="--switch-s does not apply: arc_line fixes its switch points")


@pytest.mark.slow
def test_moments_suggests_the_segment_model_only_where_it_works(home):
    err = refused("moments", "swing", "--out", "o", cwd=home, match="add a [moment] table")
    assert "--moment-source segments" not in err and 'moment_source = "segments"' not in err
    err = refused("moments", "swing", "--moment-source", "problem", "--out", "o", cwd=home,
                  match="swing has no [moment]: add a [moment] table")
    assert "segments" not in err.split(";")[0]


def test_moments_errors_have_one_prefix(home):
    err = refused("moments", "stairs", "--epsilon", "-1", "--out", "o", cwd=home)
    assert err == "mcsynth: error: --epsilon must be a finite number > 0, got -1.0\n"


@pytest.mark.slow
def test_check_solution_has_one_rule_for_every_solver(home):
    """An infeasible answer is no motion to use: exit 1 from every solver (recursion and qp
    used to exit 0, the NLP 1); a usable one that checks out exits 0."""
    (home / "slip.toml").write_text(ARC_LINE.replace("mu = 0.7", "mu = 0.05"))
    for solver in ("recursion", "qp", "nlp"):
        # the figures are no part of the rule: --no-figures spares drawing them four times
        solved = cli("solve", "slip.toml", "--solver", solver, "--out", solver, "--no-figures", cwd=home)
        assert solved.returncode == 1 and f"arc_line / {solver}: infeasible" in solved.stdout, solved.stderr
        res = cli("check-solution", f"{solver}/solution.json", cwd=home)
        assert res.returncode == 1, res.stdout
        assert f"not a usable motion: the {solver} solver's answer is infeasible" in res.stdout
        assert res.stderr == ""
    assert cli("solve", "arc_line", "--solver", "recursion", "--out", "good", "--no-figures", cwd=home).returncode == 0
    assert cli("check-solution", "good/solution.json", cwd=home).returncode == 0


# --------------------------------------------------------------------------- more hostile input


@pytest.mark.parametrize("verb", [["solve", "leap", "--solver", "recursion"], ["compare", "leap"],
                                  ["moments", "stairs"], ["sweep", "swing", "--tension", "400:500:50"]])
@pytest.mark.slow
def test_an_empty_out_is_refused_not_taken_for_the_default(home, verb):
    """``--out ""`` (an unset shell variable) used to write the default results/ folder."""
    refused(*verb, "--out", "", cwd=home, match="--out")


@pytest.mark.parametrize("target, match", [("/dev/null", "is not a regular file"), ("precious/", "is a folder"),
                                           ("nothing/here.toml", "does not exist")])
@pytest.mark.slow
def test_a_problem_path_that_is_no_file_is_named_for_what_it_is(home, target, match):
    refused("show", target, cwd=home, match=match)


@pytest.mark.parametrize("target", ["precious", "notes.txt", "/dev/null"])
@pytest.mark.slow
def test_check_solution_of_something_else_is_one_line(home, target):
    refused("check-solution", target, cwd=home)
