"""Result folders (written whole or not at all) and the figure workers that draw into them."""

from __future__ import annotations

import os

import numpy as np
import pytest
from matplotlib.image import imread

from optimizer.drawing import FigurePool, figure_names
from optimizer.output import write_result
from optimizer.plots import standard_figures
from optimizer.recursion import plan
from problems import load_problem

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def arc_line():
    problem = load_problem("arc_line")
    return problem, plan(problem).solution


def _leftovers(parent) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def test_in_process_result_folder_is_complete(tmp_path, arc_line):
    problem, solution = arc_line
    out = write_result(tmp_path / "r", solution, standard_figures(solution, tension_limits=problem.limits.tension),
                       extra_files={"note.md": "hello"})
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["solution.json", "note.md", *figure_names(solution)])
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
    assert sorted(p.name for p in target.iterdir()) == ["solution.json"]
    assert (target / "solution.json").read_text() == before
    assert _leftovers(tmp_path) == []


def test_pool_draws_the_same_figures_as_this_process(tmp_path, arc_line):
    problem, solution = arc_line
    here = write_result(tmp_path / "here", solution, standard_figures(solution, tension_limits=problem.limits.tension))
    with FigurePool(workers=2) as pool:
        there = write_result(tmp_path / "pool", solution,
                             pool.figures(solution, tension_limits=problem.limits.tension))
    names = figure_names(solution)
    assert sorted(p.name for p in there.iterdir()) == sorted(["solution.json", *names])
    for name in names:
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


def test_figures_are_drawn_here_when_the_workers_are_gone(tmp_path, arc_line):
    problem, solution = arc_line
    with FigurePool(workers=1) as pool:
        pool.close()  # stops the workers: writers fall back to this process
        out = write_result(tmp_path / "r", solution, pool.figures(solution, tension_limits=problem.limits.tension))
    assert sorted(p.name for p in out.iterdir()) == sorted(["solution.json", *figure_names(solution)])


def test_figures_are_drawn_here_when_a_worker_dies(tmp_path, arc_line):
    problem, solution = arc_line
    with FigurePool(workers=1) as pool:
        for process in list(pool._workers[0]._processes.values()):
            process.kill()
        out = write_result(tmp_path / "r", solution, pool.figures(solution, tension_limits=problem.limits.tension))
    assert sorted(p.name for p in out.iterdir()) == sorted(["solution.json", *figure_names(solution)])
    assert all(os.path.getsize(out / n) > 1000 for n in figure_names(solution))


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
    script.write_text("from optimizer.cli import main\nprint('script ran')\n"
                      f"main(['solve', 'arc_line', '--solver', 'recursion', '--out', {str(tmp_path / 'lib')!r}])\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("script ran") == 1
    assert (tmp_path / "lib" / "phase_portrait.png").exists()


def test_every_figure_is_drawn_when_all_workers_die_with_figures_queued(tmp_path, arc_line):
    problem, solution = arc_line
    with FigurePool(workers=2) as pool:
        pool._workers[0].submit(os.getpid).result()  # the first worker is up
        for worker in list(pool._workers):
            for process in list(worker._processes.values()):
                process.kill()
        out = write_result(tmp_path / "r", solution, pool.figures(solution, tension_limits=problem.limits.tension))
    assert sorted(p.name for p in out.iterdir()) == sorted(["solution.json", *figure_names(solution)])
