"""Tests of the problem document: its JSON Schema (``mcsynth schema``) and the order of its
messages.

The schema is checked as a JSON Schema (draft 2020-12, by ``jsonschema``), against every
shipped problem, and against the loader: a value the loader accepts the schema accepts, and a
value outside a key's type or range fails both. The message order is the documented one
(``problems.messages``): values' rules in file order first, then the rules inside a table,
then the rules between tables.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.errors import ProblemError
from optimizer.cli.main import main
from problems import list_problems, load_problem, problem_from_dict

jsonschema = pytest.importorskip("jsonschema")

SHIPPED = [path for _, _, path in list_problems()]


@pytest.fixture(scope="module")
def schema() -> dict:
    from problems import json_schema

    return json_schema()


@pytest.fixture(scope="module")
def validator(schema):
    return jsonschema.Draft202012Validator(schema)


@pytest.fixture(scope="module")
def leap_doc() -> dict:
    return copy.deepcopy(load_problem("leap").raw)


def test_schema_verb_prints_a_json_schema(capsys):
    assert main(["schema"]) == 0
    printed = json.loads(capsys.readouterr().out)
    jsonschema.Draft202012Validator.check_schema(printed)
    assert printed["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert set(printed["required"]) == {"body", "path", "contacts", "phases"}
    body = printed["$defs"]["Body"]["properties"]
    assert body["mass"]["exclusiveMinimum"] == 0 and "[kg]" in body["mass"]["description"]
    # TOML has no null: no key offers one
    assert '"null"' not in json.dumps(printed)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_problem_meets_the_schema(validator, path):
    doc = tomllib.loads(path.read_text())
    errors = [e.message for e in validator.iter_errors(doc)]
    assert errors == []


BROKEN = [
    ("body.mass", -70.0, "body.mass must be > 0, got -70"),
    ("contacts.board.mu", 0, "contacts.board.mu must be > 0, got 0"),
    ("contacts.board.kind", "rubber", 'contacts.board.kind must be one of surface, grasp, got "rubber"'),
    ("contacts.board.position", [0.0], "contacts.board.position must be [x, z] (2 numbers), got [0]"),
    # (JSON Schema counts 100.0 an integer, so a whole float is the loader's alone to refuse)
    ("solver.nodes_per_phase", 100.5, "solver.nodes_per_phase must be an integer, got 100.5"),
    ("solver.nodes_per_phase", 20001, "solver.nodes_per_phase must be <= 20000 (the NLP's node budget), got 20001"),
    ("search.switch_points", "yes", 'search.switch_points must be true or false, got "yes"'),
    ("phases", [], "phases needs at least 1 table ([[phases]]), got none"),
    ("path.kind", "circle", 'path.kind must be one of polyline, rounded, arc, sinusoid, spline, got "circle"'),
    ("path.radius", 1.0, 'path.radius is for kind = "arc" only, not "rounded"'),
    ("limits.strength", [0.0, 1.0], "unknown key limits.strength (did you mean tension?)"),
    ("mu", 0.7, "unknown key mu at the top level (it belongs in [contacts.<name>])"),
    ("name", "../up", "name must be a plain folder name (letters, digits, '_', '-' and '.', not starting with '.' "
                      'or \'-\', at most 100 characters), got "../up"'),
]


def _set(doc: dict, dotted: str, value) -> dict:
    out = copy.deepcopy(doc)
    *tables, key = dotted.split(".")
    node = out
    for t in tables:
        node = node[t]
    node[key] = value
    return out


@pytest.mark.parametrize(("field", "value", "message"), BROKEN, ids=[f"{f}={v!r}" for f, v, _ in BROKEN])
def test_a_broken_value_fails_the_schema_and_the_loader(validator, leap_doc, field, value, message):
    doc = _set(leap_doc, field, value)
    assert list(validator.iter_errors(doc)), "the schema accepts it"
    with pytest.raises(ProblemError) as err:
        problem_from_dict(doc)
    assert str(err.value) == message


# (dotted field, strategy of values: finite numbers and other TOML values)
SCALARS = st.one_of(st.floats(allow_nan=False, allow_infinity=False, width=64), st.integers(-10**6, 10**6),
                    st.booleans(), st.text(max_size=5))
FIELDS = ["body.mass", "body.gravity", "contacts.board.mu", "contacts.board.f_min", "contacts.board.max_reach",
          "contacts.rung2.normal_angle_deg", "solver.tolerance", "solver.max_iterations", "solver.nodes_per_phase",
          "baseline.epsilon", "baseline.max_steps", "baseline.two_contact_rule", "objective.tension_rate_weight",
          "end.speed", "search.switch_points", "description"]


@functools.cache
def _leap_and_validator():
    from problems import json_schema

    return copy.deepcopy(load_problem("leap").raw), jsonschema.Draft202012Validator(json_schema())


@settings(max_examples=150)
@given(field=st.sampled_from(FIELDS), value=SCALARS)
@pytest.mark.slow
def test_the_schema_accepts_what_the_loader_accepts(field, value):
    """Over random values of the leap's keys: the loader accepting a file implies the schema
    accepts it; the schema refusing one implies the loader refuses it (the schema holds no
    rule the loader lacks). The loader's rules between keys (f_max > f_min, ...) are not the
    schema's, so a loader refusal may pass the schema."""
    leap_doc, validator = _leap_and_validator()
    doc = _set(leap_doc, field, value)
    try:
        problem_from_dict(doc)
        loads = True
    except ProblemError:
        loads = False
    schema_ok = not list(validator.iter_errors(doc))
    assert schema_ok or not loads
    if isinstance(value, float) and math.isfinite(value) and field == "body.mass":
        assert schema_ok == (value > 0) == loads


