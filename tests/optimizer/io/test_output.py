"""Result folders (written whole or not at all) and the figure workers that draw into them."""

from __future__ import annotations

import json
import os
import socket

import numpy as np
import pytest
from builders import REPO as ROOT
from matplotlib.image import imread
from PIL import Image

from models.errors import OutputError
from optimizer.figures.drawing import FigurePool
from optimizer.figures.names import figure_names
from optimizer.figures.plots import standard_figures
from optimizer.io.output import MARKER, check_out, write_result
from optimizer.recursion.plan import plan
from optimizer.solution import Solution
from problems import load_problem

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def arc_line():
    problem = load_problem("arc_line")
    return problem, plan(problem).solution


def _leftovers(parent) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


@pytest.mark.slow
def test_in_process_result_folder_is_complete(tmp_path, arc_line):
    problem, solution = arc_line
    out = write_result(tmp_path / "r", solution, standard_figures(solution, tension_limits=problem.limits.tension),
                       extra_files={"note.md": "hello"})
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([MARKER, "solution.json", "note.md", *figure_names(solution)])
    assert _leftovers(tmp_path) == []


def test_a_failing_figure_leaves_the_old_result_untouched(tmp_path, arc_line):
    _, solution = arc_line
    target = tmp_path / "r"
    write_result(target, solution, {})
    before = (target / "solution.json").read_text()

    def broken(path):
        raise RuntimeError("figure failed")

    with pytest.raises(RuntimeError, match="figure failed"):
        write_result(target, solution, {"a.png": broken})
    assert sorted(p.name for p in target.iterdir()) == [MARKER, "solution.json"]
    assert (target / "solution.json").read_text() == before
    assert _leftovers(tmp_path) == []


@pytest.mark.slow
def test_pool_draws_the_same_figures_as_this_process(tmp_path, arc_line):
    problem, solution = arc_line
    here = write_result(tmp_path / "here", solution, standard_figures(solution, tension_limits=problem.limits.tension))
    with FigurePool(workers=2) as pool:
        there = write_result(tmp_path / "pool", solution,
                             pool.figures(solution, tension_limits=problem.limits.tension))
    names = figure_names(solution)
    assert sorted(p.name for p in there.iterdir()) == sorted([MARKER, "solution.json", *names])
    if "animation.gif" in names:
        with Image.open(here / "animation.gif") as a, Image.open(there / "animation.gif") as b:
            assert a.n_frames == b.n_frames > 1
            assert np.abs(np.asarray(a.convert("RGB"), float) - np.asarray(b.convert("RGB"), float)).mean() < 2.0
    else:  # ffmpeg on the PATH: an MP4
        assert (there / "animation.mp4").read_bytes()[4:8] == b"ftyp"
    for name in (n for n in names if n.endswith(".png")):
        data = (there / name).read_bytes()
        assert data[:8] == PNG_MAGIC
        a, b = imread(here / name), imread(there / name)
        assert a.shape == b.shape  # same figure size and dpi
        assert np.abs(a - b).mean() < 0.01  # same drawing (text rendering may differ by a pixel)
    assert (here / "solution.json").read_text() == (there / "solution.json").read_text()


def test_a_pending_figure_that_fails_writes_nothing(tmp_path, arc_line):
    """A writer may hand back a pending figure (as the pool's do); its failure, seen only when
    write_result waits for it, still leaves no folder behind."""
    _, solution = arc_line

    class Failing:
        def __init__(self, path):
            self.path = path

        def result(self):
            raise ValueError(f"drawing {self.path.name} failed in a worker")

    waited = []

    class Fine:
        def result(self):
            waited.append(True)

    with pytest.raises(ValueError, match="drawing a.png failed"):
        write_result(tmp_path / "r", solution, {"a.png": Failing, "b.png": lambda path: Fine()})
    assert waited  # every pending figure is waited for before the staging folder goes
    assert not (tmp_path / "r").exists()
    assert _leftovers(tmp_path) == []


def test_closing_a_pool_with_work_still_queued_returns(tmp_path):
    # `mcsynth moments walk_101_1.toml --relaxation 0` (bench_families --family walk --seed 101)
    # hung with no CPU: the study's refusal closed the pool (abandoning its worker) with work still
    # queued behind the running one, and the closing on leaving the `with` waited for that work,
    # which no worker would ever take.
    import threading
    import time

    pool = FigurePool(workers=1, warm=False)
    pool.run("a long call", time.sleep, 3.0)
    queued = pool.run("a queued call", os.getpid)
    pool.close(abandon=True)
    closing = threading.Thread(target=pool.close, daemon=True)
    closing.start()
    closing.join(timeout=20.0)
    assert not closing.is_alive()
    assert queued.result() == os.getpid()  # made in this process, no worker having taken it


