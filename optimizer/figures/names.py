"""The file names of a solve's standard figures, known before any of them is drawn.

Light on purpose: :mod:`optimizer.figures.drawing` asks for the names in a process that
has not yet imported numpy, matplotlib or the solvers, and the figure modules
(:mod:`optimizer.figures.plots`, :mod:`optimizer.figures.drawing`) both read them here.
"""

from __future__ import annotations

import shutil
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from optimizer.solution import Solution


def animation_name() -> str:
    """``animation.mp4`` where ``ffmpeg`` is on the PATH, else ``animation.gif``."""
    return "animation.mp4" if shutil.which("ffmpeg") else "animation.gif"


def figure_names(solution: Solution) -> list[str]:
    """The files of a solve's standard figures: the animation first (the longest to draw, so
    it starts first), the tension figure only where the solution has a tension, the search's
    map where a search ran and found a feasible cell, and the report page (:mod:`optimizer.figures.page`)."""
    import numpy as np  # numpy costs a fifth of a second: a figure pool starts before it is needed

    names = [animation_name(), "phase_portrait.png", "path.png", "forces.png", "trajectories.png"]
    if np.isfinite(np.asarray(solution.samples.tension, float)).any():
        names.append("tension.png")
    if solution.solve.search is not None and solution.solve.search.map is not None:
        names.append("search.png")
    return names + ["report.html"]
