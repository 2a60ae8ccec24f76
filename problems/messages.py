"""The one-line messages of problem errors, from pydantic's validation errors.

pydantic reports every error of a document at once, each with a location (``loc``: keys,
list indices and the ``kind`` tags of discriminated unions), a type (``greater_than``,
``extra_forbidden``, ...) and a context (``{"gt": 0.0}``). A problem file gets one message,
the first broken rule, in this order:

1. the values' rules (types, ranges, choices, unknown and missing keys), in file order: the
   keys of a table in the order the file gives them, then its missing keys in the order the
   format lists them;
2. the rules inside a table (``problems.document``'s model validators) and a kind's keys, in
   the order the builder checks the tables: the path, the contacts, the motion, the search,
   the phases, the objective, the moment (then, once all of these hold, the builder's rules
   between tables, ``problems.build``).

Dotted names are read both ways here: :func:`set_dotted` writes an override
(``Problem.with_overrides``) at one, checking each step against the document's tables.

The message is ``<dotted field> <rule>`` with zero-based indices (``phases[1].apex.speed
must be >= 0, got -1``); an unknown key is said with its nearest known key, or the table it
belongs in.
"""

from __future__ import annotations

import copy
import difflib
import json
import re
import types
from collections.abc import Mapping, Sequence
from functools import cache
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError

from models.errors import ProblemError
from problems.document import Document, What, Why, show

__all__ = ["first_error", "named_error", "one_of", "set_dotted", "unknown_key"]

# Words people type for our keys; used only to suggest the right one.
_SYNONYMS = {
    "friction": "mu",
    "friction_coefficient": "mu",
    "coefficient_of_friction": "mu",
    "weight": "mass",
    "g": "gravity",
    "pos": "position",
    "location": "position",
    "normal_angle": "normal_angle_deg",
    "angle_deg": "normal_angle_deg",
    "type": "kind",
    "reach": "max_reach",
    "leg_length": "max_reach",
    "velocity": "speed",
    "v": "speed",
    "nodes": "nodes_per_phase",
    "tol": "tolerance",
    "method": "transcription",
    "rule": "corner_rule",
    "eps": "epsilon",
    "dt": "epsilon",
    "strength": "tension",
    "switch": "switch_points",
    "duration": "period",
}

#: Where each table's rules come in the builder's order (after every value's rules).
_STAGE = {"path": 1, "contacts": 2, "motion": 3, "search": 4, "phases": 5, "objective": 6, "moment": 7}
#: Labels of the tables that are maps of user-named entries or of terms.
_MAP_LABELS = {"contacts": "[contacts]", "search.contacts": "[search.contacts]", "objective.weights":
               "[objective] weights"}


# --------------------------------------------------------------------------- hints


def named_error(field_name: str, message: str) -> ProblemError:
    """A ProblemError whose one-line message does not start with the field name
    (``unknown key ...``) but which still records the field for callers."""
    return ProblemError(field_name, message, lead=False)


def _suggest(word: str, known: Sequence[str]) -> str | None:
    """The closest known key (or the key a synonym stands for), if any is close."""
    candidates: dict[str, str] = {k: k for k in known}
    for synonym, target in _SYNONYMS.items():
        if target in known:
            candidates.setdefault(synonym, target)
    match = difflib.get_close_matches(word.lower(), list(candidates), n=1, cutoff=0.6)
    return candidates[match[0]] if match else None


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def unknown_key(where: str, key: str, known: Sequence[str], label: str) -> ProblemError:
    """``unknown key <where>.<key> (...)``: the tables it belongs in, else the nearest known key,
    else the known keys."""
    homes = [home for home in _key_homes().get(key, []) if home != label]
    if homes:
        hint = "it belongs in " + " or ".join(homes[:4])
    else:
        close = _suggest(key, known)
        hint = f"did you mean {close}?" if close else "known: " + ", ".join(known)
    if where:
        return named_error(_join(where, key), f"unknown key {_join(where, key)} ({hint})")
    return named_error(key, f"unknown key {key} at the top level ({hint})")