@pytest.mark.slow
def test_figures_are_drawn_here_when_the_workers_are_gone(tmp_path, arc_line):
    problem, solution = arc_line
    with FigurePool(workers=1) as pool:
        pool.close()  # stops the workers: writers fall back to this process
        out = write_result(tmp_path / "r", solution, pool.figures(solution, tension_limits=problem.limits.tension))
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "solution.json", *figure_names(solution)])


@pytest.mark.slow
def test_figures_are_drawn_here_when_a_worker_dies(tmp_path, arc_line):
    problem, solution = arc_line
    with FigurePool(workers=1) as pool:
        for process in list(pool._workers[0]._processes.values()):
            process.kill()
        out = write_result(tmp_path / "r", solution, pool.figures(solution, tension_limits=problem.limits.tension))
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "solution.json", *figure_names(solution)])
    assert all(os.path.getsize(out / n) > 1000 for n in figure_names(solution))


@pytest.mark.slow
def test_work_no_worker_holds_yet_can_be_taken_back_and_done_here():
    import time

    with FigurePool(workers=1, warm=False) as pool:
        busy = pool.run("a second", time.sleep, 1.0)  # the worker holds this one
        first, second = pool.run("pid", os.getpid), pool.run("pid", os.getpid)  # these wait in the queue
        assert pool.take_back(second) and not pool.take_back(second)
        assert second.result() == os.getpid()  # done here, at once
        assert first.result() != os.getpid()  # done by the worker, after the second
        assert not pool.take_back(busy) and busy.result() is None


def test_a_result_reads_like_any_file_the_user_writes(tmp_path, arc_line):
    """Staged under mkstemp/mkdtemp names (0600/0700), the result gets the umask's modes."""
    _, solution = arc_line
    old = os.umask(0o022)
    try:
        out = write_result(tmp_path / "r", solution, {}, extra_files={"note.md": "x"})
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o755
    assert (out / "solution.json").stat().st_mode & 0o777 == 0o644
    assert (out / "note.md").stat().st_mode & 0o777 == 0o644


@pytest.mark.slow
def test_the_command_draws_in_workers_and_an_unguarded_script_runs_once(tmp_path):
    """Spawned workers import the parent's __main__: the mcsynth command is guarded and uses
    them; a script calling main() without a guard must not run again in a worker."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "optimizer.cli", "-v", "solve", "arc_line", "--solver", "recursion",
                           "--out", str(tmp_path / "cli")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "figures drawn by 2 worker processes" in done.stderr
    script = tmp_path / "unguarded.py"
    script.write_text("from optimizer.cli.main import main\nprint('script ran')\n"
                      f"main(['solve', 'arc_line', '--solver', 'recursion', '--out', {str(tmp_path / 'lib')!r}])\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("script ran") == 1
    assert (tmp_path / "lib" / "phase_portrait.png").exists()


@pytest.mark.slow
def test_every_figure_is_drawn_when_all_workers_die_with_figures_queued(tmp_path, arc_line):
    problem, solution = arc_line
    with FigurePool(workers=2) as pool:
        pool._workers[0].submit(os.getpid).result()  # the first worker is up
        for worker in list(pool._workers):
            for process in list(worker._processes.values()):
                process.kill()
        out = write_result(tmp_path / "r", solution, pool.figures(solution, tension_limits=problem.limits.tension))
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "solution.json", *figure_names(solution)])


# --------------------------------------------------------------------------- whose folder, concurrency, leftovers

_WRITER = """
import sys, time
from optimizer.io.output import write_folder
target, writes, who, start = sys.argv[1], int(sys.argv[2]), sys.argv[3], float(sys.argv[4])
time.sleep(max(0.0, start - time.time()))  # all four start writing together
for i in range(writes):
    write_folder(target, {"writer.txt": lambda p, i=i: p.write_text(f"{who} {i}\\n")})
