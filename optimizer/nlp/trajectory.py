"""Trajectories of the collocation NLP: a motion sampled in time, and the guesses it starts from.

A :class:`Trajectory` holds t [s], s [m], s_dot, the path acceleration u [m/s^2 of s] and
the tension [N] at samples, and the contact positions [m]: what a warm start (any solver's
Solution, :func:`trajectory_from_solution`) or a prescribed ``[motion]``
(:func:`motion_trajectory`) gives, and what the NLP's own cold guess makes
(:func:`cold_trajectory`): switch points and apexes placed from the problem, one-contact
phases stepped along their phase curves from where their contact can carry the CoM
(:func:`one_contact_curve`, docs/physics.md §4), two-contact phases joined between them, each
sample's tension chosen in its feasible interval (:func:`best_tension`, within
:func:`tension_bounds`). The stage layout placed on a trajectory is :mod:`optimizer.nlp.layout`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from models.contacts import Contact
from models.errors import McsynthError, SolverError
from models.force_rows import phase_rows
from models.moment import moment_about_com
from models.single_contact import attack_denominator

logger = logging.getLogger(__name__)

#: Tension search range [N] per unit body weight where the problem sets no limits
#: (only for guesses: a wedged or hanging adult needs far less than 20 body weights).
UNBOUNDED_TENSION_WEIGHTS = 20.0


@dataclass
class Trajectory:
    """A numeric motion along the path, time-ordered (a guide or a starting point).

    Attributes
    ----------
    t: [s], (N,), non-decreasing.
    s: [m], (N,), path parameter.
    sdot: [m/s per unit s], (N,), ds/dt.
    u: [m/s^2 per unit s], (N,), d2s/dt2.
    tension: [N], (N,), NaN where the phase has one contact.
    phase: (N,) int, phase index per sample.
    positions: contact name -> [m], (2,), contact positions.
    source: where it comes from ("cold", "recursion", "nlp", ...).
    """

    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    u: np.ndarray
    tension: np.ndarray
    phase: np.ndarray
    positions: dict[str, np.ndarray]
    source: str = "cold"

    def phase_samples(self, k: int) -> np.ndarray:
        """Indices of the samples of phase ``k`` (empty where the trajectory skips it)."""
        return np.flatnonzero(self.phase == k)

    def interpolate(self, k: int, t: np.ndarray, name: str) -> np.ndarray:
        """``name`` ("s", "sdot", "u" or "tension") at times ``t`` [s] inside phase ``k``.

        Only the samples of phase ``k`` are used (tension and u jump at switches);
        outside them the end values are held.
        """
        idx = self.phase_samples(k)
        if idx.size == 0:
            raise SolverError(f"the starting trajectory ({self.source}) has no sample in phase {k}")
        tk = self.t[idx]
        values = getattr(self, name)[idx]
        if idx.size == 1:
            return np.full(np.shape(t), float(values[0]))
        # Samples sharing a t (a corner or a switch) would make np.interp pick one arbitrarily.
        keep = np.concatenate([np.diff(tk) > 0, [True]])
        return np.interp(t, tk[keep], values[keep])


def _problem_positions(problem) -> dict[str, np.ndarray]:
    return {name: np.array(c.position, dtype=float) for name, c in problem.contacts.items()}


def moved_contacts(problem, positions: dict[str, np.ndarray]) -> dict[str, Contact]:
    """The problem's contacts moved to ``positions`` [m] (those not named stay)."""
    out = {}
    for name, c in problem.contacts.items():
        pos = positions.get(name)
        out[name] = c if pos is None else c.with_position(np.asarray(pos, dtype=float))
    return out


