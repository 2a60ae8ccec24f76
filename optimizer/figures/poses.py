"""Poses of the segment model along a whole plan: the pose rule that fits its contacts.

A plan gives the CoM path and the contacts, not the limbs. :class:`PosePlan` reads what a
pose rule needs (each phase's contacts, where the solver put them, and a CoM height to
tell contacts below the CoM from those above); :func:`make_rule` builds the rule that fits
(:class:`models.poses.StanceRule` for feet on surfaces below the CoM, one a phase for
walking or two for a wedged stance; :class:`models.poses.HangingRule` for hands on holds
above it); :func:`solution_poses` places the body at every sample of a solved plan (the
animation and the report page draw it). :mod:`optimizer.studies.moments` computes the moment about
the CoM from the same poses (thesis App. A).

How this differs from :mod:`models.poses`: that module holds the rules themselves, the
inverse kinematics that places a body at given path parameters of one phase from a
:class:`models.poses.PhaseLayout` (the mathematics). This one knows problems and
solutions: which contact each phase holds, which leg or hand takes it, where the free
limb comes from and goes to, the attitude over the samples, and the samples themselves.

Light on purpose: the figure workers import it beside matplotlib, not the planners.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from models.body import SegmentChain, human_hanger, human_walker
from models.contacts import GRASP, Contact
from models.errors import McsynthError, SolverError
from models.paths import path_from_dict
from models.poses import HangingRule, PhaseLayout, StanceRule, follow_attitude

if TYPE_CHECKING:
    from optimizer.solution import Solution
    from problems import Problem

#: [m] default body height of the segment model: an adult of the shipped problems' 70 kg
DEFAULT_HEIGHT = 1.75
#: [m] finite-difference step in s for the segment angles' derivatives
DIFFERENCE_STEP = 1e-4


@dataclass(frozen=True)
class PosePlan:
    """What a pose rule reads of a plan: the path, each phase's contacts and a CoM height per phase.

    Built from a problem (:meth:`of_problem`: the CoM height at each phase's apex, or at the
    middle of the motion) or from a solved plan (:meth:`of_solution`: the contacts where the
    solver put them, the CoM height averaged over each phase's samples).

    Attributes
    ----------
    path: the CoM path (``evaluate``, ``position``, ``tangent``, ``s_max``).
    phase_contacts: per phase, its contacts in the phase's order.
    com_z: [m], per phase, a CoM height to tell contacts above the CoM from those below.
    mass: [kg]. gravity: [m/s^2].
    s_mid: [m], the middle of the motion along the path.
    """

    path: Any
    phase_contacts: tuple[tuple[Contact, ...], ...]
    com_z: tuple[float, ...]
    mass: float
    gravity: float
    s_mid: float

    @classmethod
    def of_problem(cls, problem: Problem) -> PosePlan:
        s_mid = 0.5 * (problem.s_start + problem.s_stop)
        heights = []
        for k, ph in enumerate(problem.phases):
            try:
                s_ref = problem.apex_s(k) if ph.apex is not None else s_mid
            except McsynthError:
                s_ref = s_mid
            heights.append(float(problem.path.position(s_ref)[1]))
        return cls(problem.path, tuple(problem.phase_contacts(k) for k in range(len(problem.phases))),
                   tuple(heights), problem.body.mass, problem.body.gravity, s_mid)

    @classmethod
    def of_solution(cls, solution: Solution) -> PosePlan:
        contacts = solution.contact_objects()
        smp = solution.samples
        heights = []
        for k in range(len(solution.phases)):
            z = smp.z[smp.phase == k]
            heights.append(float(z.mean()) if len(z) else float(np.mean(smp.z)))
        return cls(path_from_dict(solution.path),
                   tuple(tuple(contacts[n] for n in ph.contacts) for ph in solution.phases),
                   tuple(heights), solution.mass, solution.gravity, float(np.median(smp.s)))


def rule_kind(problem: Problem | PosePlan, two_feet: bool = False) -> str:
    """``"stance"`` (feet on surfaces below the CoM) or ``"hanging"`` (hands on holds above it).

    ``two_feet``: let a stance phase stand on two surfaces (a wedge between a ladder and a
    board, as the leap and the swing); the App. A studies plan walking, one foot a phase.
    Raises SolverError where neither fits (a contact beside the CoM, or a mixture).
    """
    plan = problem if isinstance(problem, PosePlan) else PosePlan.of_problem(problem)
    kinds = set()
    for contacts, com_z in zip(plan.phase_contacts, plan.com_z, strict=True):
        for c in contacts:
            if c.kind == GRASP and c.position[1] > com_z:
                kinds.add("hanging")
            elif c.kind != GRASP and c.position[1] < com_z:
                kinds.add("stance")
            else:
                kinds.add("other")
    feet = (1, 2) if two_feet else (1,)
    if kinds == {"stance"} and all(len(contacts) in feet for contacts in plan.phase_contacts):
        return "stance"
    if kinds == {"hanging"}:
        return "hanging"
    raise SolverError(
        "no pose rule for this problem: the segment model has a walking rule (one surface contact below the CoM "
        "per phase) and a hanging rule (grasps above it); this problem's contacts are neither"
    )


def _forward(plan: PosePlan) -> float:
    xs = [float(contacts[0].position[0]) for contacts in plan.phase_contacts]
    if len(xs) > 1 and xs[-1] != xs[0]:
        return 1.0 if xs[-1] > xs[0] else -1.0
    tangent = plan.path.tangent(plan.s_mid)
    return 1.0 if tangent[0] >= 0 else -1.0


def _released(before: Sequence[Contact], now: Sequence[Contact]) -> np.ndarray | None:
    """Where the free limb of a one-contact phase comes from (or goes to): the contact of the
    neighbouring phase that this phase does not hold."""
    names = {c.name for c in now}
    other = [c for c in before if c.name not in names]
    return np.asarray(other[0].position, float) if other else None


def phase_layouts(problem: Problem | PosePlan, phase_s: Sequence[tuple[float, float]], kind: str
                  ) -> list[PhaseLayout]:
    """One :class:`PhaseLayout` per phase from the plan's phase spans in s.

    Walking: the swing foot comes from the foothold the previous phase held and this one
    lets go, and goes to the one the next phase takes; the first phase's previous foothold
    and the last phase's next one are virtual, mirrored from their neighbour (0.3 body
    heights ahead or behind with a single phase). A foothold keeps its leg from phase to
    phase and a new one takes the leg that was free, so the legs alternate in walking and
    the foot on the leap's board stays one leg. A two-foot phase lists its supports leg a's
    first.
    Hanging: the free hand comes from the previous hold and goes to the next, and starts
    or ends on the holding hand's hold where there is none.
    """
    plan = problem if isinstance(problem, PosePlan) else PosePlan.of_problem(problem)
    phases = plan.phase_contacts
    n = len(phases)
    layouts = []
    forward = _forward(plan)
    legs: dict[str, int] = {}  # contact name -> leg (0: a, 1: b) of the phase before
    for k in range(n):
        contacts = phases[k]
        s0, s1 = phase_s[k]
        if kind == "stance":
            kept = {c.name: legs[c.name] for c in contacts if c.name in legs}
            was_free = [leg for leg in (0, 1) if leg not in legs.values()]
            free = [leg for leg in was_free + [0, 1] if leg not in kept.values()]
            legs = dict(kept)
            for c in contacts:
                if c.name not in legs:
                    legs[c.name] = free.pop(0)
            contacts = tuple(sorted(contacts, key=lambda c: legs[c.name]))
            limb = legs[contacts[0].name]
        else:
            limb = k % 2
        supports = np.array([c.position for c in contacts], float)
        if len(contacts) == 2:
            layouts.append(PhaseLayout(s0, s1, supports))
            continue
        here = supports[0]
        if kind == "stance":
            prev = _released(phases[k - 1], contacts) if k > 0 else None
            nxt = _released(phases[k + 1], contacts) if k + 1 < n else None
            step = np.array([0.3 * DEFAULT_HEIGHT * forward, 0.0])
            prev = prev if prev is not None else (2 * here - nxt if nxt is not None else here - step)
            nxt = nxt if nxt is not None else (2 * here - prev)
        else:
            prev = phases[k - 1][0].position if k > 0 and len(phases[k - 1]) == 1 else None
            nxt = phases[k + 1][0].position if k + 1 < n and len(phases[k + 1]) == 1 else None
        layouts.append(PhaseLayout(s0, s1, supports, None if prev is None else np.asarray(prev, float),
                                   None if nxt is None else np.asarray(nxt, float), limb=limb))
    return layouts


def make_rule(problem: Problem | PosePlan, phase_s: Sequence[tuple[float, float]], height: float = DEFAULT_HEIGHT,
              chain: SegmentChain | None = None, two_feet: bool = False) -> StanceRule | HangingRule:
    """The pose rule that fits the problem (or plan), built on its mass and the given height [m]."""
    plan = problem if isinstance(problem, PosePlan) else PosePlan.of_problem(problem)
    kind = rule_kind(plan, two_feet)
    layouts = phase_layouts(plan, phase_s, kind)
    if kind == "stance":
        return StanceRule(chain or human_walker(plan.mass, height), plan.path, layouts, forward=_forward(plan))
    return HangingRule(chain or human_hanger(plan.mass, height), plan.path, layouts, gravity=plan.gravity)


@dataclass
class MotionStates:
    """Samples of a motion along the path: t [s], s [m], s_dot [1/s], s_ddot [1/s^2], phase (N,)."""

    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    phase: np.ndarray

    def phase_spans(self, phases: int) -> list[tuple[float, float]]:
        spans = []
        for k in range(phases):
            m = self.phase == k
            if not m.any():
                raise McsynthError(f"the motion has no sample in phase {k}")
            spans.append((float(self.s[m].min()), float(self.s[m].max())))
        return spans


def plan_states(problem: Problem | PosePlan, solution: Solution) -> MotionStates:
    """(t, s, s_dot, s_ddot, phase) of a solution's samples, recovered from v and a on the path."""
    smp = solution.samples
    if len(smp.t) == 0:
        raise McsynthError(f"the plan of {solution.problem} has no samples ({solution.message})")
    s = np.clip(smp.s, 0.0, problem.path.s_max)
    _, dp, ddp = problem.path.evaluate(s)
    norm2 = np.einsum("ij,ij->i", dp, dp)
    sdot = np.einsum("ij,ij->i", smp.velocity, dp) / norm2
    sddot = np.einsum("ij,ij->i", smp.acceleration - ddp * (sdot**2)[:, None], dp) / norm2
    return MotionStates(smp.t.copy(), smp.s.copy(), sdot, sddot, smp.phase.copy())


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped into [-pi, pi): ``(angle + pi) % (2 pi) - pi``."""
    shifted = angle + np.pi
    if bool(np.all((shifted >= 0.0) & (shifted < 2 * np.pi))):  # the remainder of these is themselves
        return shifted - np.pi
    return shifted % (2 * np.pi) - np.pi


def attitude_of(rule: HangingRule, states: MotionStates, loops: Mapping[str, Callable[..., Any]] | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body attitude [rad], its rate [rad/s] and acceleration [rad/s^2] along a motion (N,) each.

    Each sample's target is its phase's hang line; the attitude follows it as the critically
    damped pendulum of :class:`models.poses.HangingRule`, starting on the line with its rate.
    ``loops``: compiled loops to step it with, as :func:`models.poses.follow_attitude` takes them.
    """
    target = np.empty(len(states.s))
    for k in np.unique(states.phase):
        idx = np.nonzero(states.phase == k)[0]
        target[idx] = rule.hang_line(states.s[idx], int(k))
    target = np.unwrap(target)
    h = DIFFERENCE_STEP
    s0 = states.s[:1]
    line = rule.hang_line(np.concatenate([s0 - h, s0 + h]), int(states.phase[0]))
    rate0 = float(_wrap(line[1] - line[0]) / (2 * h) * states.sdot[0])
    return follow_attitude(states.t, target, rule.attitude_frequency, rate0=rate0, loops=loops)