def test_values_are_reported_before_the_rules_inside_a_table(leap_doc):
    # the board's normal twice is a rule inside [contacts.board]; the tolerance, later in the
    # file, a value's rule: the value comes first
    doc = _set(_set(leap_doc, "contacts.board.normal", [0.0, 1.0]), "solver.tolerance", -1.0)
    with pytest.raises(ProblemError, match=r"^solver.tolerance must be > 0, got -1$"):
        problem_from_dict(doc)
    doc = _set(leap_doc, "contacts.board.normal", [0.0, 1.0])
    with pytest.raises(ProblemError, match=r"^contacts.board gives both normal and normal_angle_deg; keep one$"):
        problem_from_dict(doc)


def test_values_are_reported_in_file_order_and_missing_keys_last(leap_doc):
    doc = _set(_set(leap_doc, "body.mass", "heavy"), "solver.tolerance", -1.0)
    with pytest.raises(ProblemError, match=r'^body.mass must be a number, got "heavy"$'):
        problem_from_dict(doc)
    doc = copy.deepcopy(leap_doc)
    del doc["body"]["mass"]
    doc["body"]["gravity"] = -9.81
    with pytest.raises(ProblemError, match=r"^body.gravity must be > 0, got -9.81$"):
        problem_from_dict(doc)
    doc["body"]["gravity"] = 9.81
    with pytest.raises(ProblemError, match=r"^body.mass is required$"):
        problem_from_dict(doc)


def test_a_rule_inside_a_table_comes_before_the_rules_between_tables(leap_doc):
    # an unknown contact in a phase is a rule between tables; a grasp without force boxes a
    # rule inside [contacts.rung3]
    doc = _set(leap_doc, "contacts.rung3.kind", "grasp")
    doc["phases"][0]["contacts"] = ["rung2", "nowhere"]
    with pytest.raises(ProblemError, match=r"^contacts.rung3.normal_force is required for kind = \"grasp\""):
        problem_from_dict(doc)
    doc = _set(leap_doc, "phases", copy.deepcopy(leap_doc["phases"]))
    doc["phases"][0]["contacts"] = ["rung2", "nowhere"]
    with pytest.raises(ProblemError, match=r"^phases\[0\].contacts names unknown contact nowhere \(known: board, "
                                           r"rung2, rung3\)$"):
        problem_from_dict(doc)


def test_a_table_without_its_kind_reports_its_keys_in_file_order(leap_doc):
    # [moment] without kind: each key is checked, in file order, before the kind is missed
    cases = [({"a": 1.0, "at": [0.0, "x"]}, r"^unknown key moment.a \(did you mean at\?\)$"),
             ({"at": [0.0, "x"], "a": 1.0}, r'^moment.at\[1\] must be a number, got "x"$'),
             ({"at": [0.0, 1.0], "value": [0.0, 1.0]}, r"^moment.kind is required$"),
             ({"kind": "tabel", "at": [0.0, "x"]}, r'^moment.kind must be one of constant, table, got "tabel" '
                                                   r"\(did you mean table\?\)$")]
    for moment, message in cases:
        with pytest.raises(ProblemError, match=message):
            problem_from_dict({**leap_doc, "moment": moment})


def _leaves(node, path=()):
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, (*path, i))


TOML_VALUES = st.recursive(
    st.one_of(st.floats(width=64), st.integers(-10**7, 10**7), st.booleans(), st.text(max_size=4)),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.sampled_from(["a", "kind", "s", "x"]),
                                                                         inner, max_size=2)),
    max_leaves=4)


@functools.cache
def _shipped_docs():
    return [tomllib.loads(path.read_text()) for path in SHIPPED]


@settings(max_examples=300)
@given(data=st.data())
@pytest.mark.slow
def test_any_broken_value_is_one_line_in_the_formats_words(data):
    """A random key of a random shipped problem set to a random TOML value (NaN, inf, tables,
    arrays of anything): the problem loads, or the one rule it breaks is one line that names a
    field in the format's words, never pydantic's own ("Input should be ...")."""
    doc = copy.deepcopy(data.draw(st.sampled_from(_shipped_docs())))
    path = data.draw(st.sampled_from([p for p in _leaves(doc) if p]))
    node = doc
    for step in path[:-1]:
        node = node[step]
    node[path[-1]] = data.draw(TOML_VALUES)
    try:
        problem_from_dict(doc)
    except ProblemError as exc:
        message = str(exc)
        assert "\n" not in message and "Input should" not in message and "Field required" not in message
        assert exc.field and (message.startswith(exc.field) or message.startswith("unknown key"))
