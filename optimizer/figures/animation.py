"""The motion of a solve, as an animation and as the data of its report page.

A :class:`Motion` holds what a viewer of a plan wants to see at each sample: the CoM
(x, z) and its signed speed along the path, the phase, each contact's reaction force,
and the body as the segment model's stick figure (:func:`optimizer.figures.poses.solution_poses`:
the walking, wedged-stance or hanging pose rule on the contacts where the solver put
them). :func:`write_animation` plays it at ``speed`` times real time: frame k shows the
plan at ``t0 + k speed / fps``, the CoM and the body interpolated between the two samples
around it (never across a phase change), the forces and the phase of the nearer sample.

Left, the scene: the path, every contact with its force set (the friction cone of a
surface, cut at the largest force it carries, or the box of a grasp), and for each active
contact its force on the body as an arrow from the contact point, drawn to one scale
(``arrow_scale`` metres per newton) so that an arrow leaving its cone is a force leaving
its set. Right, the phase portrait (speed along the path against s), with a cursor at
the frame's state.

The frames are drawn by blitting: the static picture is rendered once, and each frame
restores it and draws only the moving artists (the stick figure, the arrows, the cones of
the active contacts, the CoM, the cursor, the label); a GIF (Pillow, one palette for all
frames, each frame stored as its change from the last) or, where ``ffmpeg`` is on the
PATH, an H.264 MP4.
"""

from __future__ import annotations

import logging
import math
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.contacts import Contact
from models.errors import McsynthError
from models.paths import path_from_dict
from optimizer.figures.poses import DEFAULT_HEIGHT, solution_poses
from optimizer.solution import Solution

log = logging.getLogger(__name__)

#: Frames per second of the animation: smooth enough for a body moving at walking speed,
#: few enough to keep a GIF small and quick to draw.
DEFAULT_FPS = 20
#: [s] how long the last frame is held before the animation loops.
END_HOLD = 1.0
#: At most this many frames: a longer motion is shown at a lower frame rate.
MAX_FRAMES = 300
#: Dots per inch of the frames (the figure is 8.4 x 3.8 in: 672 x 304 pixels).
DEFAULT_DPI = 80


def signed_speed(solution: Solution) -> np.ndarray:
    """CoM speed [m/s] (N,), signed by the direction of travel along the path (ds/dt)."""
    smp = solution.samples
    sign = np.sign(np.gradient(smp.s)) if len(smp.s) > 1 else np.ones(len(smp.s))
    sign[sign == 0] = 1.0
    return np.hypot(smp.xd, smp.zd) * sign


def band_has_width(band: dict | None) -> bool:
    """Whether a feasible band {"s", "speed_lo", "speed_hi"} is more than a line: a walk whose
    apex speeds are fixed has one feasible speed at each s, nothing to shade."""
    if not band:
        return False
    lo, hi = (np.asarray(band[k], dtype=float) for k in ("speed_lo", "speed_hi"))
    width = np.where(np.isfinite(lo) & np.isfinite(hi), hi - lo, 0.0)
    scale = float(np.nanmax(np.abs(np.where(np.isfinite(hi), hi, np.nan)), initial=0.0)) if hi.size else 0.0
    return bool(width.size) and float(width.max()) > 1e-3 * max(scale, 1e-9)


