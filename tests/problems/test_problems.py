"""Tests of problems/: the schema, the loader and the shipped scenarios.

Bad problems are built by editing the leap's dict or from small TOML strings
written to tmp_path; each one checks its own message. The scenario tests
re-derive the numbers the TOML comments claim (transition places, feasible
tension bands) with independent closed forms, so a change of geometry that
breaks a claim fails here.
"""

from __future__ import annotations

import copy
import math
import pathlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.errors import ProblemError
from problems import (
    SHIPPED_DIR,
    Apex,
    Boundary,
    Problem,
    find_problem,
    list_problems,
    load_problem,
    problem_from_dict,
)

SHIPPED = [name for name, _, _ in list_problems()]


@pytest.fixture(scope="module")
def leap() -> Problem:
    return load_problem("leap")


@pytest.fixture
def leap_dict(leap: Problem) -> dict:
    return copy.deepcopy(leap.raw)


def walk_dict(**overrides) -> dict:
    """A small two-step walk on a monotone polyline (s = arc length, closed form)."""
    d = {
        "name": "walk",
        "body": {"mass": 70.0},
        # Segment 0 from (0, 1) to (0.3, 1.4): length 0.5; segment 1 flat to x = 1.0: length 0.7.
        "path": {
            "kind": "polyline",
            "points": [[0.0, 1.0], [0.3, 1.4], [1.0, 1.4]],
            "corner_rule": "keep_xdot",
        },
        "contacts": {
            "a": {"position": [0.1, 0.4], "normal": [0.0, 1.0], "mu": 0.7},
            "b": {"position": [0.7, 0.4], "normal": [0.0, 1.0], "mu": 0.7},
        },
        "phases": [
            {"name": "one", "contacts": ["a"], "s_end": 0.6, "apex": {"over_contact": True, "speed": 0.5}},
            {"name": "two", "contacts": ["b"], "apex": {"x": 0.7, "speed": 0.4}},
        ],
    }
    d.update(overrides)
    return d


def motion_dict() -> dict:
    return {
        "name": "wedge",
        "body": {"mass": 70.0},
        "path": {"kind": "arc", "center": [0.5, 0.1], "radius": 1.0, "angles_deg": [114.0, 66.0]},
        "contacts": {
            "board": {"position": [0.0, 0.45], "normal_angle_deg": 25.0, "mu": 0.6},
            "rung": {"position": [0.85, 0.30], "normal": [0.0, 1.0], "mu": 0.8},
        },
        "phases": [
            {"name": "first", "contacts": ["rung", "board"], "t_end": 1.0},
            {"name": "second", "contacts": ["rung", "board"]},
        ],
        "motion": {"kind": "oscillation", "center_s": 0.4, "amplitude": 0.1, "period": 1.6, "cycles": 2},
    }


def expect_error(d: dict, match: str, source: pathlib.Path | None = None) -> ProblemError:
    with pytest.raises(ProblemError, match=match) as info:
        problem_from_dict(d, source)
    assert "\n" not in str(info.value)
    return info.value


# --------------------------------------------------------------------------- shipped problems


def test_the_six_scenarios_are_shipped():
    assert SHIPPED == ["arc_line", "brachiation", "brachiation_two_hand", "leap", "stairs", "swing"]


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_problem_loads(name: str):
    problem = load_problem(name)
    assert problem.name == name
    assert problem.description
    assert problem.source == SHIPPED_DIR / f"{name}.toml"
    assert problem.body.mass == 70.0
    for i, phase in enumerate(problem.phases):
        assert 1 <= len(phase.contacts) <= 2
        assert all(isinstance(c.position, np.ndarray) for c in problem.phase_contacts(i))
        if phase.apex is not None:
            assert 0.0 <= problem.apex_s(i) <= problem.path.s_max
    # Every shipped surface uses shoe-like friction and every contact is reachable in principle.
    for contact in problem.contacts.values():
        if contact.kind == "surface":
            assert 0.6 <= contact.mu <= 0.8


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_paths_need_no_hidden_rounding(name: str):
    # A polyline must carry its corner rule (every solver refuses one without).
    path = load_problem(name).path
    assert path.is_smooth or path.corner_rule in ("keep_xdot", "keep_zdot", "leg_impulse")


def test_find_by_name_and_by_path(tmp_path: pathlib.Path, leap: Problem):
    by_name = find_problem("leap")
    assert by_name == SHIPPED_DIR / "leap.toml"
    copy_path = tmp_path / "my_leap.toml"
    copy_path.write_bytes(by_name.read_bytes())
    assert find_problem(copy_path) == copy_path
    assert find_problem(str(copy_path)) == copy_path
    other = load_problem(str(copy_path))
    assert other.source == copy_path
    assert other.name == "leap"  # the name key wins over the file stem
    assert other.path.s_max == pytest.approx(leap.path.s_max, rel=1e-15)
    with pytest.raises(ProblemError, match=r"unknown problem 'lep' \(did you mean leap\?"):
        find_problem("lep")
    with pytest.raises(ProblemError, match=r"nowhere\.toml does not exist"):
        find_problem(tmp_path / "nowhere.toml")


