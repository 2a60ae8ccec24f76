"""Figures of a Solution (docs/physics.md §12): phase portrait, path with contacts and
cones, reaction forces against their cone limits, tension, time trajectories, and the
animation of the motion (:mod:`optimizer.figures.animation`).

Every function takes Solutions (and optional overlays) and writes one PNG; axes
carry units. Matplotlib runs on the Agg backend: no screen is needed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.contacts import Contact  # noqa: E402
from models.paths import path_from_dict  # noqa: E402
from optimizer.figures.animation import band_has_width, signed_speed, write_animation  # noqa: E402
from optimizer.figures.names import figure_names  # noqa: E402
from optimizer.figures.page import write_page  # noqa: E402
from optimizer.solution import Solution  # noqa: E402

_COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _phase_spans(ax, sol: Solution, axis: str = "t") -> None:
    for k, ph in enumerate(sol.phases):
        if axis == "t":
            ax.axvspan(ph.t0, ph.t1, color=_COLOURS[k % len(_COLOURS)], alpha=0.06, lw=0)


def _save(fig, path: Path, **margins: float) -> None:
    # fixed margins: an automatic layout costs more than drawing the figure (about 70 ms each)
    layout = {"left": 0.11, "right": 0.97, "bottom": 0.1, "top": 0.92, "hspace": 0.28, "wspace": 0.32}
    fig.subplots_adjust(**{**layout, **margins})
    fig.savefig(path, dpi=100)
    plt.close(fig)


def phase_portrait(
    path: Path, solutions: Sequence[Solution], labels: Sequence[str] | None = None,
    band: dict | None = None, curves: Sequence[dict] | None = None,
) -> None:
    """CoM speed along the path against s, per phase, with transitions marked.

    band: the optional feasible band {"s", "speed_lo", "speed_hi"} to shade.
    curves: optional raw phase curves [{"s", "speed", "label"}] (e.g. the recursion's
        forward and backward curves before they are cut at the transitions).
    """
    fig, ax = plt.subplots(figsize=(9, 4.5))
    if band is not None:
        # null (no feasible speed) reads as NaN: an empty stretch of the band is left blank
        lo, hi = (np.asarray(band[k], dtype=float) for k in ("speed_lo", "speed_hi"))
        if band_has_width(band):  # a band of no width is neither shaded nor listed
            ax.fill_between(np.asarray(band["s"], float), lo, hi, where=np.isfinite(lo) & np.isfinite(hi),
                            color="0.85", label="feasible band (its switch points)", lw=0)
    for c in curves or []:
        if c.get("label") == "fit reference":
            # on top of the fit, which it should match: black dashes show through the solved curve
            ax.plot(c["s"], c["speed"], lw=1.3, color="k", ls=(0, (3, 2)), zorder=5, label="fit reference")
        else:
            ax.plot(c["s"], c["speed"], lw=0.8, ls=":", color="0.4")
    labels = labels or [s.solver for s in solutions]
    for j, (sol, label) in enumerate(zip(solutions, labels, strict=True)):
        smp = sol.samples
        speed = signed_speed(sol)
        style = "-" if j == 0 else "--"
        for k, ph in enumerate(sol.phases):
            m = smp.phase == k
            if m.any():
                ax.plot(smp.s[m], speed[m], style, color=_COLOURS[k % len(_COLOURS)],
                        label=f"{label}: {ph.name}")
        for tr in sol.transitions:
            ax.plot(tr.s, tr.speed, "o", mfc="none", mec="k", ms=8)
            if tr.polyfit is not None:
                ax.plot(tr.polyfit.s, tr.polyfit.speed, "x", color="k", ms=6)
    ax.set_xlabel("path parameter s [m]")
    ax.set_ylabel("CoM speed along the path [m/s]")
    ax.set_title(f"{solutions[0].problem}: phase portrait (o exact transition, x polyfit)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.subplots_adjust(left=0.08, right=0.76, bottom=0.11, top=0.92)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def path_and_contacts(path: Path, sol: Solution, cone_length: float = 0.15) -> None:
    """The CoM path with the solved samples, contacts, their normals and friction cones."""
    fig, ax = plt.subplots(figsize=(6, 6))
    geometry = path_from_dict(sol.path)
    pts = geometry.sample(400)
    ax.plot(pts[:, 0], pts[:, 1], color="0.6", lw=1, label="seeded CoM path")
    smp = sol.samples
    for k, ph in enumerate(sol.phases):
        m = smp.phase == k
        ax.plot(smp.x[m], smp.z[m], color=_COLOURS[k % len(_COLOURS)], lw=2, label=ph.name)
    for name, d in sol.contacts.items():
        c = Contact.from_dict(name, d)
        p, n, t = c.position, c.normal, c.tangent
        ax.plot(*p, "ks", ms=6)
        ax.annotate(name, p, textcoords="offset points", xytext=(5, -12), fontsize=8)
        if c.kind == "surface":
            half = math.atan(c.mu)
            for sgn in (-1, 1):
                edge = math.cos(half) * n + sgn * math.sin(half) * t
                ax.plot(*np.c_[p, p + cone_length * edge], color="tab:green", lw=1)
            ax.plot(*np.c_[p - 0.08 * t, p + 0.08 * t], color="k", lw=2)
        else:
            ax.plot(*np.c_[p, p + cone_length * n], color="tab:purple", lw=1)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(f"{sol.problem}: CoM path, contacts and friction cones")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    _save(fig, path)


def forces(path: Path, sol: Solution) -> None:
    """Per contact: normal and tangential force against the cone (or box) limits."""
    names = list(sol.contacts)
    fig, axes = plt.subplots(len(names), 1, figsize=(8.5, 2.4 * len(names) + 0.5), sharex=True, squeeze=False)
    smp = sol.samples
    for ax, name in zip(axes[:, 0], names, strict=True):
        c = Contact.from_dict(name, sol.contacts[name])
        f = np.asarray(smp.forces[name])
        active = np.linalg.norm(f, axis=1) > 0
        fn = np.where(active, f @ c.normal, np.nan)
        ft = np.where(active, f @ c.tangent, np.nan)
        ax.plot(smp.t, fn, label="normal f.n")
        ax.plot(smp.t, ft, label="tangential f.t")
        if c.kind == "surface":
            ax.fill_between(smp.t, -c.mu * fn, c.mu * fn, color="tab:orange", alpha=0.15, label="friction limit")
            ax.axhline(c.f_min, color="tab:blue", lw=0.6, ls=":")
            if c.f_max is not None:
                ax.axhline(c.f_max, color="tab:blue", lw=0.6, ls="--")
        else:
            for v in c.normal_force:
                ax.axhline(v, color="tab:blue", lw=0.6, ls="--")
            for v in c.tangential_force:
                ax.axhline(v, color="tab:orange", lw=0.6, ls="--")
        _phase_spans(ax, sol)
        ax.set_ylabel(f"{name} [N]")
        ax.grid(alpha=0.3)
        # beside the axes, where it covers no curve
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    axes[-1, 0].set_xlabel("time t [s]")
    axes[0, 0].set_title(f"{sol.problem}: reaction forces against their limits")
    _save(fig, path, left=0.1, right=0.8, bottom=0.5 / fig.get_figheight(), top=1 - 0.35 / fig.get_figheight())


def tension(path: Path, sol: Solution, limits: tuple[float, float] | None = None) -> None:
    """Internal tension f_t [N] over time, with the feasible interval where known."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    smp = sol.samples
    ti = sol.tension_interval
    if ti:
        lo, hi = np.asarray(ti["lo"], float), np.asarray(ti["hi"], float)
        ok = lo <= hi
        ax.fill_between(ti["t"], np.where(ok, lo, np.nan), np.where(ok, hi, np.nan),
                        color="tab:green", alpha=0.2, label="feasible tension")
    ax.plot(smp.t, smp.tension, color="k", label="tension f_t")
    if limits is not None:
        for v in limits:
            ax.axhline(v, color="tab:red", lw=0.6, ls="--")
    _phase_spans(ax, sol)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("tension f_t [N]")
    ax.set_title(f"{sol.problem}: internal tension (f_t > 0 pushes the contacts apart)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    _save(fig, path, left=0.13, bottom=0.14, top=0.9)


def trajectories(path: Path, solutions: Sequence[Solution], labels: Sequence[str] | None = None) -> None:
    """x(t), z(t) and their velocities."""
    fig, axes = plt.subplots(2, 2, figsize=(8, 5), sharex=True)
    labels = labels or [s.solver for s in solutions]
    for j, (sol, label) in enumerate(zip(solutions, labels, strict=True)):
        smp = sol.samples
        style = "-" if j == 0 else "--"
        axes[0, 0].plot(smp.t, smp.x, style, label=label)
        axes[0, 1].plot(smp.t, smp.z, style, label=label)
        axes[1, 0].plot(smp.t, smp.xd, style, label=label)
        axes[1, 1].plot(smp.t, smp.zd, style, label=label)
    for ax, name in zip(axes.flat, ["x [m]", "z [m]", "x velocity [m/s]", "z velocity [m/s]"], strict=True):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        _phase_spans(ax, solutions[0])
    for ax in axes[1]:
        ax.set_xlabel("time t [s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{solutions[0].problem}: CoM time trajectories")
    _save(fig, path)


def search_map(path: Path, sol: Solution) -> None:
    """The search's cells (``solve.search.map``): the objective over the switch places.

    Two switch places: a heat map over (s1, s2), the grid's cells as squares and the
    refinement's as dots in the same colours, cells without a motion blank; one: the
    objective against s1. The answer's own switch places are marked.
    """
    found = sol.solve.search
    m = found.map
    sw = np.asarray(m.switch_s, float)
    val = np.array([np.nan if v is None else v for v in m.value], float)
    stage = np.asarray(m.stage)
    # the grid's cells the screen left out: their values at its coarser resolution
    screen = np.array([np.nan if v is None else v for v in (m.screen_value or (None,) * len(val))], float)
    screen[np.isfinite(val) | (stage != "grid")] = np.nan
    unit = "N^2 s" if found.objective == "effort" else "s"
    names = [ph.name for ph in sol.phases]
    answer = [tr.s for tr in sol.transitions]
    ok = np.isfinite(val)
    title = (f"{sol.problem}: search over the switch places ({found.cells_feasible} of "
             f"{found.cells_tried} cells feasible; blank: no motion)")
    if sw.shape[1] == 2:
        fig, axes = plt.subplots(1, 2, figsize=(13, 5.6))
        lo, hi = (float(np.nanmin(val)), float(np.nanpercentile(val, 95))) if ok.any() else (0.0, 1.0)
        grid = (stage == "grid") & ok
        fine = ok & ~grid
        coarse = np.isfinite(screen)
        span = (float(sw[:, 0].min()) - 0.02, float(sw[:, 1].max()) + 0.02)
        for k, ax in enumerate(axes):
            if coarse.any():
                ax.scatter(sw[coarse, 0], sw[coarse, 1], c=screen[coarse], cmap="viridis", vmin=lo, vmax=hi,
                           marker="s", s=40 if k == 0 else 120, alpha=0.35, edgecolors="none",
                           label=f"cell of the screen ({found.screen_nodes_per_phase} points a phase)")
            sc = ax.scatter(sw[grid, 0], sw[grid, 1], c=val[grid], cmap="viridis", vmin=lo, vmax=hi, marker="s",
                            s=40 if k == 0 else 120, edgecolors="none", label="cell of the grid")
            if fine.any():
                ax.scatter(sw[fine, 0], sw[fine, 1], c=val[fine], cmap="viridis", vmin=lo, vmax=hi, marker="o",
                           s=10 if k == 0 else 30, edgecolors="k", linewidths=0.3,
                           label="cell of the refinement / another placement")
            if found.best_cell is not None:
                ax.plot(*found.best_cell.switch_s, marker="+", ms=16, mew=2, color="tab:red", ls="none",
                        label=f"best cell ({found.best_value:.6g} {unit})")
            if len(answer) == 2:
                ax.plot(*answer, marker="*", ms=14, color="tab:orange", mec="k", ls="none",
                        label=f"{sol.solver} answer ({sol.objective.value:.6g} {unit})")
            ax.set_xlabel(f"s1 [m] ({names[0]} -> {names[1]})")
            ax.set_ylabel(f"s2 [m] ({names[1]} -> {names[2]})")
            ax.grid(alpha=0.3)
        axes[0].plot(span, span, color="0.6", lw=0.8)
        axes[0].set_xlim(*span)
        axes[0].set_ylim(*span)
        axes[0].set_title("every switch place (s1 < s2)", fontsize=10)
        if found.best_cell is not None:
            b1, b2 = found.best_cell.switch_s
            axes[1].set_xlim(b1 - 0.03, b1 + 0.03)
            axes[1].set_ylim(b2 - 0.03, b2 + 0.03)
        axes[1].set_title("within 3 cm of the best cell", fontsize=10)
        axes[1].legend(fontsize=8, loc="best")
        fig.colorbar(sc, ax=axes, label=f"{found.objective} of the cell [{unit}]")
        fig.suptitle(title, fontsize=11)
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return
    fig, ax = plt.subplots(figsize=(8, 4.5))
    order = np.argsort(sw[:, 0])
    ax.plot(sw[order, 0][ok[order]], val[order][ok[order]], "o", ms=3, label="cells")
    if answer:
        ax.axvline(answer[0], color="tab:orange", label=f"{sol.solver} answer")
    ax.set_xlabel(f"s1 [m] ({names[0]} -> {names[1]})")
    ax.set_ylabel(f"{found.objective} [{unit}]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    _save(fig, path)


def standard_figures(sol: Solution, baseline: Solution | None = None,
                     tension_limits: tuple[float, float] | None = None,
                     curves: Sequence[dict] | None = None, animation_speed: float = 1.0,
                     check: dict | None = None) -> dict:
    """The figure writers every solve produces, for :func:`optimizer.io.output.write_result`.

    ``animation_speed``: playback speed of the animation and the report page's motion, a
    multiple of real time. ``check``: :func:`optimizer.figures.page.check_table` of the solution's
    check, for the report page (recomputed there where not given).
    """
    names = figure_names(sol)
    sols = [sol] + ([baseline] if baseline is not None else [])
    labels = [sol.solver] + ([f"{baseline.solver} (baseline)"] if baseline is not None else [])
    writers = {
        "animation.gif": lambda p: write_animation(p, sol, speed=animation_speed),
        "animation.mp4": lambda p: write_animation(p, sol, speed=animation_speed),
        "phase_portrait.png": lambda p: phase_portrait(p, sols, labels, band=sol.band, curves=curves),
        "path.png": lambda p: path_and_contacts(p, sol),
        "forces.png": lambda p: forces(p, sol),
        "trajectories.png": lambda p: trajectories(p, sols, labels),
        "tension.png": lambda p: tension(p, sol, tension_limits),
        "search.png": lambda p: search_map(p, sol),
        "report.html": lambda p: write_page(p, sol, check, tension_limits, animation_speed,
                                            files=[n for n in names if n != "report.html"] + ["solution.json"]),
    }
    return {name: writers[name] for name in names}
