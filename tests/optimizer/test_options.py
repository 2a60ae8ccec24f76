"""The solvers' option classes: every rule gives one line naming its field, good values keep.

NlpOptions, RecursionOptions, QpOptions and SearchOptions are frozen pydantic dataclasses
(optimizer/options.py); a broken rule is a SolverError ``"<prefix> option <field> <rule>,
got <value>"``, which the command line prints as one line with exit status 2.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from models.errors import SolverError
from optimizer.nlp.options import DURATION_MAX, NlpOptions
from optimizer.search import SearchOptions
from optimizer.solvers import QpOptions, RecursionOptions

CLASSES = {"solver": NlpOptions, "recursion": RecursionOptions, "qp": QpOptions, "search": SearchOptions}

NLP_INTEGERS = {"nodes_per_phase": 2, "max_iterations": 1, "dense_per_interval": 1, "dense_rounds": 0}
SEARCH_INTEGERS = {"nodes_per_phase": 2, "screen_nodes": 0, "screen_top": 1, "refine_top": 0, "placement_top": 0,
                   "max_grid_cells": 1, "workers": 1, "pool_cells": 0, "split_cells": 0, "chunk": 1}
SEARCH_LENGTHS = ("step", "fine_step", "fine_span", "map_step")
NLP_FLAGS = ("verbose", "multistart", "explore_breaks", "fast_first", "search")
CHOICES = {("solver", "transcription"): "trapezoidal, hermite_simpson", ("solver", "graph"): "sx, mx",
           ("solver", "start"): "recursion, qp, none", ("recursion", "rule"): "fastest, least_effort",
           ("qp", "objective"): "feasibility, max_speed, effort, time, tension, path_effort"}


def _cases():
    """(prefix, field, bad value, the rule's words, the field as named) for every rule."""
    for (prefix, name), choices in CHOICES.items():
        for bad in ("nope", 3, None, True):
            yield prefix, name, bad, f"must be one of {choices}", name
    for prefix, table in (("solver", NLP_INTEGERS), ("search", SEARCH_INTEGERS)):
        for name, low in table.items():
            for bad in (low - 1, True, float(low + 1), "5", None):
                yield prefix, name, bad, f"must be an integer >= {low}", name
    for name in ("tolerance", "max_wall_time"):
        for bad in (0.0, -1.0, math.nan, math.inf, True, "1e-8", None):
            yield "solver", name, bad, "must be a finite number > 0", name
    for name in SEARCH_LENGTHS:
        for bad in (0.0, -0.01, math.nan, math.inf, False, "0.01"):
            yield "search", name, bad, "must be a finite number > 0 [m]", name
    for bad in (0.0, -1e-3, math.nan, math.inf, True, "1e-3"):
        yield "recursion", "epsilon", bad, "must be a finite number > 0 [s]", "epsilon"
    for bad in (0.0, 1.0, 1, -0.5, math.nan, True, "0.02"):
        yield "solver", "attack_margin", bad, "must lie strictly between 0 and 1", "attack_margin"
    for name in NLP_FLAGS:
        for bad in (1, 0, "true", None, np.bool_(True)):
            yield "solver", name, bad, "must be true or false", name
    for bad in (1, "yes", None):
        yield "qp", "search", bad, "must be true or false", "search"
    for bad in ("tol=1", 3, [("tol", 1)], {3: 1}, {b"tol": 1}):
        yield "solver", "ipopt", bad, "must map IPOPT option names to values", "ipopt"
    for bad in ("flight=0.1", 0.1, [0.1]):
        yield "solver", "min_phase_duration", bad, "must map phase names to durations [s]", "min_phase_duration"
    for key, value in (("flight", -0.1), ("flight", DURATION_MAX), ("flight", math.nan), ("flight", math.inf),
                       ("flight", True), ("flight", "0.1"), (3, 0.1)):
        yield ("solver", "min_phase_duration", {key: value}, f"must be a duration in [0, {DURATION_MAX:g}) s",
               f"min_phase_duration[{key!r}]")
    for bad in (0, -3, True, 2.0, "4"):
        yield "qp", "grid_points", bad, "must be a whole number >= 1", "grid_points"
    for bad in (0.5, [0.5, "middle"], [math.nan], (math.inf,), "0.5"):
        yield "qp", "switch_s", bad, "must be finite numbers [m]", "switch_s"


@pytest.mark.parametrize(("prefix", "name", "bad", "rule", "named"), list(_cases()))
def test_every_rule_gives_one_line_naming_its_field(prefix, name, bad, rule, named):
    with pytest.raises(SolverError) as caught:
        CLASSES[prefix](**{name: bad})
    message = str(caught.value)
    value = bad[next(iter(bad))] if isinstance(bad, dict) and named != name else bad
    assert message == f"{prefix} option {named} {rule}, got {value!r}"
    assert "\n" not in message and caught.value.exit_status == 2


@pytest.mark.parametrize("prefix", sorted(CLASSES))
def test_an_unknown_field_is_named_with_the_known_ones(prefix):
    cls = CLASSES[prefix]
    known = ", ".join(sorted(f.name for f in dataclasses.fields(cls)))
    with pytest.raises(SolverError, match=re.escape(f"unknown {prefix} option tol (known: {known})")):
        cls(tol=1e-3)


@pytest.mark.parametrize("prefix", sorted(CLASSES))
def test_every_field_but_the_scheduler_has_its_rule_in_words(prefix):
    cls = CLASSES[prefix]
    for f in dataclasses.fields(cls):
        if f.name == "scheduler":
            continue
        rules = [m for m in cls.__pydantic_fields__[f.name].metadata if type(m).__name__ == "Rule"]
        assert len(rules) == 1, f.name


def test_replace_checks_again_and_the_options_stay_frozen():
    options = NlpOptions()
    with pytest.raises(SolverError, match="solver option graph must be one of sx, mx, got 'gpu'"):
        options.replace(graph="gpu")
    with pytest.raises(SolverError, match="search option workers must be an integer >= 1, got 0"):
        dataclasses.replace(SearchOptions(), workers=0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.graph = "mx"  # type: ignore[misc]


def _same(a, b) -> None:
    """Field by field, the type included (an int given for a float reads back as a float)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert type(x) is type(y) and x == y, f.name


finite = st.floats(allow_nan=False, allow_infinity=False)


@given(nodes=st.integers(2, 10**6) | st.integers(2, 10**6).map(np.int64),
       tol=st.floats(1e-300, 1e300) | st.integers(1, 10),
       attack=st.floats(0.0, 1.0, exclude_min=True, exclude_max=True),
       flags=st.lists(st.booleans(), min_size=5, max_size=5),
       floors=st.dictionaries(st.text(max_size=8),
                              st.floats(0.0, DURATION_MAX, exclude_max=True) | st.integers(0, 119)),
       ipopt=st.dictionaries(st.text(max_size=8), st.integers() | st.text() | finite),
       choice=st.tuples(st.sampled_from(["trapezoidal", "hermite_simpson"]), st.sampled_from(["sx", "mx"]),
                        st.sampled_from(["recursion", "qp", "none"])))
def test_good_nlp_options_keep_their_values(nodes, tol, attack, flags, floors, ipopt, choice):
    given_ = dict(transcription=choice[0], graph=choice[1], start=choice[2], nodes_per_phase=nodes,
                  tolerance=tol, max_wall_time=tol, attack_margin=attack, min_phase_duration=floors, ipopt=ipopt,
                  **dict(zip(NLP_FLAGS, flags, strict=True)))
    options = NlpOptions(**given_)
    assert options.nodes_per_phase == int(nodes) and type(options.nodes_per_phase) is int
    assert options.tolerance == float(tol) and type(options.tolerance) is float
    assert options.attack_margin == attack
    assert options.min_phase_duration == {k: float(v) for k, v in floors.items()}
    assert all(type(v) is float for v in options.min_phase_duration.values())
    assert options.ipopt == ipopt and options.ipopt is not ipopt
    assert [getattr(options, n) for n in NLP_FLAGS] == flags
    assert (options.transcription, options.graph, options.start) == choice
    _same(options, pickle.loads(pickle.dumps(options)))
    _same(options, dataclasses.replace(options))


@given(epsilon=st.floats(1e-300, 1e300) | st.integers(1, 10), grid=st.none() | st.integers(1, 10**6),
       switches=st.none() | st.lists(finite | st.integers(-10, 10), max_size=4),
       objective=st.sampled_from(["feasibility", "max_speed", "effort", "time", "tension", "path_effort"]),
       counts=st.lists(st.integers(2, 10**4), min_size=len(SEARCH_INTEGERS), max_size=len(SEARCH_INTEGERS)),
       step=st.floats(1e-9, 1.0))
def test_good_recursion_qp_and_search_options_keep_their_values(epsilon, grid, switches, objective, counts, step):
    recursion = RecursionOptions(epsilon=epsilon, rule="least_effort")
    assert recursion.epsilon == float(epsilon) and type(recursion.epsilon) is float
    qp = QpOptions(objective=objective, grid_points=grid, switch_s=switches, search=False, scheduler="tcp://x:8786")
    assert (qp.objective, qp.grid_points, qp.search, qp.scheduler) == (objective, grid, False, "tcp://x:8786")
    assert qp.switch_s == (None if switches is None else tuple(float(v) for v in switches))
    search = SearchOptions(step=step, **dict(zip(SEARCH_INTEGERS, counts, strict=True)))
    assert [getattr(search, n) for n in SEARCH_INTEGERS] == counts and search.step == step
    for options in (recursion, qp, search):
        _same(options, pickle.loads(pickle.dumps(options)))


def test_the_scheduler_takes_any_object():
    client = object()
    assert NlpOptions(scheduler=client).scheduler is client
    assert SearchOptions(scheduler=client).scheduler is client