def test_leap_as_in_the_format_page(leap: Problem):
    assert [p.name for p in leap.phases] == ["takeoff", "flight", "landing"]
    assert [p.contacts for p in leap.phases] == [("rung2", "board"), ("board",), ("rung3", "board")]
    assert set(leap.contacts) == {"board", "rung2", "rung3"}
    board = leap.contacts["board"]
    np.testing.assert_allclose(
        board.normal, [math.cos(math.radians(30)), math.sin(math.radians(30))], atol=1e-15
    )
    np.testing.assert_allclose(board.position, [0.0, 0.45])
    assert (board.mu, board.f_min, board.f_max, board.max_reach) == (0.7, 0.0, 2000.0, 1.10)
    np.testing.assert_allclose(leap.contacts["rung3"].position - leap.contacts["rung2"].position, [0.0, 0.30])
    assert leap.path.kind == "rounded" and not leap.path.x_is_monotone
    assert leap.start == Boundary(0.0, 0.0)
    assert leap.end == Boundary(None, 0.0)
    assert (leap.s_start, leap.s_stop) == (0.0, leap.path.s_max)
    assert leap.limits.tension == (-1500.0, 1500.0)
    assert leap.search.switch_points and leap.search.apex_speed == (0.0, 3.0)
    assert leap.search.contacts["board"].position_box == ((-0.05, 0.35), (0.05, 0.55))
    assert leap.objective.kind == "effort" and leap.objective.weights == {"effort": 1.0}
    assert leap.solver.nodes_per_phase == 100 and leap.solver.transcription == "trapezoidal"
    assert leap.baseline.flight_seed_s == 0.34 and leap.baseline.flight_speed_range == (0.0, 4.0)
    assert leap.switch_s() == [None, None]
    assert leap.motion is None and leap.moment is None
    # The farthest point of the path from the board is within the leg's reach, as the file says.
    p = leap.path.evaluate(np.linspace(0.0, leap.path.s_max, 2001))[0]
    assert np.max(np.linalg.norm(p - board.position, axis=1)) == pytest.approx(1.052, abs=1e-3)


def test_defaults_where_the_file_is_silent():
    problem = problem_from_dict(walk_dict())
    assert problem.body.gravity == 9.81
    assert problem.limits.tension is None
    assert problem.start == Boundary(None, None) and problem.end == Boundary(None, None)
    assert problem.search.switch_points is False and problem.search.contacts == {}
    assert problem.objective.kind == "effort" and problem.objective.tension_rate_weight == 0.0
    assert problem.solver.tolerance == 1e-8 and problem.solver.max_iterations == 3000
    assert problem.solver.max_wall_time == 60.0
    assert problem.baseline.epsilon == 1e-3 and problem.baseline.two_contact_rule == "fastest"
    assert problem.baseline.flight_seed_s is None and problem.baseline.max_steps == 200000
    assert problem.contacts["a"].kind == "surface" and problem.contacts["a"].f_min == 0.0
    assert problem.description == ""


# --------------------------------------------------------------------------- places on the path


def test_x_is_converted_to_s_at_load():
    d = walk_dict(start={"x": 0.15, "speed": 0.0}, end={"x": 0.95})
    problem = problem_from_dict(d)
    # s on the first segment is 0.5 / 0.3 per metre of x; on the second, 1 per metre, from s = 0.5.
    assert problem.start.s == pytest.approx(0.25, abs=1e-12)
    assert problem.end.s == pytest.approx(1.15, abs=1e-12)
    assert problem.apex_s(1) == pytest.approx(0.9, abs=1e-12)  # x = 0.7
    assert problem.phases[1].apex == Apex("x", 0.7, 0.4)


def test_x_needs_a_monotone_path(leap_dict: dict):
    leap_dict["start"] = {"x": 0.45, "speed": 0.0}
    expect_error(leap_dict, r"^start\.x needs a path with monotone x; .* give s instead$")


def test_x_off_the_path():
    expect_error(walk_dict(start={"x": 1.5}), r"^start\.x must lie on the path \(0 <= x <= 1\), got 1\.5$")


def test_apex_over_contact_is_where_the_com_is_above_the_foot():
    problem = problem_from_dict(walk_dict())
    s = problem.apex_s(0)
    # Foot a at x = 0.1 lies on the first segment: s = 0.1 * 0.5 / 0.3.
    assert s == pytest.approx(0.5 / 3.0, abs=1e-10)
    assert problem.path.evaluate(s)[0][0] == pytest.approx(0.1, abs=1e-10)


def test_apex_over_contact_outside_the_phase_takes_the_nearest_place():
    d = walk_dict()
    d["phases"][0]["s_end"] = 0.1  # foot a (s = 0.1667) lies beyond the end of phase one
    d["phases"][0]["apex"] = {"over_contact": True, "speed": 0.5}
    problem = problem_from_dict(d)
    assert problem.apex_s(0) == pytest.approx(0.1, abs=1e-8)


@pytest.mark.parametrize("name", ["stairs", "brachiation"])
def test_shipped_over_contact_apexes(name: str):
    problem = load_problem(name)
    for i, phase in enumerate(problem.phases):
        assert phase.apex.where == "over_contact"
        c_x = problem.phase_contacts(i)[0].position[0]
        assert problem.path.evaluate(problem.apex_s(i))[0][0] == pytest.approx(c_x, abs=1e-9)


def test_apex_by_s_and_highest(leap_dict: dict):
    leap_dict["phases"][1]["apex"] = {"highest": True, "speed": 0.0}
    leap_dict["phases"][0]["apex"] = {"s": 0.1, "speed": 0.2}
    problem = problem_from_dict(leap_dict)
    assert problem.apex_s(0) == 0.1
    assert problem.apex_s(1) == problem.path.highest_s()
    # The rounded top of the leap lies below its peak vertex (0.46, 1.34).
    assert 1.30 < problem.path.evaluate(problem.apex_s(1))[0][1] < 1.34
    with pytest.raises(ProblemError, match=r"^phases\[2\]\.apex is not given$"):
        problem.apex_s(2)
    with pytest.raises(ProblemError, match=r"^phases has 3 entries, asked for index 3$"):
        problem.apex_s(3)


def test_arc_line_geometry_and_apexes():
    problem = load_problem("arc_line")
    path = problem.path
    assert path.kind == "spline" and path.x_is_monotone
    assert path.evaluate(problem.apex_s(0))[0][0] == pytest.approx(0.0, abs=1e-12)
    assert path.evaluate(problem.apex_s(1))[0][0] == pytest.approx(0.4, abs=1e-12)
    # The spline follows the intended arc (r = 0.98 about foot 1) then its tangent line within 1 mm.
    p = path.evaluate(np.linspace(0.0, path.s_max, 3001))[0]
    x, z = p[:, 0], p[:, 1]
    z_j, slope = math.sqrt(0.98**2 - 0.2**2), -0.2 / math.sqrt(0.98**2 - 0.2**2)
    intended = np.where(x <= 0.2, np.sqrt(np.clip(0.98**2 - x**2, 0.0, None)), z_j + slope * (x - 0.2))
    assert np.max(np.abs(z - intended)) < 1e-3
    # Adult geometry (docs/physics.md §11): CoM 0.9-1.0 m above both feet at their apexes.
    for i in (0, 1):
        height = path.evaluate(problem.apex_s(i))[0][1] - problem.phase_contacts(i)[0].position[1]
        assert 0.9 <= height <= 1.0