"""


@pytest.mark.slow
def test_concurrent_writers_end_with_one_whole_result(tmp_path):
    """Four processes writing one folder at once (issue 10: the swap raced and raised
    FileNotFoundError; here 200 writes each make the race certain): every write succeeds
    and one whole result is left, one writer's last."""
    import subprocess
    import sys
    import time

    target = tmp_path / "out" / "r"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    start = str(time.time() + 3.0)
    writers = [subprocess.Popen([sys.executable, "-c", _WRITER, str(target), "200", str(k), start],
                                stderr=subprocess.PIPE, text=True, env=env) for k in range(4)]
    errors = [w.communicate(timeout=300)[1] for w in writers]
    assert [w.returncode for w in writers] == [0] * 4, errors
    assert sorted(p.name for p in target.iterdir()) == [MARKER, "writer.txt"]
    who, last = (target / "writer.txt").read_text().split()
    assert who in "0123" and last == "199"
    assert sorted(p.name for p in target.parent.iterdir()) == ["r"]


@pytest.mark.slow
def test_a_hard_killed_write_leaves_a_staging_folder_the_next_write_removes(tmp_path, arc_line):
    import signal
    import subprocess
    import sys
    import time

    _, solution = arc_line
    source = solution.write(tmp_path / "source.json")
    target = tmp_path / "out" / "r"
    script = ("import sys, time\nfrom optimizer.io.output import write_result\n"
              "from optimizer.solution import Solution\n"
              "def slow(path):\n    print('staging', flush=True)\n    time.sleep(60)\n"
              "write_result(sys.argv[2], Solution.read(sys.argv[1]), {'slow.png': slow})\n")
    proc = subprocess.Popen([sys.executable, "-c", script, str(source), str(target)], stdout=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stdout.readline().strip() == "staging"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    left = _leftovers(target.parent)
    assert len(left) == 1 and left[0].startswith(f".r.tmp-{proc.pid}-")
    # not ours: a folder of the same pattern without our marker, and one of a live process
    (target.parent / ".r.tmp-1-users").mkdir()
    (target.parent / ".r.tmp-1-users" / "keep.txt").write_text("mine")
    live = target.parent / f".r.tmp-{os.getpid()}-live"
    live.mkdir()
    (live / MARKER).write_text(json.dumps({"written_by": "mcsynth", "pid": os.getpid(),
                                           "host": socket.gethostname()}))
    time.sleep(0.01)
    write_result(target, solution, {})
    assert _leftovers(target.parent) == sorted([".r.tmp-1-users", live.name])
    assert Solution.read(target).to_dict() == solution.to_dict()


def test_check_out_refuses_what_is_not_ours_and_accepts_what_is(tmp_path, arc_line, monkeypatch):
    _, solution = arc_line
    monkeypatch.chdir(tmp_path)
    write_result("ours", solution, {})
    (tmp_path / "empty").mkdir()
    legacy = tmp_path / "legacy"  # written before the marker existed: our solution.json
    legacy.mkdir()
    solution.write(legacy / "solution.json")
    for fine in ("ours", "empty", "legacy", "new/deeper/r"):
        assert check_out(fine) == tmp_path / fine
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "solution.json").write_text('{"schema": "someone else"}')
    for bad, match in (("theirs", "did not write"), ("ours/solution.json", "is a file"),
                       ("ours/solution.json/x", "is a file, not a folder"), (".", "current folder"),
                       ("", "must name a folder")):
        with pytest.raises(OutputError, match=match):
            check_out(bad)
    assert not (tmp_path / "new").exists()  # checking writes nothing


def test_a_folder_that_became_foreign_while_solving_is_not_replaced(tmp_path, arc_line):
    _, solution = arc_line
    target = tmp_path / "r"
    check_out(target)
    target.mkdir()  # the user made it while the solver ran
    (target / "mine.txt").write_text("mine")
    with pytest.raises(OutputError, match="no longer a folder mcsynth wrote"):
        write_result(target, solution, {})
    assert sorted(p.name for p in target.iterdir()) == ["mine.txt"]
    assert _leftovers(tmp_path) == []


def test_the_pool_asks_for_the_longest_figures_first(monkeypatch):
    import optimizer.figures.drawing as drawing

    names = ["animation.gif", "phase_portrait.png", "path.png", "forces.png", "trajectories.png", "tension.png",
             "search.png", "report.html", "animation.mp4"]
    monkeypatch.setattr(drawing, "figure_names", lambda solution: list(names))
    with FigurePool(workers=0) as pool:
        order = list(pool.figures(None))
    assert sorted(order) == sorted(names)
    assert order[0] == "animation.mp4"  # not priced: taken as the longest
    costs = [drawing.DRAW_COST[n] for n in order[1:]]
    assert costs == sorted(costs, reverse=True) and order[-1] == "report.html"