def one_of(where: str, value: str, choices: Sequence[str]) -> ProblemError:
    """``<where> must be one of a, b, got "c" (did you mean a?)``."""
    close = difflib.get_close_matches(value, list(choices), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return ProblemError(where, f"must be one of {', '.join(choices)}, got {show(value)}{hint}")


# --------------------------------------------------------------------------- the document's types


def _unwrap(tp: Any, meta: tuple = ()) -> tuple[Any, tuple]:
    """A type without ``Annotated`` (its metadata collected) and without ``| None``."""
    while True:
        if get_origin(tp) is Annotated:
            args = get_args(tp)
            tp, meta = args[0], meta + tuple(args[1:])
        elif get_origin(tp) in (Union, types.UnionType) and type(None) in get_args(tp):
            rest = [a for a in get_args(tp) if a is not type(None)]
            tp = rest[0] if len(rest) == 1 else Union[tuple(rest)]  # noqa: UP007 - built at run time
        else:
            return tp, meta


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _variants(tp: Any) -> dict[str, tuple[Any, tuple]] | None:
    """A union's members by tag (a model's ``kind``, or a ``Tag``), or None for another type."""
    if get_origin(tp) not in (Union, types.UnionType):
        return None
    out = {}
    for arg in get_args(tp):
        member, meta = _unwrap(arg)
        tags = [m.tag for m in meta if type(m).__name__ == "Tag"]
        if tags:
            out[tags[0]] = (member, meta)
        elif _is_model(member) and "kind" in member.model_fields:
            out[get_args(member.model_fields["kind"].annotation)[0]] = (member, meta)
    return out


def _field_type(model: type[BaseModel], name: str) -> tuple[Any, tuple]:
    info = model.model_fields[name]
    tp = info.annotation
    if info.discriminator is not None:
        tp = Annotated[tp, info.discriminator]
    return _unwrap(tp, tuple(info.metadata))


def _union_keys(variants: Mapping[str, tuple[Any, tuple]]) -> list[str]:
    """Every key of a kind-discriminated table, in the format's order."""
    keys: list[str] = []
    for member, _ in variants.values():
        keys.extend(k for k in member.model_fields if k not in keys)
    return keys


@cache
def _key_homes() -> dict[str, list[str]]:
    """Every key of the format -> the tables that accept it, in the format's order (for hints)."""
    homes: dict[str, list[str]] = {}

    def visit(tp: Any) -> None:
        tp, _ = _unwrap(tp)
        variants = _variants(tp)
        if variants is not None and all(_is_model(m) for m, _ in variants.values()):
            label = next(iter(variants.values()))[0].label
            for key in _union_keys(variants):
                if label not in homes.setdefault(key, []):
                    homes[key].append(label)
        elif _is_model(tp):
            for key in tp.model_fields:
                if tp.label not in homes.setdefault(key, []):
                    homes[key].append(tp.label)
                visit(_field_type(tp, key)[0])
        elif get_origin(tp) in (dict, list):
            visit(get_args(tp)[-1])

    visit(Document)
    return homes


class _Place:
    """Where an error's location points: the field's dotted name, its type, the table it is in,
    its place in the file (for the order of messages) and the value the file gives there."""

    def __init__(self, loc: Sequence[Any], doc: Any) -> None:
        self.name = ""
        self.order: list[int] = []
        self.tags: list[str] = []
        self.table: Any = None  # the model (or union of kinds) holding the last key
        self.parent_meta: tuple = ()
        tp, meta = Document, ()
        node, present = doc, True
        for step in loc:
            tp, meta = _unwrap(tp, meta)
            variants = _variants(tp)
            if variants is not None and step in variants:
                self.tags.append(step)
                tp, meta = variants[step][0], meta + variants[step][1]
                continue
            self.parent_meta = meta
            if _is_model(tp):
                self.table, fields = tp, list(tp.model_fields)
                if step in tp.model_fields:
                    tp, meta = _field_type(tp, step)
                else:
                    tp, meta = Any, ()
            elif get_origin(tp) is dict:
                fields = []
                tp, meta = _unwrap(get_args(tp)[1])
            elif get_origin(tp) in (list, tuple):
                fields = []
                tp, meta = _unwrap(get_args(tp)[0])
            else:
                fields = []
                tp, meta = Any, ()
            self.name = f"{self.name}[{step}]" if isinstance(step, int) else _join(self.name, str(step))
            if present and isinstance(node, Mapping) and step in node:
                self.order.append(list(node).index(step))
                node = node[step]
            elif present and isinstance(node, list) and isinstance(step, int) and step < len(node):
                self.order.append(step)
                node = node[step]
            else:
                missing_at = fields.index(step) if step in fields else len(fields)
                self.order.append((len(node) if isinstance(node, (Mapping, list)) else 0) + missing_at)
                present, node = False, None
        self.type, self.meta, self.value, self.present = tp, meta, node, present

    def what(self) -> str | None:
        return next((m.text for m in self.meta if isinstance(m, What)), None)

    def why(self) -> str:
        return next((m.text for m in self.meta if isinstance(m, Why)), "")

    def choices(self) -> tuple[str, ...]:
        return get_args(self.type) if get_origin(self.type) is Literal else ()


# --------------------------------------------------------------------------- errors -> one message


def _is_array_of_tables(loc: Sequence[Any]) -> bool:
    return len(loc) >= 1 and loc[0] == "phases" and len(loc) <= 2


def _table_keys(place: _Place, kind_tags: list[str]) -> tuple[list[str], str, dict | None]:
    """The keys of the table an unknown key was found in, its label, and its kinds (if any)."""
    table = place.table
    variants = None
    if table is not None and kind_tags and "kind" in table.model_fields:
        owner = table.__mro__[1]
        variants = {get_args(c.model_fields["kind"].annotation)[0]: (c, ()) for c in owner.__subclasses__()}
        return _union_keys(variants), table.label, variants
    return list(table.model_fields), table.label, None


def _message(err: Mapping[str, Any], doc: Mapping[str, Any]) -> tuple[tuple, ProblemError]:
    """The order key and the ProblemError of one pydantic error."""
    loc, kind, ctx, value = tuple(err["loc"]), err["type"], err.get("ctx") or {}, err.get("input")
    if kind in ("model_type", "model_attributes_type", "list_type", "too_short") and _is_array_of_tables(loc) and (
            len(loc) == 2 or kind != "model_type"):
        place = _Place(loc[:1], doc)
        rule = "needs at least 1 table ([[phases]]), got none" if kind == "too_short" else (
            f"must be an array of tables ([[phases]]), got {show(place.value)}")
        return (0, place.order), ProblemError("phases", rule)
    if kind == "literal_error" and loc[-1] == "[key]":  # a key of a map of terms
        table, place = _Place(loc[:-2], doc), _Place(loc[:-1], doc)
        out = unknown_key(table.name, loc[-2], get_args(get_args(table.type)[0]), _MAP_LABELS.get(table.name, ""))
        return (0, place.order), out
    place = _Place(loc, doc)
    where, stage = place.name, ()
    if kind == "mcsynth_rule":
        field = _join(where, ctx["key"]) if ctx.get("key") else where
        out = ProblemError(field, ctx["text"])
        if ctx.get("stage"):
            stage = (_STAGE.get(loc[0], 99),)
    elif kind == "mcsynth_path":
        out, stage = ProblemError(ctx["field"], ctx["text"]), (_STAGE["path"],)
    elif kind == "missing":
        out = ProblemError(where, "is required")
        if place.tags and not (loc[0] == "moment" and loc[-1] == "value"):
            tag = place.tags[-1]
            stage = (_STAGE.get(loc[0], 99),)
            if loc[0] == "path":
                out = ProblemError(where, f"is missing (required for kind = {tag!r})")
            elif loc[0] == "moment" and loc[-1] == "over":
                out = ProblemError(where, f'is required for kind = "{tag}" (t or s)')
            else:
                out = ProblemError(where, f'is required for kind = "{tag}"')
    elif kind == "extra_forbidden":
        parent = where.rpartition(".")[0]
        key = loc[-1]
        keys, label, variants = _table_keys(place, place.tags)
        owners = [k for k, (m, _) in (variants or {}).items() if key in m.model_fields]
        value_error = _value_error(loc[:-2], key, owners[0], variants, doc) if owners and loc[0] != "path" else None
        if value_error is not None:  # [motion], [moment]: a key's value is checked before its kind
            return value_error
        if owners:
            out = ProblemError(where, f"is for kind = {' or '.join(json.dumps(k) for k in owners)} only, not "
                                      f"{json.dumps(place.tags[-1])}")
            if loc[0] != "path":
                stage = (_STAGE.get(loc[0], 99),)
        else:
            out = unknown_key(parent, key, keys, label)
    elif kind in ("union_tag_not_found", "union_tag_invalid"):
        field = _join(where, "kind")
        variants = _variants(place.type)
        base = next(iter(variants.values()))[0].__mro__[1]
        kinds, keys, table = list(base.kinds), _union_keys(variants), place.value
        # The table's unknown keys come first ([path]), or those before its kind, in file order.
        unknown = [k for k in table if k not in keys]
        before = list(table).index("kind") if "kind" in table and loc[0] != "path" else len(table)
        if loc[0] != "path":  # [motion], [moment]: the keys before the kind, in file order
            for key in list(table)[:before]:
                owner = next((t for t, (m, _) in variants.items() if key in m.model_fields), None)
                if owner is None:
                    break  # an unknown key: reported below
                value_error = _value_error(loc, key, owner, variants, doc)
                if value_error is not None:
                    return value_error
        place = _Place(loc + ("kind",), doc)
        if unknown and list(table).index(unknown[0]) < before:
            place = _Place(loc + (unknown[0],), doc)
            out = unknown_key(where, unknown[0], keys, base.label)
        elif kind == "union_tag_not_found":
            out = ProblemError(field, f"is required (one of {', '.join(kinds)})" if loc[0] == "path" else "is required")
        elif not isinstance(place.value, str):
            out = ProblemError(field, f"must be a string, got {show(place.value)}")
        else:
            out = one_of(field, place.value, kinds)
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        out = ProblemError(where, f"must be a table, got {show(value)}")
    elif kind == "too_short":
        out = ProblemError(where, "needs at least 1 entry, got none")
    elif kind == "list_type":
        out = ProblemError(where, f"must be a list of {place.what() or 'values'}, got {show(value)}")
    elif kind == "float_type":
        out = ProblemError(where, f"must be a number, got {show(value)}")
    elif kind == "finite_number":
        out = ProblemError(where, f"must be finite, got {show(float(value))}")
    elif kind in ("greater_than", "greater_than_equal", "less_than_equal"):
        op, bound = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"),
                     "less_than_equal": ("<=", "le")}[kind]
        out = ProblemError(where, f"must be {op} {show(ctx[bound])}{place.why() if op == '<=' else ''}, "
                                  f"got {show(value)}")
    elif kind == "int_type":
        out = ProblemError(where, f"must be an integer, got {repr(value) if isinstance(value, float) else show(value)}")
    elif kind == "bool_type":
        out = ProblemError(where, f"must be true or false, got {show(value)}")
    elif kind == "string_type":
        out = ProblemError(where, f"must be a string, got {show(value)}")
    elif kind == "literal_error":
        if not isinstance(value, str):
            out = ProblemError(where, f"must be a string, got {show(value)}")
        else:
            out = one_of(where, value, place.choices())
    else:  # a rule this module does not know: pydantic's own words, still one line
        out = ProblemError(where, err["msg"])
    return ((1, *stage, place.order) if stage else (0, place.order)), out


