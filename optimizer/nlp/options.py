"""The options of the collocation NLP and the constants of its program (docs/physics.md §9).

:class:`NlpOptions` is frozen, one per solve: the transcription, nodes per phase, the graph
(SX or MX), IPOPT's tolerance and budgets, the starts tried and the refinement rounds;
:meth:`NlpOptions.from_problem` reads the problem file's ``[solver]`` table, a keyword
overrides one field. Below them, the bounds and tolerances every stage of the program
shares (durations, speeds, clearances, the dense re-check) and the IPOPT settings of a
fast first attempt.
"""

from __future__ import annotations

import dataclasses
from dataclasses import field
from typing import Annotated, Any, Literal

from pydantic import Field, Strict, StrictBool, StrictStr

from models.errors import SolverError
from optimizer.options import Count, Positive, Rule, options_class
from problems import MAX_PHASE_DURATION_S

TRANSCRIPTIONS = ("trapezoidal", "hermite_simpson")


#: where optimizer.solve takes the NLP's initial guess from (NlpOptions.start)
STARTS = ("recursion", "qp", "none")


GRAPHS = ("sx", "mx")


OBJECTIVE_UNITS = {
    "effort": "N^2 s",
    "tension": "N^2 s",
    "acceleration": "m^2/s^3",
    "time": "s",
    "fit": "m^3/s^2",
}


#: [s] bounds of every stage's duration: a stage may shrink to almost nothing where a
#: free switch point wants it to, and no maneuver of this tool lasts minutes.
DURATION_MIN = 1e-3


DURATION_MAX = MAX_PHASE_DURATION_S


#: [s] least duration of a sliver stage (between a free switch and a corner on it,
#: :class:`optimizer.nlp.layout.Stage`): at walking speeds a switch within a nanometre of
#: the corner, where the phase curves cross on the corner itself (IPOPT's bound relaxation
#: may take it a little below zero; the samples read it as zero, see _stage_values).
SLIVER_DURATION_MIN = 1e-9


#: [m/s per unit s] upper bound of sdot: far above any human or robot CoM speed.
SDOT_MAX = 50.0


#: [m] least distance between a free contact's reachable positions and the path, or
#: between the two contacts of a stage; below it the dynamics are singular.
MIN_CLEARANCE = 1e-3


#: [m] room below ``max_reach`` that a stage's farthest reach must leave for its reach rows
#: to be left out of the NLP as never binding (:func:`_reach_never_binds`).
REACH_SCREEN_MARGIN = 1e-3


#: Dense re-check tolerance, per unit body weight (the schema's 1e-6 M g, with room).
DENSE_TOLERANCE_PER_WEIGHT = 0.5e-6


#: Largest back-off [N] per unit body weight added to a row in one refinement round.
MAX_BACKOFF_PER_WEIGHT = 0.05


#: IPOPT's complementarity test (``compl_inf_tol``) where the objective weighs the tension:
#: the integral of f_t^2 has no slope at f_t = 0, so where a tension limit binds there the
#: bound's multiplier vanishes with it, and IPOPT's default test (1e-4) ends the solve with the
#: tension sqrt(mu) inside the limit instead of on it: a swing whose board is grasped held
#: 3.3 N throughout (34.4 N^2 s) where qp's tension program holds 0.01 N (0.00044 N^2 s); with
#: this test 9.2e-5 N^2 s, in 19 IPOPT iterations instead of 9. The shipped swing and two-hand
#: brachiation end 2.1e-7 and 2.4e-8 lower, one to three iterations more.
TENSION_COMPLEMENTARITY = 1e-12


#: IPOPT settings of the first attempt of a solve (``NlpOptions.fast_first``): the probing
#: barrier oracle (the default quality-function oracle solves the KKT system several
#: times an iteration) and MUMPS without its own scaling of the (already scaled) KKT
#: system. On the shipped problems: the same or fewer iterations, 20-30 % less time. On
#: hard problems (an infeasible fixed-switch leap) they can stall, hence the cap below
#: and the fallback to IPOPT's defaults. No iterative refinement of a step unless its
#: residual asks for it (``min_refinement_steps`` 0; IPOPT's default makes one on every
#: solve of the KKT system): the same iterates on the leap to 1e-15, 4-8 % less IPOPT time.
FAST_IPOPT = {"mu_oracle": "probing", "mumps_scaling": 0, "mumps_permuting_scaling": 0, "min_refinement_steps": 0}


