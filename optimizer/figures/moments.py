"""The figures of ``mcsynth moments``: the walking study (Figs. A.1, B.2), the constant tensions (C.2, C.3).

:func:`walking_figures` and :func:`tension_figures` give writers (file name -> a function of
the file's path) for :func:`optimizer.io.output.write_folder`; :func:`draw_walking_figure`
draws one of :data:`WALKING_FIGURES` in a figure worker. Each is a matplotlib figure (Agg,
110 dpi) with units on its axes, laid out with margins fixed in inches (:func:`_figure`) so
that it is drawn once, not measured first; the stick figures of the segment model are one
line collection. matplotlib is imported by the first figure, not by this module.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from models.body import SegmentChain
from models.contacts import GRASP, Contact
from optimizer.figures.poses import make_rule
from optimizer.studies.constant_tension import TensionStudy
from optimizer.studies.moments import WalkingStudy, speed_along_path
from optimizer.studies.segment_moments import MomentTrace
from problems import Problem


def _plt():
    import matplotlib  # matplotlib costs half a second to import: only a figure needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def prepare() -> None:
    """Import the plotting stack of these figures and draw one small figure (loading the
    fonts), so that a figure worker that has done this draws its first figure as fast as
    its next: what a worker does while the recursions run."""
    plt = _plt()
    from matplotlib.collections import LineCollection  # noqa: F401  (the stick figures)

    fig, ax = _figure(size=(2.0, 2.0))
    ax.semilogy([1.0, 2.0], [1.0, 10.0], "o-")
    ax.set_xlabel("x [m]")
    ax.set_title("t")
    fig.canvas.draw()
    plt.close(fig)


def _figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (7.0, 4.5), suptitle: bool = False,
            **kwargs):
    """A figure of ``rows`` x ``cols`` axes with margins fixed in inches (room for the tick
    labels, the axis labels, a title and a ``suptitle``): drawn once, where ``tight_layout``
    drew every text twice to measure it (a third of a figure's time)."""
    plt = _plt()
    width, height = size
    left, right, bottom, top = 0.9, 0.25, 0.55, 0.45 + (0.4 if suptitle else 0.0)
    gap_x, gap_y = 1.0, (0.45 if kwargs.get("sharex") else 0.85)
    axes_w = (width - left - right - gap_x * (cols - 1)) / cols
    axes_h = (height - bottom - top - gap_y * (rows - 1)) / rows
    fig, axes = plt.subplots(rows, cols, figsize=size, **kwargs)
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
                        wspace=gap_x / axes_w, hspace=gap_y / axes_h)
    return fig, axes


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=110)
    _plt().close(fig)


def _draw_contacts(ax, problem: Problem) -> None:
    for name, c in problem.contacts.items():
        ax.plot(*c.position, "ks", ms=5)
        ax.annotate(name, c.position, textcoords="offset points", xytext=(4, -10), fontsize=7)


def _draw_poses(ax, trace: MomentTrace, rule_chain: SegmentChain, count: int, problem: Problem) -> None:
    """Stick figures of the segment model at ``count`` instants, placed on the planned CoM."""
    from matplotlib.collections import LineCollection  # matplotlib: imported by the figures only

    st = trace.states
    picks = np.unique(np.linspace(0, len(st.t) - 1, count).round().astype(int))
    p = problem.path.position(np.clip(st.s[picks], 0, problem.path.s_max)).reshape(-1, 2)
    theta = trace.theta[picks]
    starts, ends = rule_chain.joint_points(theta, p - rule_chain.com_offset(theta))  # (P, S, 2) each
    colours = _plt().cm.viridis(np.arange(len(picks)) / max(len(picks) - 1, 1))
    segments = np.stack([starts, ends], axis=2).reshape(-1, 2, 2)  # one line per segment and pose
    ax.add_collection(LineCollection(segments, colors=np.repeat(colours, len(rule_chain), axis=0), linewidths=1.2,
                                     alpha=0.8))
    ax.scatter(p[:, 0], p[:, 1], c=colours, s=9, zorder=3)
    ax.autoscale_view()


