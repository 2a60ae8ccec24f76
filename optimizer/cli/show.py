"""Human-readable descriptions of problems (``mcsynth show``)."""

from __future__ import annotations

import math

from problems import Problem


def _fmt_pair(v) -> str:
    return f"({v[0]:.3f}, {v[1]:.3f})"


def _apex_text(apex) -> str:
    if apex is None:
        return ""
    if apex.where in ("s", "x"):
        where = f"{apex.where} = {apex.value:.3f} m"
    else:
        where = "over the contact" if apex.where == "over_contact" else "at the top of the path"
    return f"; apex {where}, speed {apex.speed:.2f} m/s"


def describe_problem(problem: Problem) -> str:
    """A few readable lines: path, contacts, phases, boundary conditions, what is free."""
    path = problem.path
    lines = [f"{problem.name}: {problem.description}".rstrip(": ")]
    if problem.source is not None:
        lines.append(f"  file      {problem.source}")
    lines.append(f"  body      mass {problem.body.mass:g} kg, gravity {problem.body.gravity:g} m/s^2")
    extra = []
    if path.kind == "polyline":
        extra.append(f"corner rule {path.corner_rule}" if path.corner_rule is not None else "no corners")
    extra.append("x monotone" if path.x_is_monotone else "x not monotone (places by s)")
    lines.append(
        f"  path      {path.kind}, length {path.length:.3f} m, s in [0, {path.s_max:.3f}], " + ", ".join(extra)
    )
    lines.append("  contacts")
    for name, c in problem.contacts.items():
        angle = math.degrees(math.atan2(c.normal[1], c.normal[0]))
        if c.kind == "surface":
            force = f"mu {c.mu:g}, f_min {c.f_min:g} N" + (f", f_max {c.f_max:g} N" if c.f_max else "")
        else:
            force = f"grasp, normal {c.normal_force} N, tangential {c.tangential_force} N"
        reach = f", reach {c.max_reach:g} m" if c.max_reach else ""
        lines.append(f"    {name:<10} at {_fmt_pair(c.position)} m, normal {angle:.1f} deg, {force}{reach}")
    lines.append("  phases")
    for i, ph in enumerate(problem.phases):
        if ph.s_end is not None:
            end = f"ends at s = {ph.s_end:.3f} m"
        elif ph.t_end is not None:
            end = f"ends at t = {ph.t_end:.3f} s"
        elif i == len(problem.phases) - 1:
            end = "runs to the end"
        else:
            end = "switch point free"
        lines.append(f"    {i}: {ph.name:<10} {' + '.join(ph.contacts):<16} {end}{_apex_text(ph.apex)}")
    if problem.motion is not None:
        m = problem.motion
        if m.kind == "oscillation":
            lines.append(
                f"  motion    oscillation about s = {m.center_s:g} m, amplitude {m.amplitude:g} m, "
                f"period {m.period:g} s, {m.cycles:g} cycles"
            )
        else:
            lines.append(f"  motion    table of {len(m.t)} samples over {m.t[-1] - m.t[0]:g} s")
    else:
        def bound(b) -> str:
            parts = []
            if b.s is not None:
                parts.append(f"s = {b.s:.3f} m")
            if b.speed is not None:
                parts.append(f"speed {b.speed:g} m/s")
            return ", ".join(parts) or "free"

        lines.append(f"  start     {bound(problem.start)}")
        lines.append(f"  end       {bound(problem.end)}")
    if problem.limits.tension is not None:
        lo, hi = problem.limits.tension
        lines.append(f"  tension   [{lo:g}, {hi:g}] N")
    if problem.moment is not None:
        mo = problem.moment
        if mo.kind == "constant":
            lines.append(f"  moment    constant {mo.value:g} N m")
        else:
            lines.append(f"  moment    table over {mo.over}, {len(mo.at)} points")
    free = []
    s = problem.search
    if s.switch_points:
        free.append("switch points")
    if s.apex_speed is not None:
        free.append(f"apex speeds in [{s.apex_speed[0]:g}, {s.apex_speed[1]:g}] m/s")
    for name, cs in s.contacts.items():
        if cs.position_box is not None:
            (x0, z0), (x1, z1) = cs.position_box
            free.append(f"{name} in x [{x0:g}, {x1:g}], z [{z0:g}, {z1:g}] m")
        elif cs.along is not None:
            free.append(f"{name} along {_fmt_pair(cs.along[0])}-{_fmt_pair(cs.along[1])}")
    lines.append("  free      " + ("; ".join(free) if free else "nothing (fixed geometry)"))
    obj = problem.objective
    text = obj.kind
    if obj.kind == "weighted":
        text += " " + ", ".join(f"{k} x {v:g}" for k, v in obj.weights.items())
    if obj.tension_rate_weight:
        text += f", tension rate weight {obj.tension_rate_weight:g}"
    lines.append(f"  objective {text}")
    so = problem.solver
    lines.append(
        f"  solver    {so.transcription}, {so.nodes_per_phase} nodes/phase, tol {so.tolerance:g}, "
        f"max {so.max_iterations} iterations, {so.max_wall_time:g} s"
    )
    return "\n".join(lines)