#: Added to :data:`FAST_IPOPT` where the motion is free (no ``[motion]``): an affine-scaling
#: corrector step each iteration (one more solve with the factor the iteration has made).
#: From the search's best cell, 11 IPOPT iterations instead of 14 on the shipped leap (the
#: effort within 7e-12 relative), 231 instead of 282 over twelve seeded leap variants
#: (issue 14). Not on a prescribed motion, a small QP in the tensions whose optimum IPOPT's
#: tolerance pins only to about 1e-6 relative (the swing: 585512.88 and 585512.42 N^2 s at
#: tol 1e-8 and 1e-10): there any other path moves the answer by more than 1e-9 and gains
#: little (the swing converges in 10 iterations, 7 with the corrector).
FAST_IPOPT_FREE_MOTION = {"corrector_type": "affine"}


def fast_ipopt(prescribed: bool) -> dict[str, Any]:
    """The IPOPT settings of a fast first attempt (:data:`FAST_IPOPT`, and
    :data:`FAST_IPOPT_FREE_MOTION` unless the motion is ``prescribed``)."""
    return dict(FAST_IPOPT) if prescribed else {**FAST_IPOPT, **FAST_IPOPT_FREE_MOTION}


#: CasADi options of every IPOPT instance of the NLP: no ``nlp_grad`` function (the
#: Lagrangian's gradient in x and p, by which CasADi would recompute f, g and the bound
#: multipliers after each solve). IPOPT's own f, g and bound multipliers are kept instead;
#: making that function is a reverse sweep of the whole graph, 0.09-0.12 s of CPU for
#: each instance on the leap (1140 variables; two instances a solve: the first and the
#: warm-restart one), for the same answer to the last bit (issue 14, benchmarks/README.md).
NO_LAGRANGIAN_GRADIENT = {"no_nlp_grad": True, "calc_lam_p": False, "calc_lam_x": False, "calc_f": False,
                          "calc_g": False}


#: [s] cap of the first attempt, in CPU time (IPOPT's max_cpu_time: the same attempt ends
#: the same way on a busy machine, where a wall-time cap cut off solves that were going
#: well and solved them again with the defaults): this much, or 1 ms per variable if more.
FAST_WALL_MIN = 1.0


FAST_WALL_PER_VARIABLE = 1e-3


Transcription = Annotated[Literal[TRANSCRIPTIONS],
                          Rule(f"must be one of {', '.join(TRANSCRIPTIONS)}")]
Graph = Annotated[Literal[GRAPHS], Rule(f"must be one of {', '.join(GRAPHS)}")]
Start = Annotated[Literal[STARTS], Rule(f"must be one of {', '.join(STARTS)}")]
Flag = Annotated[StrictBool, Rule("must be true or false")]
#: [s] a phase's least duration (the rule's words are the mapping's, NlpOptions.min_phase_duration)
Duration = Annotated[float, Strict(), Field(ge=0, lt=DURATION_MAX, allow_inf_nan=False)]