def solution_poses(solution: Solution, height: float = DEFAULT_HEIGHT) -> tuple[SegmentChain, np.ndarray,
                                                                                  np.ndarray]:
    """The segment model's pose at every sample of a solved plan, for drawing it.

    The pose rule that fits the plan (walking and wedged stances on one or two feet, or
    hanging), on the contacts where the solver put them; the hanging rule's body attitude
    follows its hang line over the samples (:func:`attitude_of`).

    Returns
    -------
    The chain, the segment angles [rad] (N, S) and the chain's root (hip or shoulder) [m] (N, 2).
    Raises SolverError where no pose rule fits the plan's contacts.
    """
    plan = PosePlan.of_solution(solution)
    states = plan_states(plan, solution)
    rule = make_rule(plan, states.phase_spans(len(solution.phases)), height, two_feet=True)
    attitude = attitude_of(rule, states)[0] if rule.uses_attitude else None
    theta = np.empty((len(states.s), len(rule.chain)))
    root = np.empty((len(states.s), 2))
    s = np.clip(states.s, 0.0, plan.path.s_max)
    for k in np.unique(states.phase):
        idx = np.nonzero(states.phase == k)[0]
        pose = rule.pose(s[idx], int(k), None if attitude is None else attitude[idx])
        theta[idx], root[idx] = pose.theta, pose.root
    return rule.chain, theta, root