def trajectory_from_solution(problem, solution) -> Trajectory:
    """A :class:`Trajectory` from any solver's :class:`~optimizer.solution.Solution`.

    ``sdot = p' . v / |p'|^2`` and ``u = p' . (a - p'' sdot^2) / |p'|^2`` are recovered
    from the CoM velocity and acceleration (docs/physics.md §3), so the samples of any
    solver (recursion baseline, QP, NLP) can start the NLP.

    Raises
    ------
    SolverError: the solution's phases are not the problem's (names, in order), or it
        has no finite samples.
    """
    names = [p.name for p in solution.phases]
    expected = [p.name for p in problem.phases]
    if names != expected:
        raise SolverError(
            f"the warm start's phases {names} are not the problem's {expected}; solve the same problem"
        )
    smp = solution.samples
    if len(smp) == 0:
        raise SolverError("the warm start has no samples")
    order = np.argsort(smp.t, kind="stable")
    s = np.clip(smp.s[order], 0.0, problem.path.s_max)
    p, dp, ddp = (np.atleast_2d(a) for a in problem.path.evaluate(s))
    vel = np.column_stack([smp.xd, smp.zd])[order]
    acc = np.column_stack([smp.xdd, smp.zdd])[order]
    norm2 = np.sum(dp * dp, axis=1)
    sdot = np.sum(dp * vel, axis=1) / norm2
    u = np.sum(dp * (acc - ddp * (sdot**2)[:, None]), axis=1) / norm2
    tension = np.asarray(smp.tension, dtype=float)[order]
    positions = _problem_positions(problem)
    for name, d in solution.contacts.items():
        if name in positions:
            positions[name] = np.asarray(d["position"], dtype=float)
    traj = Trajectory(
        t=np.asarray(smp.t, dtype=float)[order],
        s=s,
        sdot=sdot,
        u=u,
        tension=tension,
        phase=np.asarray(smp.phase, dtype=int)[order],
        positions=positions,
        source=solution.solver,
    )
    for name in ("t", "s", "sdot", "u"):
        if not np.all(np.isfinite(getattr(traj, name))):
            raise SolverError(f"the warm start ({solution.solver}) has non-finite {name}")
    return _on_fixed_switches(problem, traj)


def _on_fixed_switches(problem, traj: Trajectory) -> Trajectory:
    """The trajectory with its phases moved to the problem's fixed switch points.

    A warm start may come from a variant of the problem that switches elsewhere (the free
    leap's answer for a fixed-switch leap, a brute force over switch points): its motion
    still starts the NLP well, but the stages must lie where this problem switches. Each
    sample takes the phase its s lies in, and every switch gets a sample (interpolated) in
    both phases it separates. Unchanged where the switches are free, prescribed, already
    where the trajectory switches, or where s does not increase along it.
    """
    if problem.motion is not None or problem.search.switch_points:
        return traj
    switches = problem.switch_s()
    if any(v is None for v in switches) or np.any(np.diff(traj.s) < 0.0):
        return traj
    switches = np.asarray(switches, dtype=float)
    phase = np.searchsorted(switches, traj.s, side="right")
    if np.array_equal(phase, traj.phase):
        return traj
    # one sample at each switch for each side: times where s crosses it, states interpolated
    keep = np.concatenate([np.diff(traj.s) > 0, [True]])
    s_k, t_k = traj.s[keep], traj.t[keep]
    t_sw = np.interp(switches, s_k, t_k)
    columns = {name: np.asarray(getattr(traj, name), dtype=float) for name in ("t", "s", "sdot", "u", "tension")}
    at_switch = {name: np.interp(t_sw, traj.t[keep], col[keep]) for name, col in columns.items() if name != "t"}
    at_switch["t"], at_switch["s"] = t_sw, switches
    order_t = np.concatenate([traj.t, t_sw, t_sw])
    merged = {name: np.concatenate([col, at_switch[name], at_switch[name]]) for name, col in columns.items()}
    merged_phase = np.concatenate([phase, np.arange(len(switches)), np.arange(1, len(switches) + 1)])
    order = np.lexsort((merged_phase, order_t))
    return Trajectory(
        t=merged["t"][order], s=merged["s"][order], sdot=merged["sdot"][order], u=merged["u"][order],
        tension=merged["tension"][order], phase=merged_phase[order], positions=dict(traj.positions),
        source=f"{traj.source} on the problem's switch points",
    )


def _guess_apex_s(problem, k: int) -> float | None:
    if problem.phases[k].apex is None:
        return None
    try:
        return float(problem.apex_s(k))
    except McsynthError as exc:
        logger.info("no apex place for the guess of phase %s: %s", problem.phases[k].name, exc)
        return None


def _guess_switches(problem, apex_s: list[float | None]) -> list[float]:
    """[m] phase-switch guesses: the given s_end, else between apexes, else evenly spread."""
    s0, s1 = problem.s_start, problem.s_stop
    n = len(problem.phases)
    given = [p.s_end for p in problem.phases[:-1]]
    out = []
    for k in range(n - 1):
        if given[k] is not None:
            out.append(float(given[k]))
        elif apex_s[k] is not None and apex_s[k + 1] is not None and apex_s[k + 1] > apex_s[k]:
            out.append(0.5 * (apex_s[k] + apex_s[k + 1]))
        else:
            out.append(s0 + (s1 - s0) * (k + 1) / n)
    # Keep them increasing and inside the motion, whatever the apexes said.
    gap = (s1 - s0) * 1e-3
    for k in range(n - 1):
        lo = (out[k - 1] if k else s0) + gap
        out[k] = min(max(out[k], lo), s1 - gap * (n - 1 - k))
    return out