@options_class("solver")
class NlpOptions:
    """Settings of the NLP: the problem's ``[solver]`` table plus tool settings.

    Parameters
    ----------
    transcription: ``"trapezoidal"`` or ``"hermite_simpson"``.
    nodes_per_phase: collocation nodes per phase (>= 2); a phase cut into stages
        shares them (one more per cut).
    tolerance: IPOPT ``tol`` (> 0) on the scaled NLP.
    max_iterations: IPOPT ``max_iter`` (>= 1), over all refinement rounds.
    max_wall_time: [s] IPOPT ``max_wall_time`` (> 0) of each IPOPT run.
    graph: ``"sx"`` (expression graph expanded to scalars: fast) or ``"mx"``.
    verbose: let IPOPT print its log.
    attack_margin: [-] least |sin(angle of attack)| in one-contact stages, in (0, 1).
    dense_per_interval: sub-samples per collocation interval in the dense re-check.
    dense_rounds: refinement rounds: after a solve whose dense re-check finds a cone
        violated between nodes, the rows at those nodes are tightened by the
        violation and the NLP is solved again from its answer (0 disables).
    ipopt: further IPOPT options, passed as given (e.g. ``{"mu_strategy": "adaptive"}``).
    min_phase_duration: phase name -> [s] least duration of that phase (default none:
        every stage may shrink to :data:`DURATION_MIN`; a minimum-effort leap then
        shortens its one-contact flight to almost nothing, since two contacts share the
        load).
    multistart: :func:`solve_problem` given a warm start also solves from the built-in
        guess and keeps the better optimum (local optima differ where a phase switch can
        sit on either side of an infeasible stretch, as in the leap).
    explore_breaks: :func:`solve_problem` tries moving every free phase switch that ends
        up on a break of the path (where the stage layout pins it) to the other side of
        the break, and keeps any improvement (see :func:`solve_problem`).
    fast_first: solve first with :func:`fast_ipopt` (:data:`FAST_IPOPT`, on a free motion
        with :data:`FAST_IPOPT_FREE_MOTION`) under a short CPU-time cap, and again from the same
        start with IPOPT's default barrier settings if that attempt
        does not end in an answer (``solve.attempts`` lists both). Off where ``ipopt``
        sets any of those options itself.
    start: where :func:`optimizer.solve` given no warm start takes the initial guess from:
        ``"recursion"`` (the search over switch places and placements where it applies,
        else the recursion baseline), ``"qp"`` (the fixed-geometry feasibility LP) or
        ``"none"`` (the built-in guess).
    search: with ``start="recursion"``, run the search (:mod:`optimizer.search`) where it applies.
    scheduler: a Dask scheduler address (or ``distributed.Client``) for the search's cells;
        None: a local process pool.
    """

    transcription: Transcription = "trapezoidal"
    nodes_per_phase: Count(2) = 100
    tolerance: Positive() = 1e-8
    max_iterations: Count(1) = 3000
    max_wall_time: Positive() = 60.0
    graph: Graph = "sx"
    verbose: Flag = False
    attack_margin: Annotated[float, Strict(), Field(gt=0, lt=1),
                             Rule("must lie strictly between 0 and 1")] = 0.02
    dense_per_interval: Count(1) = 4
    dense_rounds: Count(0) = 3
    ipopt: Annotated[dict[StrictStr, Any], Rule("must map IPOPT option names to values")] = field(default_factory=dict)
    min_phase_duration: Annotated[dict[StrictStr, Duration],
                                  Rule("must map phase names to durations [s]",
                                       f"must be a duration in [0, {DURATION_MAX:g}) s")] = field(default_factory=dict)
    multistart: Flag = False
    explore_breaks: Flag = True
    fast_first: Flag = True
    start: Start = "recursion"
    search: Flag = True
    scheduler: Any = None

    @classmethod
    def from_problem(cls, problem, **overrides: Any) -> NlpOptions:
        """The problem's ``[solver]`` settings with ``overrides`` (None values ignored).

        Raises :class:`SolverError` for an unknown option name or a bad value.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise SolverError(f"unknown solver option {unknown[0]} (known: {', '.join(sorted(names))})")
        solver = problem.solver
        values: dict[str, Any] = {
            "transcription": solver.transcription,
            "nodes_per_phase": solver.nodes_per_phase,
            "tolerance": solver.tolerance,
            "max_iterations": solver.max_iterations,
            "max_wall_time": solver.max_wall_time,
        }
        floors = {ph.name: ph.min_duration for ph in problem.phases if getattr(ph, "min_duration", None)}
        if floors:
            values["min_phase_duration"] = floors
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    def replace(self, **changes: Any) -> NlpOptions:
        """A copy with some settings changed (validated again)."""
        return dataclasses.replace(self, **changes)