# --------------------------------------------------------------------------- phases and switch points


def test_fixed_switch_points_and_phase_ranges():
    problem = problem_from_dict(walk_dict())
    assert problem.switch_s() == [0.6]
    assert problem.phase_s_range(0) == (0.0, 0.6)
    assert problem.phase_s_range(1) == (0.6, pytest.approx(1.2, abs=1e-12))


def test_free_switch_points_may_omit_s_end():
    d = walk_dict(search={"switch_points": True})
    del d["phases"][0]["s_end"]
    problem = problem_from_dict(d)
    assert problem.switch_s() == [None]
    assert problem.phase_s_range(0) == (0.0, pytest.approx(1.2, abs=1e-12))


# --------------------------------------------------------------------------- motion and moment


def test_oscillation_closed_form():
    problem = problem_from_dict(motion_dict())
    motion = problem.motion
    assert (motion.t_start, motion.t_stop, motion.duration) == (0.0, 3.2, 3.2)
    t = np.linspace(0.0, 3.2, 17)
    s, sd, sdd = motion.s_of_t(t)
    w = 2 * math.pi / 1.6
    np.testing.assert_allclose(s, 0.4 + 0.1 * np.sin(w * t), atol=1e-15)
    np.testing.assert_allclose(sd, 0.1 * w * np.cos(w * t), atol=1e-14)
    np.testing.assert_allclose(sdd, -0.1 * w * w * np.sin(w * t), atol=1e-13)
    assert problem.phase_t_range(0) == (0.0, 1.0) and problem.phase_t_range(1) == (1.0, 3.2)
    lo, hi = problem.phase_s_range(0)
    # Over t in [0, 1] s rises to its crest (t = 0.4) and falls past the centre to s(1).
    assert hi == pytest.approx(0.5, abs=1e-6) and lo == pytest.approx(0.4 + 0.1 * math.sin(w), abs=1e-6)
    with pytest.raises(ProblemError, match=r"^motion is defined from 0 to 3\.2, asked at 3\.5$"):
        motion.s_of_t(3.5)


def test_motion_table_is_a_c2_spline():
    d = motion_dict()
    t = [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5]
    d["motion"] = {"kind": "table", "t": t, "s": [0.4 + 0.1 * math.sin(2 * math.pi * v / 1.5) for v in t]}
    d["phases"][0]["t_end"] = 0.5
    motion = problem_from_dict(d).motion
    s, sd, sdd = motion.s_of_t(np.array(t))
    np.testing.assert_allclose(s, d["motion"]["s"], atol=1e-15)  # interpolates
    h = 1e-5
    tt = np.linspace(0.1, 1.4, 9)
    fd1 = (motion.s_of_t(tt + h)[0] - motion.s_of_t(tt - h)[0]) / (2 * h)
    fd2 = (motion.s_of_t(tt + h)[1] - motion.s_of_t(tt - h)[1]) / (2 * h)
    np.testing.assert_allclose(motion.s_of_t(tt)[1], fd1, atol=1e-8)
    np.testing.assert_allclose(motion.s_of_t(tt)[2], fd2, atol=1e-5)
    # C2: the second derivative is continuous across an interior knot.
    assert motion.s_of_t(0.75 - 1e-9)[2] == pytest.approx(motion.s_of_t(0.75 + 1e-9)[2], abs=1e-6)


def test_moment_constant_and_table():
    d = motion_dict()
    d["moment"] = {"kind": "constant", "value": 3.0}
    moment = problem_from_dict(d).moment
    np.testing.assert_array_equal(moment.value_at(np.array([0.0, 1.0, 2.5])), [3.0, 3.0, 3.0])
    d["moment"] = {"kind": "table", "over": "t", "at": [0.0, 1.0, 2.0, 3.2], "value": [0.0, 40.0, -20.0, 0.0]}
    moment = problem_from_dict(d).moment
    np.testing.assert_allclose(moment.value_at(np.array([0.0, 1.0, 2.0, 3.2])), [0.0, 40.0, -20.0, 0.0])
    with pytest.raises(ProblemError, match=r"^moment\.at is defined from 0 to 3\.2, asked at 4$"):
        moment.value_at(4.0)


# --------------------------------------------------------------------------- overrides


def test_with_overrides_changes_and_revalidates(leap: Problem):
    swept = leap.with_overrides({"contacts.board.mu": 0.5, "limits.tension": [-250.0, -250.0]})
    assert swept.contacts["board"].mu == 0.5 and swept.limits.tension == (-250.0, -250.0)
    assert leap.contacts["board"].mu == 0.7 and leap.raw["contacts"]["board"]["mu"] == 0.7
    assert swept.source == leap.source
    # A row of the friction cone moved with mu: the rows are rebuilt, not copied.
    assert not np.allclose(swept.contacts["board"].rows()[0], leap.contacts["board"].rows()[0])
    apex = leap.with_overrides({"phases[1].apex": {"highest": True, "speed": 0.3}})
    assert apex.phases[1].apex == Apex("highest", None, 0.3)
    with pytest.raises(ProblemError, match=r"^contacts\.board\.mu must be > 0, got -0\.5$"):
        leap.with_overrides({"contacts.board.mu": -0.5})