@dataclass
class Motion:
    """A solved motion at its samples, ready to draw.

    Attributes
    ----------
    t, s, speed, x, z: [s], [m], [m/s], [m], [m], (N,) each.
    phase: (N,) int, index into ``phase_names``.
    phase_names: the phases' names.
    contacts: name -> Contact, as solved.
    forces: name -> [N], (N, 2), the reaction force on the body (zero where inactive).
    active: name -> (N,) bool, where the contact carries the body.
    segments: [m], (N, S, 2, 2), each segment's start and end point, or None where no pose
        rule fits the contacts (``body_note`` says why).
    head: [m], (N, 2), the centre of the head (beyond the shoulder, along the trunk), or None.
    head_radius: [m].
    """

    t: np.ndarray
    s: np.ndarray
    speed: np.ndarray
    x: np.ndarray
    z: np.ndarray
    phase: np.ndarray
    phase_names: list[str]
    contacts: dict[str, Contact]
    forces: dict[str, np.ndarray]
    active: dict[str, np.ndarray]
    segments: np.ndarray | None
    head: np.ndarray | None
    head_radius: float
    body_note: str = ""

    @classmethod
    def of_solution(cls, solution: Solution, height: float | None = None) -> Motion:
        smp = solution.samples
        if len(smp.t) == 0:
            raise McsynthError(f"{solution.problem}: the solution has no samples to draw ({solution.message})")
        height = DEFAULT_HEIGHT if height is None else height
        forces = {name: np.asarray(f, float) for name, f in smp.forces.items()}
        segments = head = None
        note = ""
        try:
            chain, theta, root = solution_poses(solution, height)
        except McsynthError as exc:  # no pose rule for these contacts: the CoM alone is drawn
            note = f"no stick figure: {exc}"
            log.info("%s: %s", solution.problem, note)
        else:
            starts, ends = chain.joint_points(theta, root)
            segments = np.stack([starts, ends], axis=2)
            names = chain.names
            trunk = names.index("trunk")
            arm = next(i for i, n in enumerate(names) if n.startswith(("arm", "upper_arm")))
            shoulder = starts[:, arm]
            hip = np.where(np.hypot(*(starts[:, trunk] - shoulder).T)[:, None] < 1e-9, ends[:, trunk],
                           starts[:, trunk])
            up = shoulder - hip
            up /= np.maximum(np.hypot(up[:, 0], up[:, 1]), 1e-12)[:, None]
            head = shoulder + 0.075 * height * up
        return cls(
            t=np.asarray(smp.t, float), s=np.asarray(smp.s, float), speed=signed_speed(solution),
            x=np.asarray(smp.x, float), z=np.asarray(smp.z, float), phase=np.asarray(smp.phase, int),
            phase_names=[ph.name for ph in solution.phases], contacts=solution.contact_objects(),
            forces=forces, active={n: np.linalg.norm(f, axis=1) > 0 for n, f in forces.items()},
            segments=segments, head=head, head_radius=0.055 * height, body_note=note,
        )

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def frames(self, speed: float = 1.0, fps: float = DEFAULT_FPS) -> tuple[np.ndarray, float]:
        """Frame times [s] of an animation at ``speed`` x real time, and the frame rate used
        (lowered so that there are at most :data:`MAX_FRAMES`)."""
        if not (math.isfinite(speed) and speed > 0):
            raise McsynthError(f"animation speed must be a finite number > 0, got {speed}")
        shown = self.duration / speed  # [s] of animation
        fps = min(fps, max(MAX_FRAMES - 1, 1) / shown) if shown > 0 else fps
        count = int(math.floor(shown * fps + 1e-9)) + 1
        times = self.t[0] + np.arange(count) * speed / fps
        if times[-1] < self.t[-1] - 1e-9:
            times = np.append(times, self.t[-1])
        return times, fps

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each time: the sample before it, the one after and the weight of the latter
        (zero across a phase change or a corner impulse, where two samples share a t)."""
        i = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.t) - 1)
        j = np.minimum(i + 1, len(self.t) - 1)
        span = self.t[j] - self.t[i]
        w = np.where(span > 0, (times - self.t[i]) / np.where(span > 0, span, 1.0), 0.0)
        w = np.where(self.phase[j] == self.phase[i], np.clip(w, 0.0, 1.0), 0.0)
        return i, j, w

    def force_set(self, name: str, reach: float) -> np.ndarray:
        """[N], (K, 2): the corners of a contact's force set in world axes, cut at ``reach`` [N]
        along the normal (a surface's cone or a grasp's box)."""
        c = self.contacts[name]
        n, tn = np.asarray(c.normal, float), np.asarray(c.tangent, float)
        if c.kind == "surface":
            top = min(c.f_max, reach) if c.f_max is not None else reach
            lo = c.f_min
            corners = [(lo, -c.mu * lo), (top, -c.mu * top), (top, c.mu * top), (lo, c.mu * lo)]
        else:
            (n0, n1), (t0, t1) = c.normal_force, c.tangential_force
            corners = [(n0, t0), (n1, t0), (n1, t1), (n0, t1)]
        return np.array([fn * n + ft * tn for fn, ft in corners])


def write_animation(path: str | Path, solution: Solution, speed: float = 1.0, fps: float = DEFAULT_FPS,
                    dpi: float = DEFAULT_DPI, band: dict | None = None) -> Path:
    """Write the animation of a solution (GIF, or MP4 where ``path`` ends in ``.mp4``).

    Parameters
    ----------
    path: the file to write.
    solution: a solution with samples.
    speed: playback speed as a multiple of real time (1: real time).
    fps: frames per second (lowered for a long motion, see :data:`MAX_FRAMES`).
    dpi: resolution of the frames.
    band: the feasible band to shade on the phase portrait (default ``solution.band``).
    """
    import matplotlib  # matplotlib costs half a second to import: only a figure needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, FancyArrowPatch, Polygon, Rectangle
    from matplotlib.ticker import MaxNLocator

    path = Path(path)
    motion = Motion.of_solution(solution)
    times, fps = motion.frames(speed, fps)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    mg = solution.mass * solution.gravity

    fig, (ax, ap) = plt.subplots(1, 2, figsize=(8.4, 3.8), dpi=dpi, gridspec_kw={"width_ratios": [1.0, 1.15]})
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.14, top=0.9, wspace=0.25)

    # ---- the scene's static part
    geometry = path_from_dict(solution.path)
    pts = geometry.sample(300)
    ax.plot(pts[:, 0], pts[:, 1], color="0.75", lw=1, zorder=1)
    for k in range(len(motion.phase_names)):
        m = motion.phase == k
        ax.plot(motion.x[m], motion.z[m], color=colours[k % len(colours)], lw=1.5, alpha=0.6, zorder=2)
    peak = {name: float(np.max(np.linalg.norm(f, axis=1), initial=0.0)) for name, f in motion.forces.items()}
    biggest = max(max(peak.values(), default=0.0), mg)
    xs = [pts[:, 0], [c.position[0] for c in motion.contacts.values()]]
    zs = [pts[:, 1], [c.position[1] for c in motion.contacts.values()]]
    if motion.segments is not None:
        xs.append(motion.segments[..., 0].ravel())
        zs.append(motion.segments[..., 1].ravel())
        xs.append((motion.head[:, 0] + motion.head_radius, motion.head[:, 0] - motion.head_radius))
        zs.append((motion.head[:, 1] + motion.head_radius, motion.head[:, 1] - motion.head_radius))
    lo = np.array([min(np.min(v) for v in xs), min(np.min(v) for v in zs)])
    hi = np.array([max(np.max(v) for v in xs), max(np.max(v) for v in zs)])
    extent = float(max(hi - lo))
    arrow_scale = 0.35 * extent / biggest  # [m/N]: the largest force spans 35 % of the scene
    cones = {}
    for j, (name, c) in enumerate(motion.contacts.items()):
        colour = colours[(j + 3) % len(colours)]
        p = np.asarray(c.position, float)
        ax.plot(*p, "ks", ms=4, zorder=3)
        ax.annotate(name, p, textcoords="offset points", xytext=(4, -10), fontsize=7, zorder=3)
        tangent = np.asarray(c.tangent, float)
        if c.kind == "surface":
            ax.plot(*np.c_[p - 0.06 * tangent, p + 0.06 * tangent], color="k", lw=2, zorder=3)
        corners = p + arrow_scale * motion.force_set(name, 1.3 * peak[name])
        lo, hi = np.minimum(lo, corners.min(axis=0)), np.maximum(hi, corners.max(axis=0))
        cone = Polygon(corners, closed=True, fc=colour, ec=colour, alpha=0.2, lw=0.8, animated=True, zorder=2)
        ax.add_patch(cone)
        arrow = FancyArrowPatch(p, p, arrowstyle="-|>", mutation_scale=11, color=colour, lw=2.2,
                                animated=True, zorder=6)
        ax.add_patch(arrow)
        cones[name] = (cone, arrow, p)
    pad = 0.06 * float(max(hi - lo))
    lo, hi = lo - pad, hi + pad
    hi[1] += 0.2 * float(hi[1] - lo[1])  # room for the label at the top
    # one metre as long across as up: widen the narrower range to the axes' own shape
    box = ax.get_position()
    shape = (box.width * fig.get_figwidth()) / (box.height * fig.get_figheight())
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    half = np.maximum(half, [half[1] * shape, half[0] / shape])
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    for axis in (ax.xaxis, ax.yaxis, ap.xaxis, ap.yaxis):  # few ticks: their texts are most of the static picture
        axis.set_major_locator(MaxNLocator(5))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.grid(alpha=0.25)
    ax.set_title(f"{solution.problem} / {solution.solver}: body, forces and their cones", fontsize=9)
    body = LineCollection([], colors="0.15", linewidths=2.2, capstyle="round", animated=True, zorder=5)
    ax.add_collection(body)
    head = Circle((0, 0), motion.head_radius, facecolor="0.95", edgecolor="0.15", lw=1.5, animated=True, zorder=5)
    ax.add_patch(head)
    (com,) = ax.plot([], [], "o", color="k", mfc="w", ms=6, mew=1.5, animated=True, zorder=7)
    # the frame's label (time, phase, forces) is written by Pillow on the finished frame: a
    # matplotlib text costs 5-10 ms a frame, more than everything else moving
    ax.add_patch(Rectangle((0.01, 0.85), 0.98, 0.14, transform=ax.transAxes, fc="w", ec="0.75", lw=0.6,
                           alpha=0.9, zorder=7))
    if motion.segments is None:
        ax.text(0.02, 0.02, motion.body_note[:80], transform=ax.transAxes, fontsize=6, color="0.4")

    # ---- the phase portrait's static part
    band = solution.band if band is None else band
    if band_has_width(band):
        blo, bhi = (np.asarray(band[k], dtype=float) for k in ("speed_lo", "speed_hi"))
        ap.fill_between(np.asarray(band["s"], float), blo, bhi, where=np.isfinite(blo) & np.isfinite(bhi),
                        color="0.88", lw=0, label="feasible band")
    for k, name in enumerate(motion.phase_names):
        m = motion.phase == k
        ap.plot(motion.s[m], motion.speed[m], color=colours[k % len(colours)], lw=1.5, label=name)
    for tr in solution.transitions:
        ap.plot(tr.s, tr.speed, "o", mfc="none", mec="k", ms=6)
    ap.set_xlabel("path parameter s [m]")
    ap.set_ylabel("CoM speed along the path [m/s]")
    ap.set_title("phase portrait", fontsize=9)
    ap.grid(alpha=0.3)
    ap.legend(fontsize=7, loc="best")
    (cursor,) = ap.plot([], [], "o", color="k", mfc="w", ms=7, mew=1.5, animated=True, zorder=7)
    line = ap.axvline(motion.s[0], color="k", lw=0.6, alpha=0.5, animated=True)

    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    moving = [cone for cone, _, _ in cones.values()] + [body, head] + [a for _, a, _ in cones.values()] + \
        [com, line, cursor]
    label_at = ax.transAxes.transform((0.03, 0.975))
    label_at = (float(label_at[0]), float(fig.bbox.height - label_at[1]))  # pixels from the top left
    writer = _Labels(round(9 * dpi / 72.0))
    size = (int(fig.bbox.width), int(fig.bbox.height))
    i, j, w = motion.at(times)
    near = np.where(w > 0.5, j, i)
    frames = []
    for f in range(len(times)):
        a, b, u = i[f], j[f], w[f]
        x = (1 - u) * motion.x[a] + u * motion.x[b]
        z = (1 - u) * motion.z[a] + u * motion.z[b]
        s = (1 - u) * motion.s[a] + u * motion.s[b]
        v = (1 - u) * motion.speed[a] + u * motion.speed[b]
        k = near[f]
        if motion.segments is not None:
            body.set_segments((1 - u) * motion.segments[a] + u * motion.segments[b])
            head.center = tuple((1 - u) * motion.head[a] + u * motion.head[b])
        head.set_visible(motion.segments is not None)
        held = []
        for name, (cone, arrow, p) in cones.items():
            on = bool(motion.active[name][k])
            cone.set_visible(on)
            arrow.set_visible(on)
            if on:
                force = motion.forces[name][k]
                arrow.set_positions(tuple(p), tuple(p + arrow_scale * force))
                # the cone reaches a little past the arrow (or to a tenth of the scene for a small force)
                reach = max(1.3 * float(np.linalg.norm(force)), 0.1 * extent / arrow_scale)
                cone.set_xy(p + arrow_scale * motion.force_set(name, reach))
                held.append(f"{name} {np.linalg.norm(motion.forces[name][k]):.0f} N")
        com.set_data([x], [z])
        cursor.set_data([s], [v])
        line.set_xdata([s, s])
        fig.canvas.restore_region(background)
        for artist in moving:
            artist.axes.draw_artist(artist)
        text = f"t = {times[f]:.2f} s   {motion.phase_names[motion.phase[k]]}\n" + ", ".join(held)
        frames.append(writer.write(fig.canvas.buffer_rgba(), size, label_at, text))
    plt.close(fig)
    if path.suffix == ".mp4":
        _write_mp4(path, frames, fps)
    else:
        _write_gif(path, frames, fps)
    return path


class _Labels:
    """Text written on a frame in matplotlib's own sans-serif font."""

    def __init__(self, size_px: int) -> None:
        from matplotlib import font_manager  # matplotlib and Pillow: only a drawn animation needs them
        from PIL import ImageFont

        self.font = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), max(size_px, 6))

    def write(self, rgba: memoryview, size: tuple[int, int], at: tuple[float, float], text: str):
        """An RGB image of the canvas's RGBA buffer (copied) with the text on it."""
        from PIL import Image, ImageDraw  # Pillow: only a drawn animation needs it

        image = Image.frombytes("RGB", size, rgba, "raw", "RGBX")  # the alpha dropped as it is copied
        ImageDraw.Draw(image).multiline_text(at, text, font=self.font, fill=(20, 20, 20), spacing=2)
        return image


