"""The numerical backends of the fixed-geometry LP/QP, through qpsolvers (docs/physics.md §8).

``min 1/2 x'Px + q'x  s.t.  Gx <= h, Ax = beq`` (scaled: forces in body weights W = M g)
goes to Clarabel (interior point) by default, chosen by measurement (benchmarks/README.md:
it holds at 10^4 grid points where OSQP runs out of iterations, and reaches the checker's
accuracy where OSQP stalls), or to OSQP on request (:data:`BACKENDS`, :data:`DEFAULT_BACKEND`).
:func:`_run_backend` returns a :class:`BackendResult`, the backend's own status mapped onto
ours from qpsolvers' ``Solution.found`` and the raw status (:func:`_backend_status`); a found
answer is trusted only once :meth:`Solution.check` has recomputed its residuals from the
samples. ``scipy.sparse`` is imported on first use (:data:`sp`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import SolverError
from optimizer.fixed_geometry.convex import clarabel_status
from optimizer.solution import Status


class _LazySparse:
    """``scipy.sparse``, imported on first use: a grid and its band need no matrices, and the
    import costs about 0.1 s of every ``mcsynth solve`` that only draws a band."""

    def __getattr__(self, name: str) -> Any:
        import scipy.sparse  # see the class's docstring

        return getattr(scipy.sparse, name)


sp = _LazySparse()


_CLARABEL_OPTIONS = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9, "max_iter": 500}
# OSQP reaches 1e-5 on these problems in a few seconds and no further within 40000
# iterations (benchmarks/README.md); its answers are rechecked like any other.
_OSQP_OPTIONS = {"eps_abs": 1e-5, "eps_rel": 1e-5, "max_iter": 40000, "polish": True}
BACKENDS: dict[str, dict[str, Any]] = {"clarabel": _CLARABEL_OPTIONS, "osqp": _OSQP_OPTIONS}
#: Default backend per objective, by measurement (benchmarks/README.md): Clarabel solves
#: the LPs and the QPs of the layer to 1e-9 in a tenth of a second at 10^3 points, where
#: OSQP stalls near 1e-5 after seconds; OSQP stays available as ``backend="osqp"``.
DEFAULT_BACKEND = {"feasibility": "clarabel", "max_speed": "clarabel", "path_effort": "clarabel"}


@dataclass(frozen=True)
class BackendResult:
    """What a backend returned, mapped onto our statuses.

    Attributes
    ----------
    x: the primal solution (None where none came back).
    z: duals of the inequalities (None where unavailable).
    status: our :class:`Status` (OPTIMAL means "the backend says solved").
    raw: the backend's own status text.
    backend: its name.
    wall_time: [s].
    """

    x: np.ndarray | None
    z: np.ndarray | None
    status: Status
    raw: str
    backend: str
    wall_time: float


def _backend_status(backend: str, sol: Any) -> tuple[Status, str]:
    """Our :class:`Status` of a qpsolvers ``Solution`` and the backend's own status text.

    Read from ``sol.found`` (qpsolvers: the backend says solved) and the backend's status
    enum (Clarabel's ``SolverStatus`` in ``extras["status"]``, OSQP's ``info.status_val``),
    not from text. A solve to reduced tolerances (Clarabel's AlmostSolved, OSQP's solved
    inaccurate) is OPTIMAL too: the answer is re-checked whatever the backend says.
    """
    extras = sol.extras or {}
    if backend == "clarabel":
        code = extras.get("status")
        raw = "unknown" if code is None else str(code).split(".")[-1]
        return (Status.OPTIMAL if sol.found else clarabel_status(code)), raw
    from osqp import SolverStatus as S  # the backend's library, loaded by the solve whose status this reads

    info = extras.get("info")
    raw = str(getattr(info, "status", "unknown")) if info is not None else "unknown"
    table = {S.OSQP_SOLVED: Status.OPTIMAL, S.OSQP_SOLVED_INACCURATE: Status.OPTIMAL,
             S.OSQP_PRIMAL_INFEASIBLE: Status.INFEASIBLE, S.OSQP_PRIMAL_INFEASIBLE_INACCURATE: Status.INFEASIBLE,
             S.OSQP_MAX_ITER_REACHED: Status.MAX_ITERATIONS, S.OSQP_TIME_LIMIT_REACHED: Status.TIME_LIMIT}
    return (Status.OPTIMAL if sol.found else table.get(getattr(info, "status_val", None), Status.FAILED)), raw


def _run_backend(
    backend: str,
    P: sp.spmatrix | None,
    q: np.ndarray,
    G: sp.spmatrix,
    h: np.ndarray,
    A: sp.spmatrix | None,
    beq: np.ndarray | None,
    time_limit: float | None = None,
) -> BackendResult:
    """Solve ``min 1/2 x'Px + q'x  s.t.  Gx <= h, Ax = beq`` through qpsolvers."""
    import qpsolvers  # qpsolvers imports every backend it finds (0.3 s): only an LP/QP solve needs it

    if backend not in BACKENDS:
        raise SolverError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if backend not in qpsolvers.available_solvers:
        raise SolverError(
            f"backend {backend} is not installed (qpsolvers sees: {', '.join(qpsolvers.available_solvers)})"
        )
    n = q.shape[0]
    if P is None:
        P = sp.csc_matrix((n, n))
    options = dict(BACKENDS[backend])
    if time_limit is not None:
        options["time_limit" if backend == "clarabel" else "time_limit"] = float(time_limit)
    problem = qpsolvers.Problem(sp.csc_matrix(P), q, sp.csc_matrix(G), h,
                                None if A is None else sp.csc_matrix(A), beq)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(problem, solver=backend, **options)
    except Exception as exc:  # a backend's own exception must not leak (STYLE.md)
        raise SolverError(f"{backend} failed: {exc}") from exc
    wall = time.perf_counter() - start
    status, raw = _backend_status(backend, sol)
    x = None if sol.x is None else np.asarray(sol.x, float)
    if x is not None and not np.all(np.isfinite(x)):
        x, status = None, Status.FAILED if status == Status.OPTIMAL else status
    z = None if sol.z is None else np.asarray(sol.z, float)
    return BackendResult(x, z, status, raw, backend, wall)
