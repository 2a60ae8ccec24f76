"""Phase-curve integration of the recursion baseline (docs/physics.md §5, thesis Eqs. 2.22-2.23).

The state is (s, s_dot) on a CoM path; the path acceleration u = s_ddot comes
from a callback (the single-contact closed form of docs/physics.md §4, or the
two-contact rule of the leap planner). One step of length epsilon [s] is

    s_dot[k+1] = s_dot[k] + u[k] epsilon
    s[k+1]     = s[k] + s_dot[k] epsilon + 0.5 u[k] epsilon**2        (T2.23)

which is first order in epsilon. The thesis's Eq. 2.24 divides by u and breaks
at every apex of an inverted pendulum (u = 0); it is not used. A negative
epsilon integrates backward in time.

Integration stops, and says why, at a horizon in s (the last step is shortened
so that the curve ends on the horizon), where the speed reaches zero (the last
step is shortened to end at s_dot = 0), where the acceleration is singular, or
when the step budget is spent.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from models.errors import AccelerationUnavailable, McsynthError, SingularConfigurationError
from optimizer.runtime.tiered import TieredKernels


class Stop(enum.StrEnum):
    """Why a phase curve ended."""

    HORIZON = "horizon"
    ZERO_SPEED = "zero_speed"
    SINGULAR = "singular"
    STEP_BUDGET = "step_budget"
    INFEASIBLE = "infeasible"  # the acceleration rule found no feasible value


@dataclass
class PhaseCurve:
    """A sampled phase curve in integration order.

    Attributes
    ----------
    t: [s], (K,), time from the start state (negative when integrating backward).
    s: [m or path parameter], (K,).
    sdot: [1/s * parameter], (K,), path-parameter rate.
    u: (K,), path acceleration used at each sample (the last one evaluated at the end state
        where possible, else repeated).
    stop: why integration ended; message: one sentence on it.
    """

    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    u: np.ndarray
    stop: Stop
    message: str
    epsilon: float

    def __len__(self) -> int:
        return len(self.s)

    def time_ordered(self) -> PhaseCurve:
        """The same curve with time increasing (reverses a backward curve)."""
        if self.epsilon > 0:
            return self
        rev = slice(None, None, -1)
        return PhaseCurve(self.t[rev], self.s[rev], self.sdot[rev], self.u[rev], self.stop, self.message, self.epsilon)


def _check_start(s0: float, sdot0: float, epsilon: float, s_range: tuple[float, float]) -> None:
    if not (math.isfinite(s0) and math.isfinite(sdot0)):
        raise McsynthError(f"start state (s = {s0}, s_dot = {sdot0}) is not finite")
    if not (math.isfinite(epsilon) and epsilon != 0.0):
        raise McsynthError(f"epsilon must be a finite non-zero time step [s], got {epsilon}")
    lo, hi = s_range
    if not (lo - 1e-9 <= s0 <= hi + 1e-9):
        raise McsynthError(f"start s = {s0:.6g} is off the path's range [{lo:.6g}, {hi:.6g}]")


def _fraction_to(target: float, s: float, sdot: float, u: float, epsilon: float) -> float:
    """Smallest tau in (0, 1] with s + sdot tau eps + 0.5 u (tau eps)^2 = target."""
    a, b, c = 0.5 * u * epsilon * epsilon, sdot * epsilon, s - target
    if abs(a) < 1e-300:
        return min(1.0, max(0.0, -c / b)) if b != 0 else 1.0
    disc = b * b - 4 * a * c
    if disc < 0:
        return 1.0
    r = math.sqrt(disc)
    roots = sorted(x for x in ((-b - r) / (2 * a), (-b + r) / (2 * a)) if 0.0 <= x <= 1.0 + 1e-12)
    return min(roots[0], 1.0) if roots else 1.0


def integrate(
    acceleration: Callable[[float, float], float],
    s0: float,
    sdot0: float,
    epsilon: float,
    s_range: tuple[float, float],
    max_steps: int = 200_000,
    denominator: Callable[[float], float] | None = None,
) -> PhaseCurve:
    """Integrate a phase curve with the T2.23 update.

    Parameters
    ----------
    acceleration: u(s, s_dot); may raise SingularConfigurationError (singular point) or
        AccelerationUnavailable (no admissible u), which end the curve with that reason.
    s0, sdot0: start state.
    epsilon: [s] time step; negative integrates backward in time.
    s_range: (lo, hi), the horizon: the curve ends where s leaves this interval.
    max_steps: step budget.
    denominator: optional d(s) whose sign change between two steps means the curve stepped
        across a singular point (a step can be longer than the band where |d| is tiny).

    Returns
    -------
    PhaseCurve in integration order.
    """
    _check_start(s0, sdot0, epsilon, s_range)
    lo, hi = s_range
    s_list, sd_list, u_list, t_list = [s0], [sdot0], [], [0.0]
    s, sd, t = s0, sdot0, 0.0
    stop, message = Stop.STEP_BUDGET, f"step budget of {max_steps} steps spent"

    d_prev = denominator(s0) if denominator is not None else 0.0
    for _ in range(max_steps):
        if denominator is not None:
            d_now = denominator(s)
            if d_now * d_prev < 0.0:
                stop, message = Stop.SINGULAR, f"angle of attack zero between s = {s_list[-2]:.6g} and {s:.6g}"
                break
            d_prev = d_now
        try:
            u = float(acceleration(s, sd))
        except SingularConfigurationError as exc:
            stop, message = Stop.SINGULAR, str(exc)
            break
        except AccelerationUnavailable as exc:
            stop, message = Stop.INFEASIBLE, str(exc)
            break
        u_list.append(u)
        sd_next = sd + u * epsilon
        s_next = s + sd * epsilon + 0.5 * u * epsilon * epsilon
        tau = 1.0
        if s_next > hi or s_next < lo:
            tau = _fraction_to(hi if s_next > hi else lo, s, sd, u, epsilon)
            end = hi if s_next > hi else lo
            stop, message = Stop.HORIZON, f"ran to the end of its range of the path, s = {end:.4g} m"
        if sd != 0.0 and sd * (sd + u * epsilon * tau) < 0.0:
            tau_zero = -sd / (u * epsilon)
            if tau_zero <= tau:
                tau = tau_zero
                stop, message = Stop.ZERO_SPEED, "the speed reached zero"
        if tau < 1.0 or stop in (Stop.HORIZON, Stop.ZERO_SPEED):
            h = tau * epsilon
            s = s + sd * h + 0.5 * u * h * h
            sd = 0.0 if stop == Stop.ZERO_SPEED else sd + u * h
            t += h
            s_list.append(min(max(s, lo), hi))
            sd_list.append(sd)
            t_list.append(t)
            break
        s, sd, t = s_next, sd_next, t + epsilon
        s_list.append(s)
        sd_list.append(sd)
        t_list.append(t)
    # acceleration at the last sample, where it can be evaluated
    if len(u_list) < len(s_list):
        try:
            u_list.append(float(acceleration(s_list[-1], sd_list[-1])))
        except (SingularConfigurationError, AccelerationUnavailable):
            # the end state has no admissible u: keep the last one used (it brought the curve here)
            u_list.append(u_list[-1] if u_list else 0.0)
    n = len(s_list)
    return PhaseCurve(
        np.asarray(t_list), np.asarray(s_list), np.asarray(sd_list), np.asarray(u_list[:n]), stop, message, epsilon
    )


# --------------------------------------------------------------------------- tabulated stepping

_STOPS = (Stop.STEP_BUDGET, Stop.HORIZON, Stop.ZERO_SPEED, Stop.SINGULAR)


def _run_table(knots, n0, n1, d, dmin, s0, sd0, eps, lo, hi, max_steps, t_out, s_out, sd_out, u_out):
    """The T2.23 loop over a tabulated single-contact acceleration (a kernel of ``_KERNELS``).

    u(s, b) = (n0(s) + n1(s) b) / d(s), each table linear between its knots (exact on
    polylines, where all three are linear in s between vertices; second order elsewhere).
    Fills the output arrays; returns (samples written, stop code).
    """
    s, sd, t = s0, sd0, 0.0
    k = 0
    d_prev = 0.0
    last = len(knots) - 2
    s_out[0], sd_out[0], t_out[0] = s, sd, 0.0
    count, stop = 1, 0
    for _ in range(max_steps):
        while k < last and s > knots[k + 1]:
            k += 1
        while k > 0 and s < knots[k]:
            k -= 1
        w = (s - knots[k]) / (knots[k + 1] - knots[k])
        dd = d[k] + w * (d[k + 1] - d[k])
        if abs(dd) <= dmin[k] + w * (dmin[k + 1] - dmin[k]) or dd * d_prev < 0.0:
            stop = 3  # on, or stepped across, a point where the leg is along the path
            break
        d_prev = dd
        u = (n0[k] + w * (n0[k + 1] - n0[k]) + (n1[k] + w * (n1[k + 1] - n1[k])) * sd * sd) / dd
        u_out[count - 1] = u
        s_next = s + sd * eps + 0.5 * u * eps * eps
        tau = 1.0
        if s_next > hi or s_next < lo:
            target = hi if s_next > hi else lo
            a, b, c = 0.5 * u * eps * eps, sd * eps, s - target
            if abs(a) < 1e-300:
                tau = min(1.0, max(0.0, -c / b)) if b != 0 else 1.0
            else:
                disc = b * b - 4 * a * c
                tau = 1.0
                if disc >= 0:
                    r = disc**0.5
                    r1, r2 = (-b - r) / (2 * a), (-b + r) / (2 * a)
                    best = 2.0
                    if 0.0 <= r1 <= 1.0 + 1e-12:
                        best = r1
                    if 0.0 <= r2 <= 1.0 + 1e-12 and r2 < best:
                        best = r2
                    if best <= 1.0 + 1e-12:
                        tau = min(best, 1.0)
            stop = 1
        if sd != 0.0 and sd * (sd + u * eps * tau) < 0.0:
            tz = -sd / (u * eps)
            if tz <= tau:
                tau = tz
                stop = 2
        if stop != 0:
            h = tau * eps
            s = s + sd * h + 0.5 * u * h * h
            sd = 0.0 if stop == 2 else sd + u * h
            t += h
            s_out[count] = min(max(s, lo), hi)
            sd_out[count] = sd
            t_out[count] = t
            u_out[count] = u
            count += 1
            break
        s, sd, t = s_next, sd + u * eps, t + eps
        s_out[count], sd_out[count], t_out[count] = s, sd, t
        count += 1
    if stop == 0 or stop == 3:
        u_out[count - 1] = u_out[count - 2] if count > 1 else 0.0
    return count, stop


#: Steps after which a process compiles the stepper (:mod:`optimizer.runtime.tiered`): about 7 us a
#: step as Python, so compiling (0.5-0.75 s all told) pays after some 10^5 steps.
COMPILE_AFTER_STEPS = 100_000
_KERNELS = TieredKernels(globals(), ("_run_table",), COMPILE_AFTER_STEPS)


def expect_steps(steps: int) -> bool:
    """Count ``steps`` that the caller will step over its next plans (the App. A recursion
    replans some seven times or more), so that the stepper compiles now where they pass
    :data:`COMPILE_AFTER_STEPS`, not after the first of them have run as Python. Both tiers
    give the same numbers. Returns True where the stepper is compiled."""
    return _KERNELS.select(steps).compiled


def integrate_table(
    knots: np.ndarray, n0: np.ndarray, n1: np.ndarray, d: np.ndarray, d_min: np.ndarray,
    s0: float, sdot0: float, epsilon: float, s_range: tuple[float, float], max_steps: int = 200_000,
) -> PhaseCurve:
    """:func:`integrate` for a one-contact phase whose u = (n0 + n1 b)/d is tabulated on knots.

    Same update, stops and shortened last step as :func:`integrate`; the loop is compiled
    (numba) once the process has stepped ``COMPILE_AFTER_STEPS`` steps: a few microseconds a
    step before, tens of nanoseconds after.

    Parameters
    ----------
    knots: (K,) increasing s; n0, n1, d: (K,) the terms of
        :func:`models.single_contact.acceleration_terms` at the knots; d_min: (K,) the |d| below
        which the point counts as singular (the tolerance times |r||p'|).
    """
    _check_start(s0, sdot0, epsilon, s_range)
    run = _KERNELS.select()["_run_table"]
    n_out = max_steps + 2
    t, s, sd, u = (np.empty(n_out) for _ in range(4))
    count, code = run(
        knots, n0, n1, d, d_min, float(s0), float(sdot0), float(epsilon), float(s_range[0]), float(s_range[1]),
        int(max_steps), t, s, sd, u,
    )
    _KERNELS.record(count)
    stop = _STOPS[code]
    message = {
        Stop.STEP_BUDGET: f"step budget of {max_steps} steps spent",
        Stop.HORIZON: f"ran to the end of its range of the path, s = {s[count - 1]:.4g} m",
        Stop.ZERO_SPEED: "the speed reached zero",
        Stop.SINGULAR: f"angle of attack zero at s = {s[count - 1]:.6g}",
    }[stop]
    return PhaseCurve(t[:count].copy(), s[:count].copy(), sd[:count].copy(), u[:count].copy(), stop, message,
                      epsilon)