def _write_gif(path: Path, frames: list, fps: float) -> None:
    from PIL import Image  # Pillow: only a drawn animation needs it

    # one palette for every frame, from a strip of frames spread over the motion
    picks = sorted({0, len(frames) // 3, 2 * len(frames) // 3, len(frames) - 1})
    width, height = frames[0].size
    strip = Image.new("RGB", (width, height * len(picks)))
    for j, k in enumerate(picks):
        strip.paste(frames[k], (0, j * height))
    # the octree keeps the thin coloured lines that a median cut merges into their neighbours
    palette = strip.quantize(colors=128, method=Image.Quantize.FASTOCTREE)
    images = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    step = max(int(round(1000.0 / fps / 10.0)) * 10, 20)  # [ms]: GIF delays are in hundredths of a second
    durations = [step] * (len(images) - 1) + [int(END_HOLD * 1000)]
    # optimize: each frame stored with the palette entries it uses, less than half the size
    images[0].save(path, save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True)


def _write_mp4(path: Path, frames: list, fps: float) -> None:
    width, height = frames[0].size
    hold = int(round(END_HOLD * fps))
    command = [shutil.which("ffmpeg") or "ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo",
               "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", f"{fps:.6g}", "-i", "-",
               "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-vcodec", "libx264",
               "-f", "mp4", str(path)]
    data = b"".join(f.tobytes() for f in frames + [frames[-1]] * hold)
    done = subprocess.run(command, input=data, capture_output=True, check=False)
    if done.returncode != 0:
        raise McsynthError(f"ffmpeg could not write {path.name}: {done.stderr.decode(errors='replace').strip()}")
