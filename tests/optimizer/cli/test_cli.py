"""The mcsynth command line: verbs, exit statuses, one-line errors, result folders."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from builders import REPO as ROOT

from optimizer.cli.main import main
from optimizer.io.output import MARKER


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "optimizer.cli", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=300)


def test_list_names_every_shipped_problem(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in out]
    assert {"leap", "stairs", "arc_line", "swing", "brachiation"} <= set(names)


def test_show_describes_the_leap(capsys):
    assert main(["show", "leap"]) == 0
    out = capsys.readouterr().out
    assert "rung2 + board" in out and "switch points" in out and "length" in out


def test_bad_problem_is_one_line_exit_2_no_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (ROOT / "problems" / "leap.toml").read_text().replace("mu = 0.7", "mu = 0.0", 1)
    bad.write_text(text)
    res = run("show", str(bad))
    assert res.returncode == 2
    assert res.stderr.strip() == "mcsynth: error: contacts.board.mu must be > 0, got 0"
    assert "Traceback" not in res.stderr and res.stdout == ""


@pytest.mark.slow
def test_bad_problem_to_solve_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "problems" / "leap.toml").read_text().replace("mass = 70.0", "mass = -70.0", 1))
    res = run("solve", str(bad), "--solver", "recursion", "--out", str(tmp_path / "out"))
    assert res.returncode == 2
    assert "body.mass must be > 0" in res.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_unknown_problem_and_bad_option_are_clear():
    res = run("show", "no_such_problem")
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "no_such_problem" in res.stderr
    res = run("solve", "leap", "--epsilon", "-1")
    assert res.returncode == 2 and "--epsilon" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.slow
def test_solve_writes_a_checked_result_folder(tmp_path):
    out = tmp_path / "stairs"
    res = run("solve", "stairs", "--solver", "recursion", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "stairs / recursion: feasible" in res.stdout
    files = {p.name for p in out.iterdir()}
    assert {"solution.json", "phase_portrait.png", "path.png", "forces.png", "trajectories.png"} <= files
    # nothing left over from the atomic write
    assert [p.name for p in tmp_path.iterdir()] == ["stairs"]
    assert main(["check-solution", str(out / "solution.json")]) == 0


@pytest.mark.slow
def test_no_figures_writes_the_solution_alone_and_speed_sets_the_animation(tmp_path):
    from PIL import Image

    assert main(["solve", "arc_line", "--solver", "recursion", "--out", str(tmp_path / "bare"), "--no-figures"]) == 0
    assert sorted(p.name for p in (tmp_path / "bare").iterdir()) == sorted([MARKER, "solution.json"])
    from optimizer.figures.names import animation_name

    if animation_name() != "animation.gif":
        pytest.skip("ffmpeg on the PATH: the animation is an MP4, its frames not counted here")
    frames = {}
    for speed in ("1", "2"):
        out = tmp_path / f"x{speed}"
        assert main(["solve", "arc_line", "--solver", "recursion", "--out", str(out), "--speed", speed]) == 0
        with Image.open(out / "animation.gif") as gif:
            frames[speed] = gif.n_frames
    duration = json.loads((tmp_path / "bare" / "solution.json").read_text())["metrics"]["duration_s"]
    # 20 frames a second of animation, and one more for the end
    assert frames["1"] - 2 <= 20 * duration <= frames["1"]
    assert frames["2"] - 2 <= 10 * duration <= frames["2"]
    res = run("solve", "arc_line", "--speed", "0")
    assert res.returncode == 2 and "--speed" in res.stderr


@pytest.mark.slow
def test_view_opens_the_page_or_prints_its_path(tmp_path):
    import os

    out = tmp_path / "arc"
    assert main(["solve", "arc_line", "--solver", "recursion", "--out", str(out), "--speed", "0.5"]) == 0
    page = out / "report.html"
    assert "animation." in page.read_text() and '"speed":0.5' in page.read_text()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "BROWSER")}
    done = subprocess.run([sys.executable, "-m", "optimizer.cli", "view", str(out)], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == str(page.resolve())
    # a default browser ($BROWSER, as webbrowser reads it) is given the page's file:// address
    opened = tmp_path / "opened.txt"
    browser = tmp_path / "browser.sh"
    browser.write_text(f"#!/bin/sh\necho \"$1\" > {opened}\n")
    browser.chmod(0o755)
    done = subprocess.run([sys.executable, "-m", "optimizer.cli", "view", str(out)], capture_output=True, text=True,
                          cwd=ROOT, env={**env, "BROWSER": f"{browser} %s"}, timeout=120)
    assert done.returncode == 0 and done.stdout.startswith("opened")
    assert opened.read_text().strip() == page.resolve().as_uri()
    (tmp_path / "cmp" / "comparison").mkdir(parents=True)  # mcsynth compare's folder: its page is one down
    (tmp_path / "cmp" / "comparison" / "report.html").write_text("<html></html>")
    done = subprocess.run([sys.executable, "-m", "optimizer.cli", "view", str(tmp_path / "cmp")], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=120)
    assert done.stdout.strip() == str((tmp_path / "cmp" / "comparison" / "report.html").resolve())
    done = subprocess.run([sys.executable, "-m", "optimizer.cli", "view", str(tmp_path / "nothing")],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "report.html" in done.stderr


@pytest.mark.slow
def test_check_solution_fails_on_a_corrupted_file(tmp_path, capsys):
    out = tmp_path / "arc"
    assert main(["solve", "arc_line", "--solver", "recursion", "--out", str(out)]) == 0
    data = json.loads((out / "solution.json").read_text())
    data["samples"]["forces"]["foot1"][5][0] += 50.0  # foot1 carries the arc step
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["check-solution", str(broken)]) == 1
    assert "balance_force" in capsys.readouterr().out


@pytest.mark.parametrize("text, match", [("{", "solution.json"), ('{"schema": "other"}', "schema")])
def test_check_solution_bad_file_exit_2(tmp_path, text, match, capsys):
    f = tmp_path / "solution.json"
    f.write_text(text)
    assert main(["check-solution", str(f)]) == 2
    assert "mcsynth: error:" in capsys.readouterr().err


def test_solve_parser_names_the_registry_without_importing_it():
    """`solve --solver` offers the registry's names, in its order, but its parser does not
    import the solvers (the figure workers start before them)."""
    from optimizer.cli.main import SOLVER_NAMES
    from optimizer.solvers import SOLVERS

    assert SOLVER_NAMES == tuple(SOLVERS)
    probe = ("import sys; from optimizer.cli.main import build_parser; "
             "args = build_parser('solve').parse_args(['solve', 'leap', '--solver', 'qp']); "
             "print(args.solver, 'optimizer.solvers' in sys.modules, 'numpy' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.stdout.split() == ["qp", "False", "False"], done.stderr