def test_with_overrides_creates_a_missing_table():
    problem = problem_from_dict(walk_dict())
    assert problem.with_overrides({"limits.tension": [-100.0, 100.0]}).limits.tension == (-100.0, 100.0)


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("contacts.board.muu", r"^unknown key contacts\.board\.muu \(did you mean mu\?\)$"),
        ("contacts.bord.mu", r"^unknown key contacts\.bord \(did you mean board\?\)$"),
        ("phases[7].name", r"^unknown key phases\[7\]\.name \(phases has 3 entries\)$"),
        ("mass", r"^unknown key mass at the top level \(it belongs in \[body\]\)$"),
        ("path.points[0]", r"^unknown key path\.points\[0\] \(path\.points is not an array\)$"),
    ],
)
def test_with_overrides_unknown_name(leap: Problem, name: str, match: str):
    with pytest.raises(ProblemError, match=match) as info:
        leap.with_overrides({name: 1.0})
    assert info.value.field.startswith(name.split("[")[0].split(".")[0])


# --------------------------------------------------------------------------- bad problems


def _set(path: str, value):
    def edit(d: dict) -> None:
        node = d
        keys = path.split(".")
        for key in keys[:-1]:
            node = node[int(key)] if isinstance(node, list) else node[key]
        node[keys[-1]] = value

    return edit


def _drop(path: str):
    def edit(d: dict) -> None:
        node = d
        keys = path.split(".")
        for key in keys[:-1]:
            node = node[int(key)] if isinstance(node, list) else node[key]
        del node[keys[-1]]

    return edit


BAD_LEAPS = [
    ("negative mass", _set("body.mass", -70.0), r"^body\.mass must be > 0, got -70$"),
    ("zero mass", _set("body.mass", 0), r"^body\.mass must be > 0, got 0$"),
    ("zero mu", _set("contacts.board.mu", 0), r"^contacts\.board\.mu must be > 0, got 0$"),
    (
        "unknown key",
        _set("contacts.board.frictoin", 0.7),
        r"^unknown key contacts\.board\.frictoin \(did you mean mu\?\)$",
    ),
    ("typo of a key", _set("body.mas", 70.0), r"^unknown key body\.mas \(did you mean mass\?\)$"),
    (
        "key at the wrong level",
        _set("mass", 70.0),
        r"^unknown key mass at the top level \(it belongs in \[body\]\)$",
    ),
    ("wrong type", _set("body.mass", "heavy"), r'^body\.mass must be a number, got "heavy"$'),
    ("boolean is not a number", _set("body.gravity", True), r"^body\.gravity must be a number, got true$"),
    ("missing field", _drop("contacts.rung2.mu"), r"^contacts\.rung2\.mu is required$"),
    ("missing table", _drop("body"), r"^body is required$"),
    (
        "phase with no contact",
        _set("phases.1.contacts", []),
        r"^phases\[1\]\.contacts must name one or two contacts, got 0$",
    ),
    (
        "phase with three contacts",
        _set("phases.1.contacts", ["rung2", "rung3", "board"]),
        r"^phases\[1\]\.contacts must name one or two contacts, got 3 \(rung2, rung3, board\)$",
    ),
    (
        "phase naming an unknown contact",
        _set("phases.1.contacts", ["rung9"]),
        r"^phases\[1\]\.contacts names unknown contact rung9 \(known: board, rung2, rung3\)$",
    ),
    ("NaN", _set("body.mass", float("nan")), r"^body\.mass must be finite, got nan$"),
    (
        "inf",
        _set("contacts.board.position", [0.0, float("inf")]),
        r"^contacts\.board\.position\[1\] must be finite, got inf$",
    ),
    (
        "lower limit above upper",
        _set("limits.tension", [100.0, -100.0]),
        r"^limits\.tension lower bound 100 is above upper bound -100$",
    ),
    (
        "path with one point",
        _set("path.points", [[0.45, 1.0]]),
        r"^path\.points needs at least 2 points, got 1$",
    ),
    (
        "zero-length segment",
        _set("path.points", [[0.45, 1.0], [0.45, 1.0], [0.46, 1.34]]),
        r"^path\.points segment 0-1 has zero length",
    ),
    (
        "zero normal",
        _set("contacts.rung2.normal", [0.0, 0.0]),
        r"^contacts\.rung2\.normal must not be the zero vector",
    ),
    (
        "corner radius too large",
        _set("path.corner_radius", 0.5),
        r"^path\.corner_radius 0\.5 does not fit at vertex 1",
    ),
    (
        "key of another path kind",
        _set("path.radius", 1.0),
        r'^path\.radius is for kind = "arc" only, not "rounded"$',
    ),
    (
        "motion with start",
        _set(
            "motion", {"kind": "oscillation", "center_s": 0.25, "amplitude": 0.1, "period": 1.0, "cycles": 1}
        ),
        r"^start is not allowed with \[motion\]",
    ),
    (
        "integer count as float",
        _set("solver.nodes_per_phase", 100.0),
        r"^solver\.nodes_per_phase must be an integer, got 100\.0$",
    ),
    ("too few nodes", _set("solver.nodes_per_phase", 1), r"^solver\.nodes_per_phase must be >= 2, got 1$"),
    (
        "unknown transcription",
        _set("solver.transcription", "trapezoid"),
        r"^solver\.transcription must be one of trapezoidal, hermite_simpson, got \"trapezoid\" "
        r"\(did you mean trapezoidal\?\)$",
    ),
    ("zero tolerance", _set("solver.tolerance", 0.0), r"^solver\.tolerance must be > 0, got 0$"),
    ("negative epsilon", _set("baseline.epsilon", -1e-3), r"^baseline\.epsilon must be > 0, got -0\.001$"),
    (
        "unknown two-contact rule",
        _set("baseline.two_contact_rule", "slowest"),
        r"^baseline\.two_contact_rule must be one of fastest, least_effort, got \"slowest\"$",
    ),
    ("bad objective", _set("objective.kind", "speed"), r"^objective\.kind must be one of effort, tension, "),
    (
        "weighted without weights",
        _set("objective.kind", "weighted"),
        r'^objective\.weights is required for kind = "weighted"',
    ),
    ("fit without reference", _set("objective.kind", "fit"), r"^objective\.reference is required for a fit"),
    (
        "f_max below f_min",
        _set("contacts.board.f_max", -5.0),
        r"^contacts\.board\.f_max must be > f_min = 0, got -5$",
    ),
    ("negative f_min", _set("contacts.board.f_min", -1.0), r"^contacts\.board\.f_min must be >= 0, got -1$"),
    ("zero reach", _set("contacts.board.max_reach", 0.0), r"^contacts\.board\.max_reach must be > 0, got 0$"),
    (
        "grasp without its boxes",
        (lambda d: d["contacts"]["rung2"].__setitem__("kind", "grasp")),
        r'^contacts\.rung2\.normal_force is required for kind = "grasp"',
    ),
    (
        "search names an unknown contact",
        _set("search.contacts.rung9", {"along": [[0.0, 0.0], [1.0, 0.0]]}),
        r"^search\.contacts names unknown contact rung9 \(known: board, rung2, rung3\)$",
    ),
    (
        "box min above max",
        _set("search.contacts.board.position_box", [[0.1, 0.35], [0.05, 0.55]]),
        r"^search\.contacts\.board\.position_box x_min 0\.1 is above x_max 0\.05$",
    ),
    (
        "box that misses the contact",
        _set("search.contacts.board.position_box", [[0.1, 0.35], [0.2, 0.55]]),
        r"^search\.contacts\.board\.position_box must contain the contact's position \[0, 0\.45\]$",
    ),
    (
        "negative apex speed bound",
        _set("search.apex_speed", [-1.0, 3.0]),
        r"^search\.apex_speed lower bound must be >= 0, got -1$",
    ),
    (
        "apex given twice",
        _set("phases.1.apex", {"s": 0.2, "highest": True, "speed": 0.0}),
        r"^phases\[1\]\.apex needs exactly one of s, x, over_contact = true, highest = true; "
        r"got s and highest$",
    ),
    (
        "apex without speed",
        _set("phases.1.apex", {"highest": True}),
        r"^phases\[1\]\.apex\.speed is required$",
    ),
    (
        "negative apex speed",
        _set("phases.1.apex", {"s": 0.2, "speed": -1.0}),
        r"^phases\[1\]\.apex\.speed must be >= 0, got -1$",
    ),
    (
        "over_contact in a two-contact phase",
        _set("phases.0.apex", {"over_contact": True, "speed": 0.0}),
        r"^phases\[0\]\.apex\.over_contact needs a one-contact phase, this one has rung2 and board$",
    ),
    (
        "s off the path",
        _set("start.s", 0.7),
        r"^start\.s must lie on the path \(0 <= s <= 0\.498688\), got 0\.7$",
    ),
    ("t_end without motion", _set("phases.0.t_end", 0.4), r"^phases\[0\]\.t_end needs a \[motion\]"),
    (
        "s_end on the last phase",
        _set("phases.2.s_end", 0.4),
        r"^phases\[2\]\.s_end is not allowed on the last phase",
    ),
    (
        "phase names used twice",
        _set("phases.2.name", "takeoff"),
        r'^phases\[2\]\.name "takeoff" is already used by phases\[0\]$',
    ),
    (
        "phases as a single table",
        _set("phases", {"name": "x"}),
        r"^phases must be an array of tables \(\[\[phases\]\]\), got a table$",
    ),
    ("table given a number", _set("body", 3), r"^body must be a table, got 3$"),
    ("key that belongs in [path]", _set("contacts.board.corner_radius", 0.1), r"it belongs in \[path\]\)$"),
    (
        "normal given twice",
        _set("contacts.board.normal", [1.0, 0.0]),
        r"^contacts\.board gives both normal and normal_angle_deg",
    ),
    (
        "flight seed off the path",
        _set("baseline.flight_seed_s", 3.0),
        r"^baseline\.flight_seed_s must lie on the path",
    ),
]


