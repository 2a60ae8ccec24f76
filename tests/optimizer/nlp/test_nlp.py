"""The multi-phase collocation NLP (docs/physics.md §9): known answers, convergence,
independent cross-checks, every shipped problem, failures and bad options."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from models.errors import SolverError
from optimizer.nlp.problem import NlpOptions, build_nlp, solve_nlp, solve_problem
from optimizer.nlp.trajectory import cold_trajectory, trajectory_from_solution
from optimizer.solution import Status
from problems import list_problems, load_problem, problem_from_dict

G = 9.81
MASS = 70.0


def lip_problem(v0: float, height: float = 1.0, slope: float = 0.0, nodes: int = 40,
                transcription: str = "trapezoidal", x_range=(-0.3, 0.3)) -> dict:
    """One foot at the origin under a straight CoM line z = height + slope x (docs/physics.md §4)."""
    x0, x1 = x_range
    return {
        "name": "lip",
        "body": {"mass": MASS},
        "path": {"kind": "polyline", "points": [[x0, height + slope * x0], [x1, height + slope * x1]],
                 "corner_rule": "keep_xdot"},
        "contacts": {"foot": {"position": [0.0, 0.0], "normal": [0.0, 1.0], "mu": 0.8}},
        "phases": [{"name": "step", "contacts": ["foot"]}],
        "start": {"s": 0.0, "speed": v0},
        "solver": {"nodes_per_phase": nodes, "transcription": transcription},
    }


def lip_duration(v0: float, height: float, x0: float, x1: float) -> float:
    """Closed-form time of a point mass over a foot under a horizontal line (T2.14, m_y = 0).

    x(t) = A cosh(w t) + B sinh(w t), w = sqrt(g / D); with the orbital energy
    E = xd^2 - w^2 x^2 > 0 the CoM passes the foot: x = (sqrt(E)/w) sinh(w (t - t_apex)).
    """
    w = math.sqrt(G / height)
    energy = v0**2 - (w * x0) ** 2
    a = math.sqrt(energy) / w
    return (math.asinh(x1 / a) - math.asinh(x0 / a)) / w


def reference_generator():
    """benchmarks/make_stairs_reference.py as a module (it holds the fit's true values)."""
    import importlib.util

    from builders import REPO

    script = REPO / "benchmarks" / "make_stairs_reference.py"
    spec = importlib.util.spec_from_file_location("make_stairs_reference", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def leap():
    return load_problem("leap")


@pytest.fixture(scope="module")
def leap_solution(leap):
    return solve_problem(leap)


# ---------------------------------------------------------------------------
# Known answers
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("transcription, order", [("trapezoidal", 2.0), ("hermite_simpson", 4.0)])
def test_inverted_pendulum_duration_converges_to_the_closed_form_at_the_transcription_order(transcription, order):
    # 1 m above the foot, from x = -0.3 at 1 m/s: E = 1 - 9.81 * 0.09 > 0, the CoM passes over
    exact = lip_duration(1.0, 1.0, -0.3, 0.3)
    errors = []
    for nodes in (20, 40, 80):
        sol = solve_problem(problem_from_dict(lip_problem(1.0, nodes=nodes, transcription=transcription)))
        assert sol.status is Status.OPTIMAL
        errors.append(abs(sol.metrics.duration_s - exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    # halving h divides the error by 2^order (within 15 %)
    assert np.all(np.abs(np.log2(ratios) - order) < 0.25), (errors, ratios)
    assert errors[-1] < (2e-4 if order == 2 else 1e-7)


def test_inverted_pendulum_keeps_its_orbital_energy_on_a_sloped_line():
    # z = 1.0 + 0.1 x: D = 1.0, beta = g / D; with s-dot^2 (1 + a^2) = |v|^2 and x = x0 + s / sqrt(1 + a^2),
    # xd^2 - beta x^2 is constant along the motion (docs/physics.md §4)
    slope, height = 0.1, 1.0
    sol = solve_problem(problem_from_dict(lip_problem(1.1, height=height, slope=slope, nodes=80)))
    assert sol.status is Status.OPTIMAL
    smp = sol.samples
    energy = smp.xd**2 - (G / height) * smp.x**2
    assert np.ptp(energy) < 2e-3 * abs(energy.mean())
    assert energy.mean() == pytest.approx(1.1**2 / (1 + slope**2) - (G / height) * 0.3**2, rel=1e-3)


def test_prescribed_tensions_match_the_fixed_geometry_qp():
    # the two-hand swing: the motion is given, only tensions are free, and both layers
    # minimise int sum |f|^2 dt + w (M g)^2 int (df_t/dt)^2 dt, a convex QP (docs/physics.md §8, §9)
    fixed_geometry = pytest.importorskip("optimizer.fixed_geometry.programs")
    problem = load_problem("brachiation_two_hand")
    qp = fixed_geometry.solve_fixed_geometry(problem, objective="effort", backend="clarabel")
    nlp = solve_problem(problem, NlpOptions.from_problem(problem, nodes_per_phase=200))
    assert nlp.status is Status.OPTIMAL and qp.is_feasible_status
    assert nlp.objective.value == pytest.approx(qp.objective.value, rel=2e-4)
    qp_tension = np.interp(nlp.samples.t, qp.samples.t, qp.samples.tension)
    assert np.max(np.abs(qp_tension - nlp.samples.tension)) < 1.0  # [N]


def test_walking_transition_matches_the_recursion_baseline():
    # arc_line: two one-contact steps with given apexes, so the motion is determined; the
    # recursion baseline (first order in its epsilon = 1e-3 s) finds the same transition
    recursion = pytest.importorskip("optimizer.recursion.plan")
    problem = load_problem("arc_line")
    base = recursion.plan(problem).solution
    sol = solve_problem(problem)
    assert sol.status is Status.OPTIMAL and base.is_feasible_status
    (ours,), (theirs,) = sol.transitions, base.transitions
    assert ours.s == pytest.approx(theirs.s, abs=2e-3)
    assert ours.speed == pytest.approx(theirs.speed, abs=5e-3)
    assert sol.metrics.duration_s == pytest.approx(base.metrics.duration_s, rel=5e-3)


# ---------------------------------------------------------------------------
# Grid refinement
# ---------------------------------------------------------------------------


@pytest.mark.slow
def test_walking_effort_converges_at_second_order_as_nodes_double():
    # arc_line's motion is fixed by its apexes, so the effort integral converges like the
    # trapezoidal rule: each doubling divides the change by about 4
    problem = load_problem("arc_line")
    values = [solve_problem(problem, NlpOptions.from_problem(problem, nodes_per_phase=n)).objective.value
              for n in (20, 40, 80, 160)]
    steps = np.abs(np.diff(values))
    orders = np.log2(steps[:-1] / steps[1:])
    assert np.all((orders > 1.6) & (orders < 2.4)), (values, orders)
    assert steps[-1] < 1e-4 * values[-1]


@pytest.mark.slow
def test_leap_objective_converges_as_nodes_double(leap):
    # active force-set rows (rung 2 unloads before the switch) make it first order
    values = [solve_problem(leap, NlpOptions.from_problem(leap, nodes_per_phase=n)).objective.value
              for n in (50, 100, 200)]
    steps = np.abs(np.diff(values))
    assert steps[1] < 0.7 * steps[0], values
    assert steps[1] < 2e-3 * values[-1]


@pytest.mark.slow
def test_two_transcriptions_agree_on_the_leap(leap, leap_solution):
    hs = solve_problem(leap, NlpOptions.from_problem(leap, transcription="hermite_simpson", nodes_per_phase=50))
    assert hs.status is Status.OPTIMAL
    assert hs.check(dense=True).passed
    assert hs.objective.value == pytest.approx(leap_solution.objective.value, rel=3e-3)


# ---------------------------------------------------------------------------
# Every shipped problem
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", [row[0] for row in list_problems()])
@pytest.mark.slow
def test_every_shipped_problem_solves_and_passes_its_check_with_the_dense_recheck(name):
    problem = load_problem(name)
    sol = solve_problem(problem)
    assert sol.status is Status.OPTIMAL, sol.message
    report = sol.check(dense=True)
    assert report.passed, report.summary()
    assert sol.dense is not None and len(sol.dense) > len(sol.samples)
    assert sol.metrics.dense_max_cone_violation_N <= 1e-6 * MASS * G
    assert sol.solve.iterations > 0 or problem.motion is not None
    assert sol.solve.build_time_s > 0 and sol.solve.wall_time_s > 0


def test_the_leap_answer_uses_its_freedoms(leap, leap_solution):
    sol = leap_solution
    names = [t.from_phase for t in sol.transitions]
    assert names == ["takeoff", "flight"]
    board = sol.contacts["board"]["position"]
    (x0, z0), (x1, z1) = leap.search.contacts["board"].position_box
    assert x0 - 1e-9 <= board[0] <= x1 + 1e-9 and z0 - 1e-9 <= board[1] <= z1 + 1e-9
    # effort: the tension minimises sum |f|^2 at every instant, so the answer is not at a limit
    tension = sol.samples.tension[np.isfinite(sol.samples.tension)]
    lo, hi = leap.limits.tension
    assert lo + 1.0 < tension.min() and tension.max() < hi - 1.0
    # the objective reported is the integral of sum |f|^2 over the samples' time
    f2 = sum(np.sum(f**2, axis=1) for f in sol.samples.forces.values())
    dt = np.diff(sol.samples.t)
    assert sol.objective.value == pytest.approx(np.sum(0.5 * (f2[1:] + f2[:-1]) * dt), rel=1e-8)


def test_a_minimum_flight_duration_is_honoured(leap):
    sol = solve_problem(leap, NlpOptions.from_problem(leap, nodes_per_phase=40, min_phase_duration={"flight": 0.15}))
    assert sol.status is Status.OPTIMAL
    flight = next(p for p in sol.phases if p.name == "flight")
    assert flight.t1 - flight.t0 >= 0.15 - 1e-8
    assert sol.check(dense=True).passed
    with pytest.raises(SolverError, match="min_phase_duration names phase 'fligth'"):
        build_nlp(leap, NlpOptions.from_problem(leap, min_phase_duration={"fligth": 0.1}))


@pytest.mark.slow
def test_polyline_corners_follow_the_corner_rule():
    problem = load_problem("stairs")
    sol = solve_problem(problem, NlpOptions.from_problem(problem, nodes_per_phase=30))
    assert sol.status is Status.OPTIMAL
    assert len(sol.corner_impulses) == len(problem.path.corners())
    for imp, corner in zip(sol.corner_impulses, problem.path.corners(), strict=True):
        # keep_xdot: xd is the same on both sides, so |v| scales with |t| / |t_x|
        ratio = corner.t_in[0] / corner.t_out[0]
        assert imp.speed_after / imp.speed_before == pytest.approx(ratio * 1.0, rel=1e-9)
        assert imp.s == pytest.approx(corner.s)


@pytest.mark.slow
def test_the_fit_recovers_known_footholds_and_apex_speeds(tmp_path):
    # the reference is made from known footholds and speeds (benchmarks/make_stairs_reference.py);
    # starting from the file's (perturbed) ones, the fit moves them back (thesis section 3.2.2)
    generator = reference_generator()
    offsets_x, offsets_v = generator.OFFSETS_X, generator.OFFSETS_SPEED
    base = load_problem("stairs")
    shipped = base.source.parent / "stairs_reference.csv"
    fit = base.with_overrides({"objective.kind": "fit", "objective.reference": str(shipped)})
    sol = solve_problem(fit, NlpOptions.from_problem(fit, nodes_per_phase=40))
    assert sol.status is Status.OPTIMAL, sol.message
    assert sol.metrics.fit_rms_speed_error_m_s < 5e-3
    for k, (dx, dv) in enumerate(zip(offsets_x, offsets_v, strict=True)):
        phase = base.phases[k]
        name = phase.contacts[0]
        assert sol.contacts[name]["position"][0] == pytest.approx(base.contacts[name].position[0] + dx, abs=1e-3)
        assert sol.metrics.apex[phase.name]["speed"] == pytest.approx(phase.apex.speed + dv, abs=5e-3)


@pytest.mark.slow
def test_the_shipped_reference_is_what_its_generator_makes():
    module = reference_generator()
    shipped = load_problem("stairs").source.parent / "stairs_reference.csv"
    rows = np.loadtxt(shipped, delimiter=",", skiprows=1)
    fresh = module.reference_rows()
    assert rows.shape == fresh.shape
    assert np.max(np.abs(rows - fresh)) < 1e-6


# ---------------------------------------------------------------------------
# Inspection, warm starts, graphs
# ---------------------------------------------------------------------------


def test_built_nlp_names_its_blocks_and_their_sizes_add_up(leap):
    built = build_nlp(leap, NlpOptions.from_problem(leap, nodes_per_phase=20))
    assert sum(b.size for b in built.variables) == built.n_variables
    assert sum(b.size for b in built.constraints) == built.n_constraints
    text = built.describe()
    assert "contact.board.position" in text and "takeoff" in text and f"variables: {built.n_variables}" in text
    tension = built.variable(next(b.name for b in built.variables if b.kind == "tension"))
    assert tension.unit == "N" and tension.scale == pytest.approx(MASS * G)
    cone = next(b for b in built.constraints if b.kind == "cone" and b.contact == "board")
    assert built.constraint(cone.name).row in ("unilateral", "friction+", "friction-", "f_max")
    with pytest.raises(SolverError, match="no NLP variable 'nope'"):
        built.variable("nope")
    # every one-contact node carries the angle-of-attack guard (docs/physics.md §4)
    guards = [b for b in built.constraints if b.kind == "attack"]
    one_contact_nodes = sum(st.nodes for st in built.layout.stages if len(st.contacts) == 1)
    assert sum(b.size for b in guards) == one_contact_nodes
    assert all(np.all(b.lower == built.options.attack_margin) for b in guards)


@pytest.mark.parametrize("name", ["leap", "stairs", "swing", "brachiation"])
@pytest.mark.slow
def test_nothing_but_finite_numbers_reach_ipopt(name):
    problem = load_problem(name)
    built = build_nlp(problem, NlpOptions.from_problem(problem, nodes_per_phase=20))
    x0 = built.initial_point(built.guide)
    assert np.all(np.isfinite(x0)) and np.all(x0 >= built.lbx) and np.all(x0 <= built.ubx)
    assert np.all(np.isfinite(np.asarray(built._g_fn(x0)))) and math.isfinite(float(built._objective_fn(x0)))
    # even far from the guess, inside the bounds: one-contact u is implicit, nothing is divided by a variable
    rng = np.random.default_rng(3)
    lo = np.where(np.isfinite(built.lbx), built.lbx, x0 - 10.0)
    hi = np.where(np.isfinite(built.ubx), built.ubx, x0 + 10.0)
    for _ in range(5):
        x = lo + (hi - lo) * rng.random(built.n_variables)
        assert np.all(np.isfinite(np.asarray(built._g_fn(x))))


def test_the_derivatives_made_beside_each_other_are_those_nlpsol_makes(leap):
    """build._derivatives against nlpsol's own functions at a random point with random
    multipliers: the gradient and the constraints' Jacobian the same instructions and bits
    (the same factory calls), the Hessian assembled node by node (build._separable_hessian)
    the same sparsity and the same values to rounding."""
    built = build_nlp(leap, NlpOptions.from_problem(leap))
    nlp = built.ipopt._nlp
    own = ca.nlpsol("own", "ipopt", nlp, {"ipopt": {"print_level": 0, "sb": "yes"}, "print_time": False})
    rng = np.random.default_rng(5)
    x = np.asarray(built.initial_point(built.guide)) * (1.0 + 0.01 * rng.normal(size=built.n_variables))
    lam = rng.normal(size=built.n_constraints)
    for name, args in (("nlp_jac_g", (x, 0.7)), ("nlp_grad_f", (x, 0.7))):
        mine, theirs = built.ipopt.solver.get_function(name), own.get_function(name)
        assert mine.n_instructions() == theirs.n_instructions()
        for a, b in zip(mine(*args), theirs(*args), strict=True):
            assert a.sparsity() == b.sparsity()
            values = np.asarray(ca.DM(a).nonzeros())
            assert np.all(np.isfinite(values)) and np.array_equal(values, np.asarray(ca.DM(b).nonzeros()))
    assert _same_hessian(built, own, x, lam)  # the same pattern for IPOPT on the leap


def _same_hessian(built, own, x, lam):
    """The NLP's Hessian of the Lagrangian against nlpsol's own at one point: every entry of
    nlpsol's pattern in it (a few more may be, holding zeros), the same values to rounding."""
    mine = built.ipopt.solver.get_function("nlp_hess_l")(x, 0.7, 1.3, lam)
    theirs = own.get_function("nlp_hess_l")(x, 0.7, 1.3, lam)
    assert set(zip(*theirs.sparsity().get_triplet(), strict=True)) <= set(zip(*mine.sparsity().get_triplet(),
                                                                               strict=True))
    a, b = mine.full(), theirs.full()
    assert np.all(np.isfinite(a)) and np.max(np.abs(b)) > 1.0
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12 * np.max(np.abs(b)))
    return mine.sparsity() == theirs.sparsity()


@pytest.mark.parametrize("name, transcription", [("stairs", "trapezoidal"), ("swing", "trapezoidal"),
                                                 ("brachiation", "trapezoidal"), ("leap", "hermite_simpson")])
def test_the_hessian_node_by_node_is_the_whole_graphs(name, transcription):
    """The node-by-node Hessian on a fit objective (stairs), a prescribed motion (swing: only
    the tensions move) and grasps (brachiation) against CasADi's factory on the whole graph;
    Hermite-Simpson (midpoints not affine in the variables) keeps the factory's."""
    problem = load_problem(name)
    built = build_nlp(problem, NlpOptions.from_problem(problem, nodes_per_phase=12, transcription=transcription))
    own = ca.nlpsol("own", "ipopt", built.ipopt._nlp, {"ipopt": {"print_level": 0, "sb": "yes"}, "print_time": False})
    hessian = built.ipopt.solver.get_function("nlp_hess_l")
    assert hessian.class_name() == ("SXFunction" if transcription == "hermite_simpson" else "MXFunction")
    rng = np.random.default_rng(7)
    x = np.asarray(built.initial_point(built.guide)) * (1.0 + 0.01 * rng.normal(size=built.n_variables))
    _same_hessian(built, own, x, rng.normal(size=built.n_constraints))


def test_where_the_node_by_node_premises_fail_the_factory_makes_the_hessian(monkeypatch):
    """A graph the node-by-node Hessian refuses (build._separable_hessian raises ValueError
    where the Lagrangian is not linear in the node outputs, or a node input not affine in the
    variables) gets CasADi's factory on the whole graph: the same pattern and values."""
    from optimizer.nlp import build as nlp_build

    def refuse(*_args):
        raise ValueError("a node input is not affine in the variables")

    monkeypatch.setattr(nlp_build, "_separable_hessian", refuse)
    problem = load_problem("stairs")
    built = build_nlp(problem, NlpOptions.from_problem(problem, nodes_per_phase=12))
    hessian = built.ipopt.solver.get_function("nlp_hess_l")
    assert hessian.class_name() == "SXFunction"
    own = ca.nlpsol("own", "ipopt", built.ipopt._nlp, {"ipopt": {"print_level": 0, "sb": "yes"}, "print_time": False})
    rng = np.random.default_rng(11)
    x = np.asarray(built.initial_point(built.guide)) * (1.0 + 0.01 * rng.normal(size=built.n_variables))
    assert _same_hessian(built, own, x, rng.normal(size=built.n_constraints))


def test_ipopts_own_objective_constraints_and_multipliers_are_the_nlps(leap):
    """Without CasADi's nlp_grad (NO_LAGRANGIAN_GRADIENT), f, g and the bound multipliers
    are IPOPT's: f and g those of the NLP's functions at the answer, and the multipliers
    stationary: grad f + J' lam_g + lam_x = 0 within IPOPT's tolerance (they start the
    refinement rounds)."""
    built = build_nlp(leap, NlpOptions.from_problem(leap, nodes_per_phase=30))
    run = built.ipopt
    assert not run.solver.has_function("nlp_grad") and not run.warm_solver().has_function("nlp_grad")
    result = run.run(built.initial_point(built.guide), built.ubg.copy())
    assert result["status"] == "Solve_Succeeded"
    x, p = result["x"], 1.0 / run.scale
    assert result["f"] == pytest.approx(float(built._objective_fn(x)) * p, rel=1e-12)
    np.testing.assert_allclose(result["g"], np.asarray(built._g_fn(x)).reshape(-1), rtol=0, atol=1e-12)
    grad = np.asarray(run.solver.get_function("nlp_grad_f")(x, p)[1]).reshape(-1)
    jac = run.solver.get_function("nlp_jac_g")(x, p)[1].sparse()
    stationarity = grad + jac.T @ result["lam_g"] + result["lam_x"]
    assert np.abs(stationarity).max() < 1e-6  # of terms up to 1e6 (grad f, lam_x) on the scaled NLP
    assert np.abs(result["lam_x"]).max() > 1.0  # bounds bind: the multipliers are there


def test_warm_start_from_its_own_answer_converges_at_once(leap):
    built = build_nlp(leap, NlpOptions.from_problem(leap, nodes_per_phase=50))
    first = solve_nlp(built)
    again = solve_nlp(built, first)
    assert first.status is Status.OPTIMAL and again.status is Status.OPTIMAL
    assert again.objective.value == pytest.approx(first.objective.value, rel=1e-7)
    assert again.solve.iterations < 0.5 * first.solve.iterations


@pytest.mark.slow
def test_warm_start_from_the_recursion_baseline(leap):
    recursion = pytest.importorskip("optimizer.recursion.plan")
    base = recursion.plan(leap).solution
    sol = solve_problem(leap, NlpOptions.from_problem(leap, nodes_per_phase=40, multistart=True), base)
    assert sol.status is Status.OPTIMAL
    starts = {s.start.split(" ")[0]: s for s in sol.solve.starts}
    assert set(starts) == {"recursion", "cold"}
    assert sol.objective.value == pytest.approx(min(s.objective for s in starts.values()), rel=1e-12)
    traj = trajectory_from_solution(leap, base)
    assert np.all(np.diff(traj.t) >= 0) and traj.source == "recursion"


def test_sx_and_mx_graphs_solve_the_same_nlp(leap):
    opts = NlpOptions.from_problem(leap, nodes_per_phase=20, dense_rounds=0)
    sx = solve_nlp(build_nlp(leap, opts))
    mx = solve_nlp(build_nlp(leap, opts.replace(graph="mx")))
    assert sx.objective.value == pytest.approx(mx.objective.value, rel=1e-7)
    assert sx.solve.iterations == mx.solve.iterations


# ---------------------------------------------------------------------------
# Failures and bad options
# ---------------------------------------------------------------------------


@pytest.mark.slow
def test_too_little_friction_is_infeasible_and_names_the_contact(leap):
    sol = solve_problem(leap.with_overrides({"contacts.board.mu": 0.1}),
                        NlpOptions.from_problem(leap, nodes_per_phase=40))
    assert sol.status is Status.INFEASIBLE
    assert "of board" in sol.message and "friction" in sol.message
    assert "node" in sol.message and "phase " in sol.message
    assert not sol.check().passed or sol.check().not_counted  # cones are not counted on an infeasible answer
    # the failure record: the row the message names first, at a sample whose force misses it by that much
    failure = sol.failure
    assert failure is not None and failure.contact == "board" and failure.constraint.startswith("friction")
    assert f"{failure.constraint} of board short by {failure.value:.4g} N" in sol.message
    assert [ph.name for ph in leap.phases][int(sol.samples.phase[failure.sample])] == failure.phase


@pytest.mark.parametrize("transcription", ["trapezoidal", pytest.param("hermite_simpson", marks=pytest.mark.slow)])
def test_the_failure_record_points_at_the_sample_of_the_broken_row(leap, transcription):
    """worst_failure maps a violated row's node (or Hermite-Simpson midpoint) to its sample."""
    from optimizer.nlp.evaluate import _evaluate
    from optimizer.nlp.result import build_samples, worst_failure

    built = build_nlp(leap, NlpOptions.from_problem(leap, nodes_per_phase=12, transcription=transcription))
    x = built.initial_point(built.guide)
    ev = _evaluate(built, x)
    samples = build_samples(leap, list(zip(built.layout.stages, ev.nodes, strict=True)), "samples")
    sizes = [len(p.t) for p in ev.nodes]
    hs = transcription == "hermite_simpson"
    g = np.clip(np.asarray(built._g_fn(x), dtype=float).reshape(-1), built.lbg, built.ubg)
    assert worst_failure(built.constraints, g, built.layout.stages, sizes, hs) is None
    cones = [b for b in built.constraints if b.kind == "cone"]
    for block in (cones[-1], next(b for b in cones if b.name.endswith("@mid")) if hs else cones[len(cones) // 2]):
        i = block.size // 2
        broken = g.copy()
        broken[block.offset + i] = block.upper[i] + 2.0
        # a larger miss of another kind does not hide the force set that breaks
        dyn = next(b for b in built.constraints if b.kind == "dynamics")
        broken[dyn.offset] = dyn.upper[0] + 50.0
        failure = worst_failure(built.constraints, broken, built.layout.stages, sizes, hs)
        assert (failure.constraint, failure.contact, failure.phase) == (block.row, block.contact, block.phase)
        assert failure.value == pytest.approx(2.0 * block.scale)
        k = [st.name for st in built.layout.stages].index(block.stage)
        t_node = ev.nodes[k].t[int(round(2 * block.points[i])) if hs else int(block.points[i])]
        assert samples.t[failure.sample] == t_node
        assert int(samples.phase[failure.sample]) == built.layout.stages[k].phase


@pytest.mark.slow
def test_a_warm_start_that_switches_elsewhere_starts_a_fixed_switch_problem(leap):
    """The recursion plan switches at 0.34 and 0.42 m; a leap with its switches fixed at 0.05
    and 0.15 m takes the plan's motion with its phases moved to them."""
    from optimizer.recursion.plan import plan

    warm = plan(leap).solution
    fixed = leap.with_overrides({"search.switch_points": False, "phases[0].s_end": 0.05, "phases[1].s_end": 0.15})
    options = NlpOptions.from_problem(fixed, nodes_per_phase=40)
    from_plan = solve_problem(fixed, options, warm_start=warm)
    own = solve_problem(fixed, options)
    assert from_plan.status is Status.OPTIMAL and own.status is Status.OPTIMAL, from_plan.message
    assert [round(t.s, 9) for t in from_plan.transitions] == [0.05, 0.15]
    assert from_plan.objective.value == pytest.approx(own.objective.value, rel=2e-3)
    assert from_plan.check(dense=True).passed


@pytest.mark.slow
def test_a_flight_that_cannot_fit_between_fixed_switches_is_answered_infeasible(leap):
    """The flight must last 0.15 s (leap.toml) but gets 4 mm of path at the top of the ladder:
    IPOPT must find that out within its budget, not spend the wall-time limit on it (as the
    probing mu oracle with MUMPS's scaling off did when they were the only settings)."""
    fixed = leap.with_overrides({"search.switch_points": False, "phases[0].s_end": 0.42, "phases[1].s_end": 0.424})
    sol = solve_problem(fixed, NlpOptions.from_problem(fixed, nodes_per_phase=100, max_wall_time=30.0))
    assert sol.status is Status.INFEASIBLE, sol.message
    # the fast first attempt stalls here (its CPU-time cap ends it); IPOPT's defaults then answer
    settings = [a["settings"] for a in sol.solve.attempts]
    assert settings == ["fast", "default"]
    assert sol.solve.attempts[0]["return_status"] == "Maximum_CpuTime_Exceeded"
    assert sol.solve.iterations == sum(a["iterations"] for a in sol.solve.attempts)


@pytest.mark.slow
def test_a_solved_fast_attempt_is_the_only_one_and_the_defaults_remain_selectable(leap):
    options = NlpOptions.from_problem(leap, nodes_per_phase=40)
    fast = solve_problem(leap, options)
    assert fast.status is Status.OPTIMAL
    assert [a["settings"] for a in fast.solve.attempts] == ["fast"]
    plain = solve_problem(leap, options.replace(fast_first=False))
    assert plain.status is Status.OPTIMAL and plain.solve.attempts is None
    assert plain.objective.value == pytest.approx(fast.objective.value, rel=1e-6)
    chosen = solve_problem(leap, options.replace(ipopt={"mu_oracle": "quality-function"}))
    assert chosen.solve.attempts is None  # the user's own barrier settings are kept as given


def test_one_iteration_is_not_converged_and_never_optimal(leap):
    sol = solve_problem(leap, NlpOptions.from_problem(leap, max_iterations=1, nodes_per_phase=20))
    assert sol.status is Status.MAX_ITERATIONS
    assert sol.solve.iterations == 1 and not sol.solve.converged
    assert "Maximum_Iterations_Exceeded" in sol.message


@pytest.mark.parametrize(
    "override, message",
    [
        ({"tolerance": -1.0}, r"solver option tolerance must be a finite number > 0, got -1.0"),
        ({"tolerance": float("nan")}, r"solver option tolerance must be a finite number > 0"),
        ({"nodes_per_phase": 1}, r"solver option nodes_per_phase must be an integer >= 2, got 1"),
        ({"nodes_per_phase": 10.5}, r"nodes_per_phase must be an integer >= 2, got 10.5"),
        ({"max_iterations": 0}, r"max_iterations must be an integer >= 1, got 0"),
        ({"max_wall_time": 0.0}, r"max_wall_time must be a finite number > 0, got 0.0"),
        ({"transcription": "euler"}, r"transcription must be one of trapezoidal, hermite_simpson, got 'euler'"),
        ({"graph": "gpu"}, r"graph must be one of sx, mx, got 'gpu'"),
        ({"attack_margin": 1.0}, r"attack_margin must lie strictly between 0 and 1"),
        ({"tol": 1e-3}, r"unknown solver option tol \(known: "),
    ],
)
def test_bad_solver_options_give_one_clear_error(leap, override, message):
    with pytest.raises(SolverError, match=message):
        NlpOptions.from_problem(leap, **override)


def test_an_unknown_ipopt_option_is_refused_at_build(leap):
    with pytest.raises(SolverError, match="No such IPOPT option: not_an_option"):
        build_nlp(leap, NlpOptions.from_problem(leap, nodes_per_phase=5, ipopt={"not_an_option": 1}))


def test_a_warm_start_of_another_problem_is_refused(leap):
    arc = solve_problem(load_problem("arc_line"))
    with pytest.raises(SolverError, match=r"warm start's phases \['arc_step', 'line_step'\] are not the problem's"):
        solve_nlp(build_nlp(leap, NlpOptions.from_problem(leap, nodes_per_phase=5)), arc)


def test_a_polyline_corner_rule_that_reverses_the_motion_is_refused():
    d = lip_problem(1.0)
    # keep_xdot across a corner into a segment that runs back in x would reverse s-dot
    d["path"]["points"] = [[-0.3, 1.0], [0.0, 1.0], [-0.2, 1.3]]
    with pytest.raises(SolverError, match=r"path.corner_rule keep_xdot at vertex 1 .* would reverse the motion"):
        build_nlp(problem_from_dict(d))


def test_cold_guess_places_the_flight_where_the_board_can_carry_it(leap):
    traj = cold_trajectory(leap)
    flight = traj.s[traj.phase == 1]
    p, dp, _ = leap.path.evaluate(flight)
    from models.single_contact import attack_denominator

    d = attack_denominator(p, dp, leap.contacts["board"])
    assert np.all(np.sign(d) == np.sign(d[0])) and np.min(np.abs(d)) > 0.05
    assert np.all(np.isfinite(traj.t)) and np.all(np.diff(traj.t) > 0)


def test_casadi_expressions_of_the_pieces_match_the_path():
    # stages move on analytic pieces (lines, arcs, cubics): their CasADi form is the path itself
    from optimizer.nlp.layout import path_pieces

    for name in ("leap", "arc_line", "stairs", "brachiation"):
        path = load_problem(name).path
        for piece in path_pieces(path):
            s = np.linspace(piece.start, piece.end, 7)[1:-1]
            p, dp, ddp = path.evaluate(s)
            sym = ca.SX.sym("s")
            fn = ca.Function("f", [sym], list(piece.symbolic(path, sym)))
            for i, si in enumerate(s):
                got = [np.asarray(v).reshape(-1) for v in fn(si)]
                assert np.allclose(got[0], p[i], atol=1e-12) and np.allclose(got[1], dp[i], atol=1e-12)
                assert np.allclose(got[2], ddp[i], atol=1e-9)


# --------------------------------------------------------------------------- a switch on a corner


def zigzag_problem() -> dict:
    """Three footholds under the midpoints of a V-shaped polyline, equal apex speeds: each path
    segment mirrors its neighbour about the vertex between them, so the phase curves of two
    neighbouring feet cross exactly on that corner (keep_xdot)."""
    feet = {f"f{i + 1}": {"position": [0.6 * i, 0.0], "normal": [0.0, 1.0], "mu": 0.7} for i in range(3)}
    return {
        "name": "zigzag", "body": {"mass": MASS},
        "path": {"kind": "polyline", "points": [[-0.3, 1.0], [0.3, 0.95], [0.9, 1.0], [1.5, 0.95]],
                 "corner_rule": "keep_xdot"},
        "contacts": feet,
        "phases": [{"name": f"st{i + 1}", "contacts": [f"f{i + 1}"], "apex": {"over_contact": True, "speed": 0.5}}
                   for i in range(3)],
        "search": {"switch_points": True},
        "objective": {"kind": "effort"},
        "solver": {"nodes_per_phase": 60},
    }


def test_a_switch_on_a_corner_is_well_posed(capfd):
    """Two fixed phase curves crossing on a polyline corner: the layout keeps each switch free
    beside its corner (a sliver stage), so the NLP is not overconstrained, solves from the
    baseline at the first build, agrees with the recursion, and nothing of CasADi's or IPOPT's
    reaches the process's stdout or stderr."""
    from optimizer.nlp.build import _build_on
    from optimizer.nlp.problem import _flipped_guide
    from optimizer.recursion.plan import plan

    problem = problem_from_dict(zigzag_problem())
    corners = [c.s for c in problem.path.corners()]
    baseline = plan(problem, epsilon=1e-4).solution
    assert [tr.s for tr in baseline.transitions] == pytest.approx(corners, abs=1e-6)
    options = NlpOptions.from_problem(problem)
    built = build_nlp(problem, options, guide=baseline)
    free = int(np.sum(built.lbx < built.ubx))
    equalities = int(np.sum(built.lbg == built.ubg))
    assert equalities <= free
    assert [st.phase for st in built.layout.stages if st.sliver] == [1, 2]  # the later phases start before
    sol = solve_nlp(built, baseline)
    assert sol.status == Status.OPTIMAL, sol.message
    assert sol.check(dense=True).passed
    for tr, tb, c in zip(sol.transitions, baseline.transitions, corners, strict=True):
        assert tr.s == pytest.approx(c, abs=1e-5)
        assert tr.speed == pytest.approx(tb.speed, rel=2e-3)
    # the other side of each corner is as good a place for the switch
    other_built = _build_on(problem, options, _flipped_guide(problem, built))
    assert [st.phase for st in other_built.layout.stages if st.sliver] == [0, 1]  # the earlier ones end after
    other = solve_nlp(other_built, None)
    assert other.status == Status.OPTIMAL, other.message
    assert other.objective.value == pytest.approx(sol.objective.value, rel=1e-6)
    out, err = capfd.readouterr()
    assert "CasADi" not in out + err and "Ipopt" not in out + err and "overconstrained" not in out + err


@pytest.mark.slow
def test_exploring_the_corners_of_a_zigzag_walk_stops_early(monkeypatch):
    """On a zigzag walk of five footholds every switch lies on a corner, and each corner's
    other side gains a few parts in a million: the exploration keeps the first such move
    but stops there (EXPLORE_GAIN), where it used to try every corner again and again
    (ten builds); the answer is the same to 1e-5."""
    import optimizer.nlp.build as build
    import optimizer.nlp.problem as nlp

    raw = zigzag_problem()
    n = 5
    raw["contacts"] = {f"f{i + 1}": {"position": [0.6 * i, 0.0], "normal": [0.0, 1.0], "mu": 0.7} for i in range(n)}
    raw["path"]["points"] = [[-0.3 + 0.6 * i, 1.0 if i % 2 == 0 else 0.95] for i in range(n + 1)]
    raw["phases"] = [{"name": f"st{i + 1}", "contacts": [f"f{i + 1}"], "apex": {"over_contact": True, "speed": 0.5}}
                     for i in range(n)]
    problem = problem_from_dict(raw)
    builds = []
    real = build._build_on

    def counted(*a, **k):
        builds.append(1)
        return real(*a, **k)

    monkeypatch.setattr(build, "_build_on", counted)  # build_nlp's own build
    monkeypatch.setattr(nlp, "_build_on", counted)  # the exploration's builds
    sol = nlp.solve_problem(problem)
    assert sol.status == Status.OPTIMAL and sol.check(dense=True).passed
    first = sol.solve.detail("explored_from")
    gain = (first - sol.objective.value) / first
    assert 0 < gain < nlp.EXPLORE_GAIN  # moved once, by less than the threshold: stopped
    assert len(builds) == 2  # the NLP's own build, one try that gains: no more (eleven builds before)
    # without the threshold it goes on and finds almost nothing more
    monkeypatch.setattr(nlp, "EXPLORE_GAIN", 0.0)
    builds.clear()
    longer = nlp.solve_problem(problem)
    assert len(builds) == 1 + nlp.EXPLORE_TRIES_PER_SWITCH * (n - 1)  # the budget ends it
    assert longer.objective.value == pytest.approx(sol.objective.value, rel=1e-5)


def test_a_sliver_duration_relaxed_below_zero_reads_as_zero():
    """IPOPT relaxes bounds by about 1e-8: a sliver stage's duration (bounded by 1e-9 s) may come
    back a few nanoseconds negative, which would run time backwards between its samples."""
    from optimizer.nlp.evaluate import _stage_values
    from optimizer.recursion.plan import plan

    problem = problem_from_dict(zigzag_problem())
    built = build_nlp(problem, NlpOptions.from_problem(problem), guide=plan(problem).solution)
    x = built.initial_point(built.guide)
    j = next(i for i, st in enumerate(built.layout.stages) if st.sliver)
    x[built._stage_blocks[j]["duration"].slice] = -5e-9
    values = _stage_values(built, x)
    t = np.concatenate([v.t for v in values])
    assert np.all(np.diff(t) >= 0.0)
    assert np.ptp(values[j].t) == 0.0


def test_native_output_is_logged_not_printed(capfd, caplog):
    """A write to file descriptor 1 or 2 below Python (as CasADi's and IPOPT's are) inside the
    capture reaches the log, not the terminal; outside it, the terminal."""
    import logging
    import os

    from optimizer.nlp.native_output import captured

    with caplog.at_level(logging.INFO, logger="optimizer.native"):
        with captured("casadi"):
            os.write(1, b"WARNING(NLP is overconstrained)\n")
            with captured("casadi"):  # nested
                os.write(2, b"from a second window\n")
        os.write(1, b"after\n")
    out, err = capfd.readouterr()
    assert out == "after\n" and err == ""
    assert [r.getMessage() for r in caplog.records] == ["casadi: WARNING(NLP is overconstrained)",
                                                        "casadi: from a second window"]


def test_the_dense_recheck_projects_the_tension_on_the_rows_phase_rows_builds(leap):
    """The dense re-check (result.evaluate) reads every cone row's margin as alpha + beta f_t
    from the forces at two tensions; models.force_rows.phase_rows builds the same rows from
    five unit evaluations. At random states of each two-contact stage, the tension it picks is
    the one best_tension picks from phase_rows' rows, and the forces at it keep the balance."""
    from models.force_rows import phase_rows
    from optimizer.nlp.layout import stage_geometry
    from optimizer.nlp.result import evaluate
    from optimizer.nlp.trajectory import best_tension, tension_bounds

    built = build_nlp(leap, NlpOptions.from_problem(leap, nodes_per_phase=15))
    rng = np.random.default_rng(14)
    weight = leap.body.mass * leap.body.gravity
    stages = [st for st in built.layout.stages if len(st.contacts) == 2]
    assert stages
    for stage in stages:
        n = 60
        s = np.sort(rng.uniform(*stage.s_bounds, n))
        sdot, u = rng.uniform(0.2, 1.5, n), rng.uniform(-3.0, 3.0, n)
        preferred = rng.uniform(-0.3, 0.3, n) * weight
        t = np.linspace(0.0, 0.5, n)
        pts = evaluate(leap, stage, leap.contacts, t, s, sdot, u, preferred, prescribed=False, project_tension=True)
        p, dp, ddp = stage_geometry(leap, stage, s)
        cs = [leap.contacts[name] for name in stage.contacts]
        rows = phase_rows(p, dp, ddp, cs, leap.body.mass, leap.body.gravity, s)
        alpha = rows.c0 + rows.cu * u[:, None] + rows.cb * (sdot**2)[:, None] + rows.cm * pts.moment[:, None]
        expected, _ = best_tension(alpha, rows.ct, *tension_bounds(leap), preferred=preferred)
        np.testing.assert_allclose(pts.tension, expected, rtol=0, atol=1e-9 * weight)
        total = sum(pts.forces.values())
        need = leap.body.mass * (pts.acceleration + np.array([0.0, leap.body.gravity]))
        np.testing.assert_allclose(total, need, rtol=0, atol=1e-9 * weight)


def test_a_users_corrector_setting_turns_the_fast_attempt_off_on_free_motions_only():
    """The fast first attempt adds an affine corrector step on free motions only
    (options.fast_ipopt): there a user's own corrector_type is kept as given (no fast
    attempt), while a prescribed motion's fast attempt, which leaves it alone, still runs."""
    own = {"corrector_type": "none"}
    free = problem_from_dict(lip_problem(1.0, nodes=30))
    fast = solve_problem(free)
    assert [a["settings"] for a in fast.solve.attempts] == ["fast"]
    plain = solve_problem(free, NlpOptions.from_problem(free, ipopt=own))
    assert plain.solve.attempts is None
    assert fast.status is plain.status is Status.OPTIMAL
    assert plain.objective.value == pytest.approx(fast.objective.value, rel=1e-7)
    swing = load_problem("swing")
    kept = solve_problem(swing, NlpOptions.from_problem(swing, ipopt=own))
    assert kept.status is Status.OPTIMAL and [a["settings"] for a in kept.solve.attempts] == ["fast"]


def test_a_tension_limit_that_binds_where_the_tension_has_no_slope_is_held():
    """A swing whose board is grasped needs no tension: its least sits on the limit f_t >= 0,
    where the integral of f_t^2 has no slope. The NLP holds it there, as qp's tension program
    does; IPOPT's default complementarity test ended 3.3 N inside the limit (34.4 N^2 s)."""
    import tomllib

    from builders import REPO

    import optimizer

    raw = tomllib.loads((REPO / "problems" / "swing.toml").read_text())
    board = raw["contacts"]["board"]
    del board["mu"]
    board.update(kind="grasp", normal_force=[-393.0, 817.0], tangential_force=[-455.0, 455.0])
    problem = problem_from_dict(raw)
    exact = optimizer.solve(problem, "qp")
    sol = optimizer.solve(problem, "nlp")
    assert exact.status is Status.OPTIMAL and exact.objective.value < 1e-2
    assert sol.status is Status.OPTIMAL and sol.report.passed
    assert sol.objective.value < 1e-2
    assert np.max(np.abs(np.asarray(sol.samples.tension))) < 0.05  # [N], of a limit of 1000 N
