"""Figures of a sweep, drawn from cells streamed past them (docs/physics.md §8).

A sweep may hold 10^7 cells; its figures never hold them all. Each figure is an
accumulator fed the cells in sweep order:

* :class:`MarginLine` (a sweep over tension alone): the worst margin against
  tension, kept whole up to :data:`FULL_LINE` values, else as the least and the
  largest margin in each of :data:`LINE_BINS` tension bins (the curve drawn as
  that band, a pixel wide);
* :class:`MarginMap` (one swept field against tension): the margin on a reduced
  grid (the mean of the cells in each block of at most :data:`MAP_BINS` blocks a
  side), drawn as one image.

Both find the feasibility boundary at the sweep's full resolution while the
cells go by: wherever ``feasible`` changes between two neighbouring cells (along
tension, or between two rows of the swept field) the boundary lies between
them, at the zero of the margin interpolated linearly where the margin changes
sign, midway otherwise. Those points are drawn over the reduced picture, so the
boundary is where the cells put it, not where a block average does.

A cell is feasible where ``v = margin >= -tol``; a cell infeasible for another
reason than its margin (reach, an LP status, an error) has ``v = NaN``
(grey on the map).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import pathlib
import tempfile
from typing import Any

import numpy as np

from optimizer.io.files import make_plain

logger = logging.getLogger(__name__)

#: Tension values a line figure keeps whole.
FULL_LINE = 4000
#: Tension bins of a longer line figure.
LINE_BINS = 2000
#: Blocks a side of the reduced map.
MAP_BINS = 800
#: Boundary points kept per figure (further ones are dropped, with a log line).
MAX_POINTS = 400_000


def _zero_between(x0, x1, v0, v1) -> np.ndarray:
    """Where the margin crosses zero between two cells (linear), else midway."""
    with np.errstate(all="ignore"):
        frac = v0 / (v0 - v1)
    ok = np.isfinite(frac) & (frac >= 0) & (frac <= 1)
    frac = np.where(ok, frac, 0.5)
    return x0 + (x1 - x0) * frac


def _feasible(v: np.ndarray, tol: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return v >= -tol


class _Points:
    def __init__(self) -> None:
        self.x: list[np.ndarray] = []
        self.y: list[np.ndarray] = []
        self.n = 0
        self.dropped = 0

    def add(self, x: np.ndarray, y: np.ndarray | float) -> None:
        if x.size == 0:
            return
        room = MAX_POINTS - self.n
        if room <= 0:
            self.dropped += x.size
            return
        self.dropped += max(0, x.size - room)
        x = np.asarray(x[:room], float)
        y = np.asarray(y, float)
        self.x.append(x)
        self.y.append(np.full(x.size, float(y)) if y.ndim == 0 else y[: x.size].copy())
        self.n += x.size

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.x:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(self.x), np.concatenate(self.y)


class MarginLine:
    """The worst margin against tension, fed windows of cells in tension order.

    Parameters
    ----------
    lo, hi: the least and the largest tension value of the sweep; n: how many there are.
    step: their spacing (the width of one cell).
    tol: [N] the feasibility tolerance.
    """

    def __init__(self, lo: float, hi: float, n: int, step: float, tol: float) -> None:
        self.lo, self.hi = float(lo), float(hi)
        self.n, self.step, self.tol = int(n), float(step), float(tol)
        self.full = self.n <= FULL_LINE
        self.t_parts: list[np.ndarray] = []
        self.v_parts: list[np.ndarray] = []
        self.vmin = np.full(LINE_BINS, np.nan)
        self.vmax = np.full(LINE_BINS, np.nan)
        self.crossings = _Points()
        self.first: bool | None = None
        self.last: tuple[float, float, bool] | None = None

    def add(self, t: np.ndarray, v: np.ndarray) -> None:
        if t.size == 0:
            return
        if self.full:
            self.t_parts.append(t.copy())
            self.v_parts.append(v.copy())
        else:
            span = self.hi - self.lo
            idx = np.clip(((t - self.lo) / span * LINE_BINS).astype(np.int64), 0, LINE_BINS - 1)
            np.fmin.at(self.vmin, idx, v)
            np.fmax.at(self.vmax, idx, v)
        f = _feasible(v, self.tol)
        if self.first is None:
            self.first = bool(f[0])
        if self.last is not None:
            t = np.concatenate([[self.last[0]], t])
            v = np.concatenate([[self.last[1]], v])
            f = np.concatenate([[self.last[2]], f])
        k = np.flatnonzero(f[1:] != f[:-1])
        self.crossings.add(_zero_between(t[k], t[k + 1], v[k], v[k + 1]), 0.0)
        self.last = (float(t[-1]), float(v[-1]), bool(f[-1]))

    def draw(self, path: pathlib.Path, title: str, x_label: str) -> None:
        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(7, 3.8))
        if self.full:
            t, v = np.concatenate(self.t_parts), np.concatenate(self.v_parts)
            ax.plot(t, v, color="k", lw=1.2, marker="o" if t.size <= 60 else None, ms=4, label="worst margin")
            vals = v[np.isfinite(v)]
        else:
            centre = self.lo + (np.arange(LINE_BINS) + 0.5) * (self.hi - self.lo) / LINE_BINS
            ax.fill_between(centre, self.vmin, self.vmax, color="k", lw=1.0)
            ax.plot(centre, self.vmin, color="k", lw=1.0, label="worst margin")
            vals = np.concatenate([self.vmin[np.isfinite(self.vmin)], self.vmax[np.isfinite(self.vmax)]])
        xs, _ = self.crossings.arrays()
        left, right = self.lo - 0.5 * self.step, self.hi + 0.5 * self.step
        edges = [left, *xs.tolist(), right]
        state = bool(self.first)
        shaded = False
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            if state:
                ax.axvspan(a, b, color="tab:green", alpha=0.18, lw=0, label=None if shaded else "feasible")
                shaded = True
            state = not state
        for x in xs[:40]:
            ax.axvline(x, color="tab:green", lw=0.8, ls=":")
        ax.axhline(0.0, color="tab:red", lw=0.7, ls="--")
        ax.set_xlim(left, right)
        if vals.size:
            pad = 0.05 * max(float(vals.max() - vals.min()), 1.0)
            ax.set_ylim(min(float(vals.min()), 0.0) - pad, max(float(vals.max()), 0.0) + pad)
        ax.set_xlabel(x_label)
        ax.set_ylabel("worst margin over the motion [N]")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        save(fig, path)


class MarginMap:
    """The margin over (swept field, tension), fed whole rows of the field in order.

    Parameters
    ----------
    values: the field's values (ascending), (P,); tension: (T,).
    steps: (field step, tension step), the sizes of one cell.
    tol: [N] the feasibility tolerance.
    """

    def __init__(self, values: np.ndarray, tension: np.ndarray, steps: tuple[float, float], tol: float) -> None:
        self.pv, self.tv = np.asarray(values, float), np.asarray(tension, float)
        self.dp, self.dt = steps
        self.tol = tol
        self.rp, self.rt = min(self.pv.size, MAP_BINS), min(self.tv.size, MAP_BINS)
        self.col_start = (np.arange(self.rt) * self.tv.size + self.rt - 1) // self.rt
        self.sum = np.zeros((self.rp, self.rt))
        self.count = np.zeros((self.rp, self.rt), np.int64)
        self.points = _Points()
        self.prev: tuple[int, np.ndarray] | None = None

    @property
    def exact(self) -> bool:
        return self.rp == self.pv.size and self.rt == self.tv.size

    def add_row(self, r: int, v: np.ndarray) -> None:
        v = np.asarray(v, float)
        finite = np.isfinite(v)
        b = (r * self.rp) // self.pv.size
        self.sum[b] += np.add.reduceat(np.where(finite, v, 0.0), self.col_start)
        self.count[b] += np.add.reduceat(finite.astype(np.int64), self.col_start)
        f = _feasible(v, self.tol)
        k = np.flatnonzero(f[1:] != f[:-1])
        self.points.add(_zero_between(self.tv[k], self.tv[k + 1], v[k], v[k + 1]), self.pv[r])
        if self.prev is not None:
            r0, v0 = self.prev
            k = np.flatnonzero(f != _feasible(v0, self.tol))
            self.points.add(self.tv[k], _zero_between(self.pv[r0], self.pv[r], v0[k], v[k]))
        self.prev = (r, v)

    def draw(self, path: pathlib.Path, title: str, x_label: str, y_label: str) -> None:
        plt = _pyplot()
        with np.errstate(all="ignore"):
            image = self.sum / self.count
        image[self.count == 0] = np.nan
        fig, ax = plt.subplots(figsize=(7, 4.5))
        lim = float(np.nanmax(np.abs(image))) if np.isfinite(image).any() else 1.0
        lim = lim if lim > 0 else 1.0
        extent = (self.tv[0] - 0.5 * self.dt, self.tv[-1] + 0.5 * self.dt,
                  self.pv[0] - 0.5 * self.dp, self.pv[-1] + 0.5 * self.dp)
        cmap = plt.get_cmap("RdYlGn").with_extremes(bad="0.75")
        im = ax.imshow(image, origin="lower", extent=extent, aspect="auto", interpolation="nearest", cmap=cmap,
                       vmin=-lim, vmax=lim)
        fig.colorbar(im, ax=ax, label="worst margin [N] (> 0 feasible)")
        xs, ys = self.points.arrays()
        if self.points.dropped:
            logger.info("%s: %d boundary points beyond %d not drawn", path.name, self.points.dropped, MAX_POINTS)
        label = "feasibility boundary (margin = 0)"
        scale = 1.0
        if self.exact and min(image.shape) > 1 and np.isfinite(image).all():
            ax.contour(self.tv, self.pv, image, levels=[-self.tol], colors="k", linewidths=1.0, linestyles="solid")
            ax.plot([], [], color="k", lw=1.0, label=label)
        elif xs.size:
            size = 16 if xs.size < 200 else 4 if xs.size < 2000 else 0.4
            ax.scatter(xs, ys, s=size, c="k", marker="o" if xs.size < 200 else ".", lw=0, rasterized=True,
                       label=label)
            scale = max(1.0, 4.0 / size)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper right", markerscale=scale)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        reduced = "" if self.exact else f"; {self.pv.size} x {self.tv.size} cells shown as {self.rp} x {self.rt}"
        ax.set_title(title + reduced, fontsize=9)
        save(fig, path)


def tension_band(out: pathlib.Path, problem: Any, samples: int) -> list[pathlib.Path]:
    """The feasible tension over time of the (unswept) motion: tension_interval.json and its plot."""
    from optimizer.fixed_geometry.motion import motion_tension_interval  # the models (casadi): one figure's need

    plt = _pyplot()
    ti = motion_tension_interval(problem, samples)
    path_json = out / "tension_interval.json"
    write_text(path_json, json.dumps(ti, indent=1, allow_nan=False) + "\n")
    t = np.array(ti["t"], float)
    lo = np.array([np.nan if v is None else v for v in ti["lo"]], float)
    hi = np.array([np.nan if v is None else v for v in ti["hi"]], float)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ok = lo <= hi
    ax.fill_between(t, np.where(ok, lo, np.nan), np.where(ok, hi, np.nan), color="tab:green", alpha=0.3,
                    label="feasible tension", lw=0)
    ax.plot(t, lo, color="tab:blue", lw=0.8, label="lower bound")
    ax.plot(t, hi, color="tab:red", lw=0.8, label="upper bound")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("tension f_t [N]")
    ax.set_title(f"{problem.name}: feasible tension over the motion (closed form)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    path_png = out / "tension_band.png"
    save(fig, path_png)
    return [path_json, path_png]


def _pyplot():
    import matplotlib  # matplotlib costs half a second to import: only a figure needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_text(path: pathlib.Path, text: str) -> None:
    """Write a file whole or not at all (a temporary name, then a rename)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        make_plain(tmp)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def save(fig, path: pathlib.Path) -> None:
    """Save a figure whole or not at all, and close it."""
    plt = _pyplot()
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    make_plain(tmp)
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