def best_tension(
    alpha: np.ndarray,
    beta: np.ndarray,
    lo: float,
    hi: float,
    preferred: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Tension per point from rows affine in it: ``margin_r = alpha_r + beta_r f_t`` (docs/physics.md §8).

    Where the feasible interval of f_t (all margins >= 0, inside [lo, hi]) is not empty,
    ``preferred`` clipped into it (or the tension of the largest least margin when
    ``preferred`` is None); where it is empty, the tension of the largest least margin.

    Parameters
    ----------
    alpha: [N], (N, R); beta: [-], (N, R).
    lo, hi: [N], finite bounds of the search.
    preferred: [N], (N,), or None.

    Returns
    -------
    tension [N], (N,); least margin [N] at it, (N,).
    """
    n, r = alpha.shape
    best = np.empty(n)
    search = np.ones(n, dtype=bool)
    if preferred is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = -alpha / beta
        lower = np.max(np.where(beta > 1e-12, bound, -np.inf), axis=1, initial=-np.inf)
        upper = np.min(np.where(beta < -1e-12, bound, np.inf), axis=1, initial=np.inf)
        flat_ok = np.all((np.abs(beta) > 1e-12) | (alpha >= 0.0), axis=1)
        lower, upper = np.maximum(lower, lo), np.minimum(upper, hi)
        ok = flat_ok & (lower <= upper)
        best[ok] = np.clip(np.asarray(preferred, dtype=float)[ok], lower[ok], upper[ok])
        search = ~ok
    if search.any():
        a, b = alpha[search], beta[search]
        m = a.shape[0]
        # Candidates of the concave piecewise-linear max-min: the bounds and pairwise crossings.
        cands = [np.full(m, lo), np.full(m, hi)]
        for i in range(r):
            for j in range(i + 1, r):
                db = b[:, i] - b[:, j]
                with np.errstate(divide="ignore", invalid="ignore"):
                    f = np.where(np.abs(db) > 1e-12, (a[:, j] - a[:, i]) / db, lo)
                cands.append(np.clip(f, lo, hi))
        cand = np.column_stack(cands)  # (m, C)
        least = np.min(a[:, None, :] + b[:, None, :] * cand[:, :, None], axis=2)  # (m, C)
        best[search] = cand[np.arange(m), np.argmax(least, axis=1)]
    margin = np.min(alpha + beta * best[:, None], axis=1)
    return best, margin


def tension_bounds(problem) -> tuple[float, float]:
    """[N] the tension limits, or a wide finite range (for guesses) where the problem has none."""
    if problem.limits.tension is not None:
        return float(problem.limits.tension[0]), float(problem.limits.tension[1])
    wide = UNBOUNDED_TENSION_WEIGHTS * problem.body.mass * problem.body.gravity
    return -wide, wide


def fill_guess_physics(problem, traj: Trajectory) -> None:
    """Set a trajectory's one-contact u to the closed form (docs/physics.md §4) and its
    two-contact tension to the tension of the largest least cone margin (docs/physics.md §8).

    In place. Where the closed form is singular the guessed u is kept.
    """
    contacts = moved_contacts(problem, traj.positions)
    mass, gravity = problem.body.mass, problem.body.gravity
    p, dp, ddp = (np.atleast_2d(a) for a in problem.path.evaluate(np.clip(traj.s, 0.0, problem.path.s_max)))
    m_y = moment_about_com(problem.moment, traj.s, traj.t, clip=True)
    b = traj.sdot**2
    lo, hi = tension_bounds(problem)
    tension = np.full(traj.t.shape, np.nan)
    for k, phase in enumerate(problem.phases):
        idx = traj.phase_samples(k)
        if idx.size == 0:
            continue
        cs = [contacts[name] for name in phase.contacts]
        try:
            rows = phase_rows(p[idx], dp[idx], ddp[idx], cs, mass, gravity, traj.s[idx])
        except McsynthError as exc:
            logger.info("guess of phase %s: %s", phase.name, exc)
            continue
        if len(cs) == 1:
            traj.u[idx] = rows.single_u(b[idx], m_y[idx])
        else:
            alpha = rows.c0 + rows.cu * traj.u[idx, None] + rows.cb * b[idx, None] + rows.cm * m_y[idx, None]
            tension[idx], _ = best_tension(alpha, rows.ct, lo, hi)
    traj.tension = tension


def _carrying_runs(
    problem, k: int, s_grid: np.ndarray, b_grid: np.ndarray, margin: float
) -> list[tuple[float, float, float]]:
    """Stretches of path where phase k's one contact can carry the CoM alone.

    At each grid point: |sin(angle of attack)| > ``margin`` (docs/physics.md §4) and the
    single-contact force of the closed-form motion at the guessed ``b`` inside its force
    set. Returns maximal runs (s_lo, s_hi, sign) of constant attack sign.
    """
    contact = problem.contacts[problem.phases[k].contacts[0]]
    p, dp, ddp = (np.atleast_2d(a) for a in problem.path.evaluate(s_grid))
    try:
        d = np.asarray(attack_denominator(p, dp, contact), dtype=float)
    except McsynthError:
        return []
    ok = np.abs(d) > margin
    if ok.any():
        try:
            rows = phase_rows(p[ok], dp[ok], ddp[ok], [contact], problem.body.mass, problem.body.gravity)
            margins = rows.c0 + rows.cb * b_grid[ok, None]
            ok_force = np.all(margins >= 0.0, axis=1)
            ok[np.flatnonzero(ok)[~ok_force]] = False
        except McsynthError:
            ok[:] = False
    runs = []
    j = 0
    n = len(s_grid)
    while j < n:
        if not ok[j]:
            j += 1
            continue
        i = j
        while j + 1 < n and ok[j + 1] and np.sign(d[j + 1]) == np.sign(d[i]):
            j += 1
        if j > i:
            runs.append((float(s_grid[i]), float(s_grid[j]), float(np.sign(d[i]))))
        j += 1
    return runs


def _place_one_contact_phases(problem, switches: list[float], s_anchor, b_anchor) -> list[float]:
    """Move free switch points so that each one-contact phase without an apex lies on a
    stretch where its contact can carry the CoM (:func:`_carrying_runs`): the longest
    such stretch, nearest the first guess. Phases with an apex keep their place."""
    if not problem.search.switch_points:
        return switches
    s0, s1 = problem.s_start, problem.s_stop
    n = len(problem.phases)
    span = s1 - s0
    grid = np.linspace(s0, s1, 801)
    b_grid = np.interp(grid, s_anchor, b_anchor)
    out = list(switches)
    for k, phase in enumerate(problem.phases):
        if len(phase.contacts) != 1 or phase.apex is not None:
            continue
        lo = s0 + span * 0.1 * k  # leave every earlier phase a little room
        hi = s1 - span * 0.1 * (n - 1 - k)
        window = (grid >= lo) & (grid <= hi)
        runs = _carrying_runs(problem, k, grid[window], b_grid[window], 0.05)
        if not runs:
            continue
        a = out[k - 1] if k > 0 else s0
        b = out[k] if k < n - 1 else s1
        centre, length = 0.5 * (a + b), b - a
        best = max(runs, key=lambda r: (r[1] - r[0], -abs(0.5 * (r[0] + r[1]) - centre)))
        r_lo, r_hi = best[0] + 0.1 * (best[1] - best[0]), best[1] - 0.1 * (best[1] - best[0])
        if r_hi - r_lo > length:
            mid = min(max(centre, r_lo + 0.5 * length), r_hi - 0.5 * length)
            r_lo, r_hi = mid - 0.5 * length, mid + 0.5 * length
        if k > 0:
            out[k - 1] = r_lo
        if k < n - 1:
            out[k] = r_hi
    gap = span * 1e-3
    for k in range(n - 1):
        lo = (out[k - 1] if k else s0) + gap
        out[k] = min(max(out[k], lo), s1 - gap * (n - 1 - k))
    return out


#: Grid points of the cold guess along the path.
GUESS_POINTS = 2001


def one_contact_curve(problem, k: int, grid: np.ndarray, s_from: float, b_from: float) -> np.ndarray:
    """``b = sdot^2`` (N,) of phase k's one-contact motion through ``(s_from, b_from)``.

    With one contact, ``u = ua(s) + ub(s) b + um(s) m_y`` (docs/physics.md §4) and
    ``db/ds = 2 u``, a linear ODE in b, integrated both ways from ``s_from`` with the
    trapezoidal rule (implicit in b, so stable). NaN where the curve stops: b <= 0 (the
    CoM turns back), or the angle of attack too close to zero. A moment given over time
    is left out of this guess.
    """
    contact = problem.contacts[problem.phases[k].contacts[0]]
    p, dp, ddp = (np.atleast_2d(a) for a in problem.path.evaluate(grid))
    out = np.full(len(grid), np.nan)
    try:
        d = np.asarray(attack_denominator(p, dp, contact), dtype=float)
    except McsynthError:
        return out
    ok = np.abs(d) > 1e-3
    ua = np.zeros(len(grid))
    ub = np.zeros(len(grid))
    m = problem.moment
    m_y = moment_about_com(m, grid, clip=True) if (m is not None and m.over == "s") else 0.0 * grid
    if ok.any():
        rows = phase_rows(p[ok], dp[ok], ddp[ok], [contact], problem.body.mass, problem.body.gravity)
        a, b, c = rows.u_single
        ua[ok] = a + c * m_y[ok]
        ub[ok] = b
    j0 = int(np.clip(np.searchsorted(grid, s_from), 0, len(grid) - 1))
    if not ok[j0]:
        return out
    # Start exactly at (s_from, b_from): step from there to the neighbouring grid points.
    for direction in (1, -1):
        s_prev, b_prev = s_from, b_from
        al_prev, be_prev = np.interp(s_from, grid, ua), np.interp(s_from, grid, ub)
        j = j0 if direction == 1 else j0 - 1
        if direction == 1 and grid[j] < s_from:
            j += 1
        while 0 <= j < len(grid) and ok[j]:
            h = grid[j] - s_prev
            denominator = 1.0 - h * ub[j]
            if abs(denominator) < 1e-12:
                break
            b_new = (b_prev * (1.0 + h * be_prev) + h * (al_prev + ua[j])) / denominator
            if not b_new > 0.0:
                break
            out[j] = b_new
            s_prev, b_prev, al_prev, be_prev = grid[j], b_new, ua[j], ub[j]
            j += direction
    return out


def _crossing(grid: np.ndarray, a: np.ndarray, b: np.ndarray, lo: float, hi: float) -> float | None:
    """s in (lo, hi) where two curves cross (the one nearest the middle), else None."""
    inside = (grid > lo) & (grid < hi) & np.isfinite(a) & np.isfinite(b)
    idx = np.flatnonzero(inside)
    if idx.size < 2:
        return None
    diff = a[idx] - b[idx]
    hits = []
    for i in range(idx.size - 1):
        if idx[i + 1] != idx[i] + 1:
            continue
        d0, d1 = diff[i], diff[i + 1]
        if d0 == 0.0 or d0 * d1 < 0.0:
            w = 0.0 if d0 == d1 else d0 / (d0 - d1)
            hits.append(grid[idx[i]] + w * (grid[idx[i + 1]] - grid[idx[i]]))
    if not hits:
        return None
    middle = 0.5 * (lo + hi)
    return float(min(hits, key=lambda s: abs(s - middle)))


def cold_trajectory(problem) -> Trajectory:
    """A guess of a free motion made without any planner (docs/physics.md §4, §5).

    On a grid along the path, ``b = sdot^2`` is:

    - in a one-contact phase with an apex, the phase's own curve through its apex state
      (:func:`one_contact_curve`); neighbouring such phases switch where their curves
      cross, as the thesis's walking planner does (T3.1);
    - elsewhere, piecewise linear in s through the known states (start, apexes, end; a
      free speed gets a nominal one, ``sqrt(g L) / 2`` for a path of length L unless
      apex or boundary speeds say otherwise); a one-contact phase without an apex is
      first placed where its contact can carry the CoM (:func:`_place_one_contact_phases`).

    Other switch points are the given ``s_end``, else midway between apexes, else
    evenly spread. Time follows from ``dt = ds / sdot`` (exact for b linear between grid
    points, so a start or an end at rest takes a finite time). Then
    :func:`fill_guess_physics`.
    """
    s0, s1 = problem.s_start, problem.s_stop
    n_phases = len(problem.phases)
    apex_s = [_guess_apex_s(problem, k) for k in range(n_phases)]
    switches = _guess_switches(problem, apex_s)
    given = [problem.start.speed, problem.end.speed] + [
        p.apex.speed for p in problem.phases if p.apex is not None
    ]
    positive = [v for v in given if v is not None and v > 0]
    nominal = (float(np.mean(positive)) if positive
               else 0.5 * math.sqrt(problem.body.gravity * max(problem.path.length, 0.1)))
    anchors: list[tuple[float, float]] = []

    def add(s: float, speed: float | None) -> None:
        anchors.append((float(s), problem.path.sdot_from_speed(s, nominal if speed is None else speed) ** 2))

    add(s0, problem.start.speed)
    for k, phase in enumerate(problem.phases):
        if apex_s[k] is not None and s0 < apex_s[k] < s1:
            add(apex_s[k], phase.apex.speed)
    add(s1, problem.end.speed)
    anchors.sort()
    # Rest at both ends of a piece would take forever: lift its middle to the nominal speed.
    lifted = [anchors[0]]
    for a, b in zip(anchors[:-1], anchors[1:], strict=True):
        if a[1] <= 0 and b[1] <= 0 and b[0] > a[0]:
            mid = 0.5 * (a[0] + b[0])
            lifted.append((mid, problem.path.sdot_from_speed(mid, nominal) ** 2))
        lifted.append(b)
    s_anchor = np.array([a[0] for a in lifted])
    b_anchor = np.array([a[1] for a in lifted])
    keep = np.concatenate([[True], np.diff(s_anchor) > 1e-12])
    s_anchor, b_anchor = s_anchor[keep], b_anchor[keep]
    switches = _place_one_contact_phases(problem, switches, s_anchor, b_anchor)

    grid = np.linspace(s0, s1, GUESS_POINTS)
    b_grid = np.interp(grid, s_anchor, b_anchor)
    curves: dict[int, np.ndarray] = {}
    for k, phase in enumerate(problem.phases):
        if len(phase.contacts) == 1 and apex_s[k] is not None and s0 <= apex_s[k] <= s1:
            b_apex = problem.path.sdot_from_speed(apex_s[k], phase.apex.speed) ** 2
            if b_apex > 0:
                curves[k] = one_contact_curve(problem, k, grid, apex_s[k], b_apex)
    if problem.search.switch_points:
        for k in range(n_phases - 1):
            if k in curves and k + 1 in curves:
                s_cross = _crossing(grid, curves[k], curves[k + 1], apex_s[k], apex_s[k + 1])
                if s_cross is not None:
                    switches[k] = s_cross
        gap = (s1 - s0) * 1e-3
        for k in range(n_phases - 1):
            lo = (switches[k - 1] if k else s0) + gap
            switches[k] = min(max(switches[k], lo), s1 - gap * (n_phases - 1 - k))
    phase = np.minimum(np.searchsorted(np.array(switches), grid, side="left"), n_phases - 1).astype(int)
    for k, curve in curves.items():
        use = (phase == k) & np.isfinite(curve)
        b_grid[use] = curve[use]
    b_grid = np.maximum(b_grid, 0.0)
    root = np.sqrt(b_grid)
    ds = np.diff(grid)
    both = root[:-1] + root[1:]
    floor = 1e-3 * max(float(root.max(initial=0.0)), 1e-3)
    dt = 2.0 * ds / np.maximum(both, floor)
    t_grid = np.concatenate([[0.0], np.cumsum(dt)])
    u_grid = 0.5 * np.gradient(b_grid, grid)
    traj = Trajectory(
        t=t_grid,
        s=grid,
        sdot=root,
        u=u_grid,
        tension=np.full(grid.shape, np.nan),
        phase=phase,
        positions=_problem_positions(problem),
        source="cold",
    )
    fill_guess_physics(problem, traj)
    return traj


def motion_trajectory(problem, n: int = 2001) -> Trajectory:
    """The prescribed ``[motion]`` as a trajectory (phases by ``t_end``)."""
    motion = problem.motion
    t = np.linspace(motion.t_start, motion.t_stop, n)
    s, sdot, sddot = motion.s_of_t(t)
    ends = np.array([p.t_end for p in problem.phases[:-1]], dtype=float)
    phase = np.searchsorted(ends, t, side="left").astype(int)
    traj = Trajectory(
        t=t, s=np.asarray(s, float), sdot=np.asarray(sdot, float), u=np.asarray(sddot, float),
        tension=np.full(n, np.nan), phase=phase, positions=_problem_positions(problem), source="motion",
    )
    fill_guess_physics(problem, traj)
    return traj