@pytest.mark.parametrize(("case", "edit", "match"), BAD_LEAPS, ids=[c[0] for c in BAD_LEAPS])
def test_bad_leap(leap_dict: dict, case: str, edit, match: str):
    edit(leap_dict)
    expect_error(leap_dict, match)


def test_polyline_without_corner_rule(leap_dict: dict):
    leap_dict["path"] = {"kind": "polyline", "points": leap_dict["path"]["points"]}
    err = expect_error(leap_dict, r'^path\.corner_rule is required for a polyline with corners \(the first at '
                                  r'vertex 1, s = ')
    assert err.field == "path.corner_rule"
    assert 'kind = "rounded"' in str(err)
    assert "(docs/physics.md §3.1)" in str(err)  # the corner rules' section (tests/test_docs.py: it exists)


@pytest.mark.parametrize("points", [[[-0.3, 1.0], [0.3, 1.0]], [[-0.3, 1.0], [0.0, 1.0], [0.3, 1.0]]],
                         ids=["one segment", "straight vertex"])
def test_polyline_without_corners_needs_no_rule(points):
    """A rule is asked for only where there is a corner (PROBLEM_FORMAT.md): a single segment, or
    vertices on one line, load without one, and every solver plans them: the inverted pendulum's
    orbital energy v^2 - (g/h) x^2 is the same at both ends of the symmetric path."""
    import optimizer

    d = {
        "name": "line", "body": {"mass": 70.0}, "path": {"kind": "polyline", "points": points},
        "contacts": {"foot": {"position": [0.0, 0.0], "normal": [0.0, 1.0], "mu": 0.8}},
        "phases": [{"name": "step", "contacts": ["foot"], "apex": {"x": 0.0, "speed": 0.5}}],
    }
    problem = problem_from_dict(d)
    assert problem.path.corner_rule is None and problem.path.corners() == []
    for solver in ("recursion", "qp", "nlp"):
        sol = optimizer.solve(problem, solver)
        assert sol.found, (solver, sol.message)
        assert sol.report.passed and sol.check().passed
        speed = np.hypot(sol.samples.xd, sol.samples.zd)
        exact = math.sqrt(0.5**2 + 9.81 / 1.0 * 0.3**2)
        assert speed[0] == pytest.approx(exact, rel=2e-3) and speed[-1] == pytest.approx(exact, rel=2e-3), solver