def _value_error(loc: tuple, key: str, owner: str, variants: Mapping[str, Any], doc: Mapping[str, Any]):
    """The first error of ``key``'s value as the kind ``owner`` checks it (a kind-discriminated
    table whose kind is missing, wrong, or another), or None."""
    table = _Place(loc, doc).value
    try:
        variants[owner][0].model_validate({"kind": owner, key: table[key]})
    except ValidationError as exc:
        found = [_message({**err, "loc": (*loc, owner, *err["loc"])}, doc) for err in exc.errors(include_url=False)
                 if err["loc"][:1] == (key,) and err["type"] != "missing"]
        return min(found, key=lambda m: m[0]) if found else None
    return None


def first_error(exc: ValidationError, doc: Mapping[str, Any]) -> ProblemError:
    """The one ProblemError reported for a document that failed validation (see the module's
    docstring for which comes first)."""
    messages = [_message(err, doc) for err in exc.errors(include_url=False)]
    order, err = min(messages, key=lambda m: m[0])
    err.cross_field = order[0] == 1  # a rule inside a table: the rules between tables may come first
    return err


# --------------------------------------------------------------------------- overrides


_TOKEN = re.compile(r"^([^.\[\]]+)((?:\[\d+\])*)$")


def set_dotted(raw: dict, name: str, value: Any) -> None:
    """Set ``raw[...]`` at a dotted field name (``phases[1].apex.speed``), checking each step
    against the document's tables; a table the document lacks is created."""
    if not isinstance(name, str) or not name:
        raise ProblemError("override", f"names must be non-empty strings, got {show(name)}")
    tp: Any = Document
    node: Any = raw
    where = ""
    parts = name.split(".")
    for n, part in enumerate(parts):
        m = _TOKEN.match(part)
        if m is None:
            raise named_error(name, f"unknown key {name} (cannot read {part!r})")
        key, indices = m.group(1), [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
        last = n == len(parts) - 1
        tp, _ = _unwrap(tp)
        variants = _variants(tp)
        if _is_model(tp) or (variants is not None and all(_is_model(v) for v, _ in variants.values())):
            keys = list(tp.model_fields) if _is_model(tp) else _union_keys(variants)
            label = tp.label if _is_model(tp) else next(iter(variants.values()))[0].label
            if key not in keys:
                raise unknown_key(where, key, keys, label)
            child = _field_type(tp, key)[0] if _is_model(tp) else Any
        elif get_origin(tp) is dict:
            key_type = get_args(tp)[0]
            known = list(get_args(key_type)) if get_origin(key_type) is Literal else (
                list(node) if where == "contacts" else None)
            if where == "search.contacts":
                known = list(raw.get("contacts", {}))
            if known is not None and key not in known:
                close = _suggest(key, known)
                hint = f"did you mean {close}?" if close else "known: " + ", ".join(known)
                raise named_error(name, f"unknown key {_join(where, key)} ({hint})")
            child = get_args(tp)[1]
        else:
            raise named_error(name, f"unknown key {name} ({where} holds a value, not a table)")
        where = _join(where, key)
        child_tp, _ = _unwrap(child)
        is_array = get_origin(child_tp) is list and _is_model(_unwrap(get_args(child_tp)[0])[0])
        if indices and not is_array:
            raise named_error(name, f"unknown key {name} ({where} is not an array)")
        if last and not indices:
            node[key] = copy.deepcopy(value)
            return
        if not isinstance(node.get(key, {}), (dict, list)):
            raise named_error(name, f"unknown key {name} ({where} holds a value, not a table)")
        node = node.setdefault(key, [] if indices else {})
        if indices:
            if len(indices) != 1 or not indices[0] < len(node):
                raise named_error(name, f"unknown key {name} ({where} has {len(node)} entries)")
            where = f"{where}[{indices[0]}]"
            if last:
                node[indices[0]] = copy.deepcopy(value)
                return
            node, child = node[indices[0]], get_args(child_tp)[0]
        tp = child
