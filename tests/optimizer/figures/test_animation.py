"""The animation of a solve (optimizer/figures/animation.py): the stick figure on the plan, the frames
in time, the force sets drawn, the GIF written."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from matplotlib.path import Path as PolygonPath
from PIL import Image

from models.contacts import Contact
from models.poses import limb_span
from optimizer.figures.animation import END_HOLD, MAX_FRAMES, Motion, write_animation
from optimizer.figures.poses import solution_poses
from optimizer.recursion.plan import plan
from problems import load_problem


@pytest.fixture(scope="module")
def leap():
    return plan(load_problem("leap")).solution


@pytest.fixture(scope="module")
def brachiation():
    return plan(load_problem("brachiation")).solution


def _reaches_for(end, base, target, length) -> None:
    """A limb of ``length`` from ``base`` ends on ``target`` within its easy reach, and falls
    short of it by what :func:`limb_span` leaves beyond."""
    reach = np.hypot(*(base - target).T)
    miss = np.hypot(*(end - target).T)
    assert miss == pytest.approx(reach - limb_span(reach, length), abs=1e-6)


def test_the_stick_figure_carries_the_planned_com_and_stands_on_the_solved_contacts(leap):
    chain, theta, root = solution_poses(leap)
    smp = leap.samples
    assert chain.com(theta, root) == pytest.approx(np.c_[smp.x, smp.z], abs=1e-6)
    ends = chain.joint_points(theta, root)[1]
    feet = {"a": ends[:, chain.index("shank_a")], "b": ends[:, chain.index("shank_b")]}
    contacts = {name: np.asarray(c["position"]) for name, c in leap.contacts.items()}
    leg = chain.segments[chain.index("thigh_a")].length + chain.segments[chain.index("shank_a")].length
    takeoff, flight, landing = (smp.phase == k for k in range(3))
    # the foot on the board is one leg throughout; rung 2's leg lands on rung 3
    for side, contact, where in (("b", "board", takeoff | flight | landing), ("a", "rung2", takeoff),
                                 ("a", "rung3", landing)):
        _reaches_for(feet[side][where], root[where], contacts[contact], leg)
    assert np.hypot(*(feet["b"] - contacts["board"]).T).min() < 1e-9  # and stands on it
    # in flight the free foot travels from rung 2 to rung 3
    swing = feet["a"][flight]
    gap = {name: np.hypot(*(swing - contacts[name]).T) for name in ("rung2", "rung3")}
    assert gap["rung2"][0] < 0.1 < gap["rung3"][0] and gap["rung3"][-1] < 0.1 < gap["rung2"][-1]


def test_the_hanging_figure_holds_on_with_the_hand_of_each_phase(brachiation):
    chain, theta, root = solution_poses(brachiation)
    smp = brachiation.samples
    assert chain.com(theta, root) == pytest.approx(np.c_[smp.x, smp.z], abs=1e-6)
    ends = chain.joint_points(theta, root)[1]
    arm = chain.segments[chain.index("upper_arm_a")].length + chain.segments[chain.index("forearm_a")].length
    for k, ph in enumerate(brachiation.phases):
        hold = np.asarray(brachiation.contacts[ph.contacts[0]]["position"])
        where = smp.phase == k
        hand = ends[where, chain.index("forearm_a" if k % 2 == 0 else "forearm_b")]
        _reaches_for(hand, root[where], hold, arm)


@pytest.mark.parametrize("speed", [1.0, 0.5, 2.0])
def test_frames_run_at_the_asked_speed(leap, speed):
    motion = Motion.of_solution(leap)
    times, fps = motion.frames(speed, 20)
    assert fps == 20
    assert times[0] == motion.t[0] and times[-1] == pytest.approx(motion.t[-1])
    assert np.diff(times)[:-1] == pytest.approx(speed / 20)
    assert 0 < times[-1] - times[-2] <= speed / 20 + 1e-12


def test_a_long_motion_gets_fewer_frames_a_second(leap):
    times, fps = Motion.of_solution(leap).frames(0.01, 20)
    assert len(times) <= MAX_FRAMES + 1 and fps < 20


def test_frames_never_blend_two_phases(leap):
    motion = Motion.of_solution(leap)
    times = np.linspace(motion.t[0], motion.t[-1], 2001)
    i, j, w = motion.at(times)
    assert np.all((w == 0) | (motion.phase[i] == motion.phase[j]))
    assert np.all((motion.t[i] <= times + 1e-12) & (times <= motion.t[j] + 1e-12) | (i == j))
    x = (1 - w) * motion.x[i] + w * motion.x[j]
    inside = motion.phase[i] == motion.phase[j]
    assert x[inside] == pytest.approx(np.interp(times[inside], motion.t, motion.x), abs=1e-9)


SURFACE = Contact.from_dict("board", {"position": [0.0, 0.45], "normal": [0.866, 0.5], "mu": 0.7,
                                      "kind": "surface", "f_min": 20.0, "f_max": 900.0})
GRASP = Contact.from_dict("hold", {"position": [0.0, 2.2], "normal": [0.0, -1.0], "kind": "grasp",
                                   "normal_force": [-1400.0, 50.0], "tangential_force": [-300.0, 300.0]})


@given(st.floats(-2000, 2000), st.floats(-2000, 2000), st.sampled_from([SURFACE, GRASP]))
def test_the_drawn_force_set_is_the_contacts_force_set(fx, fz, contact):
    """A force inside the drawn polygon (cut at 1000 N along the normal) is one the contact's
    rows allow, and one outside is not."""
    motion = Motion.__new__(Motion)
    motion.contacts = {contact.name: contact}
    polygon = PolygonPath(motion.force_set(contact.name, 1000.0))
    force = np.array([fx, fz])
    margins = contact.margins(force)
    along = float(force @ contact.normal)
    if contact.kind == "surface" and along > 1000.0:
        return  # beyond the cut
    if np.min(np.abs(margins)) < 1.0:
        return  # on the edge: either answer
    assert polygon.contains_point(force) == bool(np.all(margins > 0))


def test_the_gif_plays_the_motion_at_real_speed(tmp_path, leap):
    out = write_animation(tmp_path / "animation.gif", leap, speed=1.0, fps=20)
    times, _ = Motion.of_solution(leap).frames(1.0, 20)
    with Image.open(out) as gif:
        assert gif.n_frames == len(times)
        durations, first, last = [], None, None
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
            frame = np.asarray(gif.convert("RGB"), float)
            first = frame if k == 0 else first
            last = frame
    assert durations[:-1] == [50] * (len(times) - 1)  # 20 frames a second
    assert durations[-1] == END_HOLD * 1000
    assert sum(durations[:-1]) / 1000 == pytest.approx(leap.samples.t[-1] - leap.samples.t[0], abs=0.05)
    assert first.shape == (304, 672, 3)
    assert np.abs(first - last).mean() > 1.0  # the body moved
    assert first.std() > 10  # not a blank picture


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="no ffmpeg on the PATH: the GIF is written instead")
def test_an_mp4_where_ffmpeg_is_present(tmp_path, leap):
    out = write_animation(tmp_path / "animation.mp4", leap)
    assert out.read_bytes()[4:8] == b"ftyp"


def test_a_band_of_no_width_is_neither_shaded_nor_listed():
    from optimizer.figures.animation import band_has_width

    s = np.linspace(0, 1, 11)
    line = 1.0 + 0.5 * s
    assert not band_has_width({"s": s, "speed_lo": line, "speed_hi": line + 1e-9})  # a walk with fixed apexes
    assert band_has_width({"s": s, "speed_lo": line, "speed_hi": line + np.where(s > 0.5, 0.2, 0.0)})
    assert not band_has_width({"s": s, "speed_lo": [None] * 11, "speed_hi": [None] * 11})
    assert not band_has_width(None)