WALKING_FIGURES = ("moments_overview.png", "state_space.png", "velocity_difference.png", "moment_profile.png",
                   "poses.png", "convergence.png")


def walking_figures(study: WalkingStudy) -> dict[str, Callable[[Path], None]]:
    """Figure writers of a walking study (the thesis's Figs. A.1 and B.2, and diagnostics),
    named as :data:`WALKING_FIGURES`."""
    problem, it = study.problem, study.iteration
    pm, wm = study.point_mass.solution, it.plan.solution
    tr = it.trace
    chain = make_rule(problem, tr.states.phase_spans(len(problem.phases)), study.height).chain

    def state_space(ax) -> None:
        for sol, label, style, colour in ((pm, "point mass", "--", "C0"), (wm, "with moments (App. A)", "-", "C3")):
            s, v = speed_along_path(sol)
            x = problem.path.position(np.clip(s, 0, problem.path.s_max))[:, 0]
            ax.plot(x, v, style, color=colour, label=label)
            if sol.transitions:
                at = problem.path.position(np.array([trn.s for trn in sol.transitions])).reshape(-1, 2)
                ax.plot(at[:, 0], [trn.speed for trn in sol.transitions], "o", mfc="none", mec="k", ms=6)
        if study.spin_only is not None:
            s, v = speed_along_path(study.spin_only.plan.solution)
            ax.plot(problem.path.position(np.clip(s, 0, problem.path.s_max))[:, 0], v, ":", color="C6",
                    label="with Eq. A.1 moments (spin only)")
        ax.set_xlabel("CoM x [m]")
        ax.set_ylabel("CoM speed [m/s]")
        ax.set_title("state space (o: transitions)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)

    def moment_panel(ax) -> None:
        ax.plot(tr.states.t, tr.moment, label="m_y, full form (orbital terms kept)")
        ax.plot(tr.states.t, tr.spin, "--", label="spin part only (Eq. A.1)")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("moment about the CoM m_y [N m]")
        ax.set_title("moment of the converged plan")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)

    def difference_panel(ax) -> None:
        ch = study.change
        x = problem.path.position(np.clip(ch["s"], 0, problem.path.s_max))[:, 0] if len(ch["s"]) else ch["s"]
        ax.plot(x, ch["difference"], label="with moments - point mass")
        if study.spin_change is not None:
            xs = problem.path.position(np.clip(study.spin_change["s"], 0, problem.path.s_max))[:, 0]
            ax.plot(xs, study.spin_change["difference"], ":", label="Eq. A.1 moments - point mass")
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_xlabel("CoM x [m]")
        ax.set_ylabel("speed difference [m/s]")
        ax.set_title(f"velocity change: max {ch['max_abs']:.3f} m/s ({100 * ch['max_relative']:.1f} %)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)

    def path_panel(ax) -> None:
        pts = problem.path.sample(400)
        ax.plot(pts[:, 0], pts[:, 1], color="0.6", lw=1, label="CoM path")
        _draw_contacts(ax, problem)
        _draw_poses(ax, tr, chain, 12, problem)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        ax.set_title("path, contacts and segment poses")
        ax.grid(alpha=0.3)

    def overview(path: Path) -> None:
        fig, axes = _figure(2, 2, (11, 8), suptitle=True)
        path_panel(axes[0, 0])
        moment_panel(axes[0, 1])
        state_space(axes[1, 0])
        difference_panel(axes[1, 1])
        fig.suptitle(f"{problem.name}: effect of the moments about the CoM")
        _save(fig, path)

    def single(panel: Callable, size=(7, 4.5)) -> Callable[[Path], None]:
        def write(path: Path) -> None:
            fig, ax = _figure(size=size)
            panel(ax)
            ax.set_title(f"{problem.name}: {ax.get_title()}")
            _save(fig, path)
        return write

    def convergence(path: Path) -> None:
        fig, ax = _figure(size=(6, 4))
        ax.semilogy(range(1, len(it.changes) + 1), it.changes, "o-", label="full form")
        if study.spin_only is not None:
            ax.semilogy(range(1, len(study.spin_only.changes) + 1), study.spin_only.changes, "s--",
                        label="Eq. A.1 (spin only)")
        ax.axhline(it.tolerance, color="tab:red", lw=0.8, ls=":", label="tolerance")
        ax.set_xlabel("App. A iteration")
        ax.set_ylabel("max |m computed - m fed| [N m]")
        ax.set_title(f"{problem.name}: convergence of the App. A recursion")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        _save(fig, path)

    return {
        "moments_overview.png": overview,
        "state_space.png": single(state_space),
        "velocity_difference.png": single(difference_panel),
        "moment_profile.png": single(moment_panel),
        "poses.png": single(path_panel, (8, 6)),
        "convergence.png": convergence,
    }


def draw_walking_figure(study: WalkingStudy, name: str, path: str) -> str:
    """Draw one figure of :func:`walking_figures` (in a figure worker); returns its name."""
    walking_figures(study)[name](Path(path))
    return name


def tension_figures(study: TensionStudy, reference: float | None = None) -> dict[str, Callable[[Path], None]]:
    """Figure writers of a constant-tension study (the thesis's Figs. C.2 and C.3)."""
    problem = study.problem
    names = [c.name for c in problem.phase_contacts(0)]
    t = study.states.t
    ref = reference if reference is not None else study.tensions[len(study.tensions) // 2]
    if ref not in study.forces["with"]:
        ref = study.tensions[0]

    def limits(ax, contact: Contact, axis: int) -> None:
        if contact.kind != GRASP:
            return
        # the box is in the contact frame; draw it where that frame is the x-z frame up to sign
        for vec, bounds in ((contact.normal, contact.normal_force), (contact.tangent, contact.tangential_force)):
            if abs(abs(vec[axis]) - 1.0) < 1e-9:
                for b in bounds:
                    ax.axhline(b * vec[axis], color="0.4", lw=0.7, ls=":")

    def grid_of_forces(path: Path, series: list[tuple[str, dict[str, np.ndarray], str]], title: str) -> None:
        fig, axes = _figure(2, 2, (10, 6.5), suptitle=True, sharex=True)
        for col, name in enumerate(names):
            contact = problem.contacts[name]
            for row, axis in enumerate((0, 1)):
                ax = axes[row, col]
                for label, forces, style in series:
                    ax.plot(t, forces[name][:, axis], style, label=label)
                limits(ax, contact, axis)
                ax.set_ylabel(f"{name} {'xz'[axis]}-force [N]")
                ax.grid(alpha=0.3)
        for ax in axes[1]:
            ax.set_xlabel("time t [s]")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(title)
        _save(fig, path)

    def with_without(path: Path) -> None:
        grid_of_forces(path, [("with moments", study.forces["with"][ref], "-"),
                              ("without moments", study.forces["without"][ref], "--")],
                       f"{problem.name}: reaction forces at a constant tension of {ref:g} N, with and without "
                       "moments (dotted: grasp limits)")

    def per_tension(path: Path) -> None:
        grid_of_forces(path, [(f"f_t = {T:g} N", study.forces["with"][T], "-") for T in study.tensions],
                       f"{problem.name}: reaction forces with moments at constant tensions (dotted: grasp limits)")

    def moment_profile(path: Path) -> None:
        fig, ax = _figure(size=(7, 4))
        ax.plot(t, study.moment, label=f"used ({study.moment_source})")
        if study.segment_trace is not None and study.moment_source != "segments":
            ax.plot(t, study.segment_trace.moment, "--", label="segment model (hanging rule)")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("moment about the CoM m_y [N m]")
        ax.set_title(f"{problem.name}: moment about the CoM")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        _save(fig, path)

    return {"forces_with_without.png": with_without, "forces_per_tension.png": per_tension,
            "moment_profile.png": moment_profile}