def test_unknown_key_records_its_field(leap_dict: dict):
    leap_dict["contacts"]["board"]["frictoin"] = 0.7
    assert expect_error(leap_dict, "frictoin").field == "contacts.board.frictoin"


def test_switch_points_must_increase_inside_the_path(leap_dict: dict):
    leap_dict["search"]["switch_points"] = False
    expect_error(leap_dict, r"^phases\[0\]\.s_end is required \(each phase but the last ends at a given s, ")
    leap_dict["phases"][0]["s_end"] = 0.3
    leap_dict["phases"][1]["s_end"] = 0.2
    expect_error(leap_dict, r"^phases\[1\]\.s_end must be > the previous phase's s_end = 0\.3, got 0\.2$")
    leap_dict["phases"][1]["s_end"] = 0.6
    expect_error(leap_dict, r"^phases\[1\]\.s_end must lie strictly between 0 and 0\.498688, got 0\.6$")
    leap_dict["phases"][1]["s_end"] = 0.4
    assert problem_from_dict(leap_dict).switch_s() == [0.3, 0.4]


def test_apex_outside_its_fixed_phase():
    d = walk_dict()
    d["phases"][1]["apex"] = {"x": 0.2, "speed": 0.4}  # s = 0.333, but phase two starts at s = 0.6
    expect_error(
        d, r"^phases\[1\]\.apex\.x puts the apex at s = 0\.333333, outside the phase \(s from 0\.6 to 1\.2\)$"
    )


def test_motion_rules():
    d = motion_dict()
    d["phases"][0]["t_end"] = 3.5
    expect_error(d, r"^phases\[0\]\.t_end must lie strictly between 0 and 3\.2, got 3\.5$")
    d = motion_dict()
    del d["phases"][0]["t_end"]
    expect_error(d, r"^phases\[0\]\.t_end is required \(with \[motion\]")
    d = motion_dict()
    d["search"] = {"apex_speed": [0.0, 1.0]}
    expect_error(d, r"^search\.apex_speed is not allowed with \[motion\]")
    d = motion_dict()
    d["motion"]["amplitude"] = 0.5
    expect_error(d, r"^motion reaches s = -0\.1 to 0\.9, outside the path \(0 <= s <= 0\.837758\)$")
    d = motion_dict()
    d["motion"]["t"] = [0.0, 1.0]
    expect_error(d, r'^motion\.t is for kind = "table" only, not "oscillation"$')
    d = motion_dict()
    d["motion"] = {"kind": "table", "t": [0.0, 1.0, 0.5], "s": [0.3, 0.4, 0.5]}
    expect_error(d, r"^motion\.t must be strictly increasing, got 0\.5 after 1 at index 2$")
    d = motion_dict()
    d["moment"] = {"kind": "table", "over": "t", "at": [0.0, 1.0], "value": [0.0, 1.0]}
    expect_error(d, r"^moment\.at must cover the motion's time, 0 to 3\.2, got 0 to 1$")
    d = motion_dict()
    d["moment"] = {"kind": "table", "over": "t", "at": [0.0, 3.2], "value": [0.0, 1.0, 2.0]}
    expect_error(d, r"^moment\.value must have as many entries as moment\.at \(2\), got 3$")
    d = motion_dict()
    d["moment"] = {"kind": "sine", "value": 1.0}
    expect_error(d, r'^moment\.kind must be one of constant, table, got "sine"$')


def test_fit_reference_csv(tmp_path: pathlib.Path):
    source = tmp_path / "walk.toml"
    d = walk_dict(objective={"kind": "fit", "reference": "ref.csv"})
    expect_error(d, r"^objective\.reference file .*ref\.csv does not exist", source)
    (tmp_path / "ref.csv").write_text("s,velocity\n0.0,0.5\n0.1,0.6\n")
    expect_error(d, r"^objective\.reference .*ref\.csv needs columns s and speed, got s, velocity$", source)
    (tmp_path / "ref.csv").write_text("s,speed\n0.0,0.5\n0.1,fast\n")
    expect_error(d, r"^objective\.reference .*ref\.csv line 3: 'fast' is not a number$", source)
    (tmp_path / "ref.csv").write_text("s,speed\n0.0,0.5\n0.1,0.6\n")
    objective = problem_from_dict(d, source).objective
    assert objective.reference == (tmp_path / "ref.csv").resolve()
    assert objective.weights == {"fit": 1.0}
    weighted = walk_dict(objective={"kind": "weighted", "weights": {"effort": 1.0, "time": 200.0}})
    assert problem_from_dict(weighted).objective.weights == {"effort": 1.0, "time": 200.0}
    weighted["objective"]["weights"] = {"effrot": 1.0}
    expect_error(weighted, r"^unknown key objective\.weights\.effrot \(did you mean effort\?\)$")


def test_grasp_contact():
    d = walk_dict()
    d["contacts"]["a"] = {
        "position": [0.1, 2.4],
        "normal_angle_deg": -90.0,
        "kind": "grasp",
        "normal_force": [-900.0, 0.0],
        "tangential_force": [-300.0, 300.0],
    }
    contact = problem_from_dict(d).contacts["a"]
    assert contact.can_pull and contact.mu is None
    np.testing.assert_allclose(contact.normal, [0.0, -1.0], atol=1e-15)
    # Hanging straight below with 700 N of pull: normal component -700, inside the box.
    assert contact.worst_margin([0.0, 700.0])[0] == pytest.approx(200.0)
    d["contacts"]["a"]["normal_force"] = [0.0, -900.0]
    expect_error(d, r"^contacts\.a\.normal_force lower bound 0 is above upper bound -900$")


# --------------------------------------------------------------------------- files


def test_empty_file(tmp_path: pathlib.Path):
    path = tmp_path / "empty.toml"
    path.write_text("\n   \n")
    with pytest.raises(ProblemError, match=r"empty\.toml is empty$"):
        load_problem(path)
    path.write_text("# only a comment\n")
    with pytest.raises(ProblemError, match=r"empty\.toml is empty \(only comments\)$"):
        load_problem(path)


