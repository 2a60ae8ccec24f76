"""The frame of the solvers' option classes: frozen pydantic dataclasses, one message each.

Every options class (:class:`~optimizer.nlp.options.NlpOptions`,
:class:`~optimizer.solvers.RecursionOptions`, :class:`~optimizer.solvers.QpOptions`,
:class:`~optimizer.search.SearchOptions`) is declared with :func:`options_class`: a frozen
pydantic dataclass that refuses unknown fields and validates every field where it is built,
by the constructor, ``from_problem`` or ``dataclasses.replace``. Its rules are declared
beside the types (``Literal`` choices, strict integers and booleans, finite floats with
``Field`` bounds); each field also carries a :class:`Rule`, the words of its rule, and
pydantic's :class:`~pydantic.ValidationError` becomes here the one line the command line
prints (exit status 2)::

    <prefix> option <field> <rule>, got <value>

naming the first broken field, ``field[key]`` for a value of a mapping.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator, ConfigDict, Field, Strict, ValidationError
from pydantic.dataclasses import dataclass as pydantic_dataclass

from models.errors import SolverError


@dataclasses.dataclass(frozen=True)
class Rule:
    """The words of a field's rule (Annotated metadata; pydantic keeps it, unread).

    text: what the field must be (``"must be an integer >= 2"``).
    item: what each value of a mapping field must be; its message names ``field[key]``
        and the value. None: a broken value breaks the field's own rule.
    """

    text: str
    item: str | None = None


def _plain_int(value: Any) -> Any:
    # numpy integers (a count computed with numpy) count as integers; bools stay refused
    return int(value) if isinstance(value, np.integer) else value


def Count(low: int, rule: str | None = None) -> Any:  # noqa: N802 - a type, named as one
    """A whole number >= ``low``: Python and numpy integers, never a bool or a float. Its
    rule reads "must be an integer >= low" unless ``rule`` words it otherwise."""
    rule = rule or f"must be an integer >= {low}"
    return Annotated[int, BeforeValidator(_plain_int), Strict(), Field(ge=low), Rule(rule)]


def Positive(unit: str | None = None) -> Any:  # noqa: N802 - a type, named as one
    """A finite number > 0 (an int is taken as its float), never a bool; its rule names
    ``unit`` where one is given ("must be a finite number > 0 [m]")."""
    rule = "must be a finite number > 0" + (f" [{unit}]" if unit else "")
    return Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False), Rule(rule)]


CONFIG = ConfigDict(extra="forbid", arbitrary_types_allowed=True, allow_inf_nan=False)


def _rule(cls: type, name: str) -> Rule | None:
    info = cls.__pydantic_fields__.get(name)
    if info is None:
        return None
    return next((m for m in info.metadata if isinstance(m, Rule)), None)


def _message(cls: type, prefix: str, error: ValidationError, given: dict[str, Any]) -> SolverError:
    """The first error of ``error`` as ``<prefix> option <field> <rule>, got <value>``."""
    first = error.errors()[0]
    loc = first["loc"]
    name = str(loc[0]) if loc else "?"
    if first["type"] == "unexpected_keyword_argument" or name not in cls.__pydantic_fields__:
        known = ", ".join(sorted(cls.__pydantic_fields__))
        return SolverError(f"unknown {prefix} option {name} (known: {known})")
    rule = _rule(cls, name)
    whole = given.get(name, first["input"])
    if rule is None:  # a field declared without its words: pydantic's own
        return SolverError(f"{prefix} option {name} {first['msg'].lower()}, got {whole!r}")
    if rule.item is not None and len(loc) > 1:
        key = loc[1]
        value = whole[key] if isinstance(whole, dict) and key in whole else first["input"]
        return SolverError(f"{prefix} option {name}[{key!r}] {rule.item}, got {value!r}")
    return SolverError(f"{prefix} option {name} {rule.text}, got {whole!r}")


def options_class(prefix: str):
    """Decorator: ``cls`` as a frozen pydantic dataclass whose bad values raise
    :class:`~models.errors.SolverError` ``"<prefix> option <field> <rule>, got <value>"``."""

    def wrap(cls: type) -> type:
        cls = pydantic_dataclass(frozen=True, config=CONFIG)(cls)
        validate = cls.__init__
        names = [f.name for f in dataclasses.fields(cls)]

        @functools.wraps(validate)
        def __init__(self, *args: Any, **kwargs: Any) -> None:  # noqa: N807 - the constructor
            try:
                validate(self, *args, **kwargs)
            except ValidationError as error:
                raise _message(cls, prefix, error, {**dict(zip(names, args, strict=False)), **kwargs}) from None

        cls.__init__ = __init__
        return cls

    return wrap


__all__ = ["CONFIG", "Count", "Positive", "Rule", "options_class"]