def test_toml_syntax_error_names_the_line(tmp_path: pathlib.Path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "broken"\n[body]\nmass = = 70\n')
    with pytest.raises(
        ProblemError, match=r"broken\.toml is not valid TOML: .*\(at line 3, column \d+\)$"
    ) as info:
        load_problem(path)
    assert "\n" not in str(info.value)


def test_small_file_round_trip(tmp_path: pathlib.Path):
    path = tmp_path / "tiny.toml"
    path.write_text(
        """
[body]
mass = 70          # an integer where a float is expected is fine
[path]
kind = "spline"
points = [[0.0, 1.0], [0.5, 1.1], [1.0, 1.0]]
[contacts.foot]
position = [0.5, 0.0]
normal_angle_deg = 90
mu = 0.8
[[phases]]
contacts = ["foot"]
apex = { highest = true, speed = 0.5 }
"""
    )
    problem = load_problem(path)
    assert problem.name == "tiny"  # the file stem, when the file has no name
    assert problem.phases[0].name == "phase0"
    assert isinstance(problem.body.mass, float) and problem.body.mass == 70.0
    np.testing.assert_allclose(problem.contacts["foot"].normal, [0.0, 1.0], atol=1e-15)
    s = problem.apex_s(0)
    assert problem.path.evaluate(s)[0][0] == pytest.approx(
        0.5, abs=1e-9
    )  # symmetric spline: top in the middle


def test_highest_on_a_path_without_top(tmp_path: pathlib.Path):
    d = walk_dict()
    d["path"] = {"kind": "spline", "points": [[0.0, 1.0], [0.5, 1.1], [1.0, 1.2]]}
    d["phases"][1]["apex"] = {"highest": True, "speed": 0.3}
    expect_error(d, r"^phases\[1\]\.apex\.highest cannot be placed: this spline has no top")


# --------------------------------------------------------------------------- properties


@settings(max_examples=40, deadline=None)
@given(
    mass=st.floats(min_value=1.0, max_value=500.0),
    mu=st.floats(min_value=0.05, max_value=2.0),
    speed=st.floats(min_value=0.0, max_value=5.0),
)
def test_valid_numbers_are_kept_exactly(mass: float, mu: float, speed: float):
    d = walk_dict()
    d["body"]["mass"] = mass
    d["contacts"]["b"]["mu"] = mu
    d["phases"][1]["apex"]["speed"] = speed
    problem = problem_from_dict(d)
    assert problem.body.mass == mass and problem.contacts["b"].mu == mu
    assert problem.phases[1].apex.speed == speed


@settings(max_examples=40, deadline=None)
@given(bad=st.one_of(st.floats(max_value=0.0), st.integers(max_value=0)))
def test_non_positive_mass_is_refused(bad):
    d = walk_dict()
    d["body"]["mass"] = bad
    with pytest.raises(ProblemError, match=r"^body\.mass must be (> 0|finite), got "):
        problem_from_dict(d)


@settings(max_examples=30, deadline=None)
@given(
    dx=st.lists(st.floats(min_value=0.05, max_value=1.0), min_size=1, max_size=5),
    dz=st.lists(st.floats(min_value=-0.5, max_value=0.5), min_size=5, max_size=5),
    frac=st.floats(min_value=0.0, max_value=0.99),
)
def test_x_to_s_on_random_monotone_polylines(dx: list[float], dz: list[float], frac: float):
    xs = np.concatenate([[0.0], np.cumsum(dx)])
    zs = 1.0 + np.concatenate([[0.0], np.cumsum(dz[: len(dx)])])
    d = walk_dict()
    d["path"] = {
        "kind": "polyline",
        "points": np.column_stack([xs, zs]).tolist(),
        "corner_rule": "leg_impulse",
    }
    d["contacts"] = {"a": {"position": [0.0, 0.0], "normal": [0.0, 1.0], "mu": 0.7}}
    x = float(frac * xs[-1])
    d["phases"] = [{"name": "only", "contacts": ["a"]}]
    d["start"] = {"x": x}
    problem = problem_from_dict(d)
    # Independent closed form: arc length up to x along the segments.
    seg = np.hypot(np.diff(xs), np.diff(zs))
    k = min(int(np.searchsorted(xs, x, side="right")) - 1, len(dx) - 1)
    expected = seg[:k].sum() + (x - xs[k]) * seg[k] / (xs[k + 1] - xs[k])
    assert problem.start.s == pytest.approx(expected, abs=1e-9)


# --------------------------------------------------------------------------- the scenarios' numbers


def _planar_tension_band(problem: Problem, n: int = 321) -> tuple[np.ndarray, np.ndarray]:
    """Feasible tension interval per sample of a prescribed two-contact motion.

    Independent of models.multicontact: the planar force balance of docs/physics.md §6
    solved directly (sum of forces, moment about the CoM, tension), then each cone
    row, affine in f_t, bounds f_t.
    """
    mass, g = problem.body.mass, problem.body.gravity
    c1, c2 = problem.phase_contacts(0)
    t = np.linspace(problem.motion.t_start, problem.motion.t_stop, n)
    s, sd, sdd = problem.motion.s_of_t(t)
    p, dp, ddp = problem.path.evaluate(s)
    acc = dp * sdd[:, None] + ddp * (sd**2)[:, None]
    if problem.moment is None:
        moment = np.zeros(n)
    else:
        moment = problem.moment.value_at(t if problem.moment.over == "t" else s)
    e12 = (c2.position - c1.position) / np.linalg.norm(c2.position - c1.position)
    lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    for k in range(n):
        r1, r2 = c1.position - p[k], c2.position - p[k]
        A = np.array(
            [[1, 0, 1, 0], [0, 1, 0, 1], [r1[1], -r1[0], r2[1], -r2[0]], [e12[0], e12[1], -e12[0], -e12[1]]]
        )
        f0 = np.linalg.solve(A, [mass * acc[k, 0], mass * (acc[k, 1] + g), moment[k], 0.0])
        f_t = np.linalg.solve(A, [0.0, 0.0, 0.0, 1.0])
        for contact, part in ((c1, slice(0, 2)), (c2, slice(2, 4))):
            G, h = contact.rows()
            base, slope = G @ f0[part], G @ f_t[part]
            for j in range(len(h)):
                if slope[j] > 1e-12:
                    hi[k] = min(hi[k], (h[j] - base[j]) / slope[j])
                elif slope[j] < -1e-12:
                    lo[k] = max(lo[k], (h[j] - base[j]) / slope[j])
    return lo, hi


def test_swing_tension_band_matches_the_file():
    problem = load_problem("swing")
    assert problem.motion.kind == "oscillation" and len(problem.phases) == 1
    lo, hi = _planar_tension_band(problem)
    # The file: the tension must reach about 430 N and may not exceed about 540 N when the
    # body is back, so 430-500 N held through the swing is feasible and 300 or 600 N is not.
    assert lo.max() == pytest.approx(428.0, abs=3.0)
    assert hi.min() == pytest.approx(537.0, abs=3.0)
    assert np.all((lo <= 430.0) & (hi >= 500.0))
    assert np.any(lo > 300.0) and np.any(hi < 600.0)
    t_lo, t_hi = problem.limits.tension
    assert t_lo <= lo.max() and hi.min() <= t_hi


def test_two_hand_brachiation_constant_tensions():
    problem = load_problem("brachiation_two_hand")
    lo, hi = _planar_tension_band(problem)
    t_lo, t_hi = problem.limits.tension
    for tension in (-100.0, -250.0, -400.0):
        assert t_lo <= tension <= t_hi
    feasible = {
        tension: bool(np.all((lo <= tension) & (tension <= hi))) for tension in (-100.0, -250.0, -400.0)
    }
    assert feasible == {-100.0: False, -250.0: True, -400.0: True}
    assert hi.min() == pytest.approx(-158.0, abs=3.0)
    # Moments of the size App. B-C report (up to about 90 N*m).
    peak = np.max(np.abs(problem.moment.value_at(np.linspace(0.0, 1.0, 201))))
    assert 80.0 <= peak <= 100.0


def _straight_segment_curves(problem: Problem, i: int, x: np.ndarray) -> np.ndarray:
    """x-dot^2 along a polyline for phase i from its apex, keep_xdot at the vertices.

    Closed form on each segment z = a x + b (T2.14, docs/physics.md §4): with D the
    path's height above the contact at x = c_x, x-dot^2 - (g/D)(x - c_x)^2 is
    constant; keep_xdot carries x-dot through a vertex.
    """
    g = problem.body.gravity
    pts = np.asarray(problem.path.points)
    c = problem.phase_contacts(i)[0].position
    slope = np.diff(pts[:, 1]) / np.diff(pts[:, 0])
    offset = pts[:-1, 1] - slope * pts[:-1, 0]
    x0 = c[0]
    k0 = int(np.clip(np.searchsorted(pts[:, 0], x0, side="right") - 1, 0, len(slope) - 1))
    v0 = problem.phases[i].apex.speed / math.hypot(1.0, slope[k0])
    out = np.empty_like(x)
    for j, xe in enumerate(x):
        # Walk from the apex to xe through the vertices in between.
        breaks = pts[1:-1, 0]
        inner = np.sort(breaks[(breaks > min(x0, xe)) & (breaks < max(x0, xe))])
        if xe < x0:
            inner = inner[::-1]
        stops = [x0, *inner, xe]
        b = v0**2
        for xa, xb in zip(stops[:-1], stops[1:], strict=True):
            k = int(np.clip(np.searchsorted(pts[:, 0], 0.5 * (xa + xb), side="right") - 1, 0, len(slope) - 1))
            height = offset[k] + slope[k] * c[0] - c[1]
            b += g / height * ((xb - c[0]) ** 2 - (xa - c[0]) ** 2)
        out[j] = b
    return out


@pytest.mark.slow
def test_stairs_seven_steps_in_about_six_and_a_half_seconds():
    problem = load_problem("stairs")
    assert len(problem.contacts) == 7 and len(problem.phases) == 7
    assert problem.path.corner_rule == "keep_xdot" and problem.objective.kind == "fit"
    assert problem.objective.reference.name == "stairs_reference.csv"
    for name, cs in problem.search.contacts.items():
        (x0, z0), (x1, z1) = cs.position_box
        c = problem.contacts[name].position
        assert (x0, x1) == pytest.approx((c[0] - 0.05, c[0] + 0.05), abs=1e-12) and z0 == z1 == c[1]
    feet = [problem.phase_contacts(i)[0].position[0] for i in range(7)]
    total, bounds = 0.0, [float(problem.path.points[0][0])]
    for i in range(6):
        grid = np.linspace(feet[i], feet[i + 1], 1201)
        gap = _straight_segment_curves(problem, i, grid) - _straight_segment_curves(problem, i + 1, grid)
        k = int(np.flatnonzero(gap[:-1] * gap[1:] <= 0.0)[0])
        bounds.append(float(grid[k]))
        # The file: the curves cross near the vertices, half-way between the feet.
        assert grid[k] == pytest.approx(0.5 * (feet[i] + feet[i + 1]), abs=0.01)
    bounds.append(float(problem.path.points[-1][0]))
    for i in range(7):
        x = np.linspace(bounds[i], bounds[i + 1], 801)
        total += np.trapezoid(1.0 / np.sqrt(_straight_segment_curves(problem, i, x)), x)
        # Reach and friction inside the phase: leg no longer than max_reach, |f_x / f_z| below mu.
        c = problem.phase_contacts(i)[0]
        p = problem.path.evaluate(problem.path.s_from_x(x))[0]
        assert np.max(np.linalg.norm(p - c.position, axis=1)) < c.max_reach
        assert np.max(np.abs(p[:, 0] - c.position[0]) / (p[:, 1] - c.position[1])) < 0.35 < c.mu
    assert total == pytest.approx(6.6, abs=0.1)
