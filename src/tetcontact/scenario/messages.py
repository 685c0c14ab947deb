"""The one place where a pydantic ``ValidationError`` becomes tetcontact's one-line
:class:`~tetcontact.errors.InputError` ``<what is wrong> (<file>, <key>)``.

The key is the error's location written as the user wrote it (``source.boundary[0].velocity.x``):
union tags (:func:`tagged`) are left out, a :class:`KeyedError` raised by a validator adds
its own sub-key, and a location moved by a translation (``[run]`` options given to each
``[[contact]]`` pair) is mapped back through ``alias``. Unknown keys and unknown choices get
a "did you mean" from the schema at that location.
"""

from __future__ import annotations

import difflib
import re
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any

from pydantic import BaseModel, Tag, ValidationError

from tetcontact.errors import InputError

__all__ = ["KeyedError", "choice_message", "input_error", "refuse_key", "tagged", "type_name"]

#: union tag -> the model it selects (tags appear in pydantic's locations; not in keys)
_TAGS: dict[str, type[BaseModel]] = {}
#: (union tag, key) -> why that key is refused in the tagged model (instead of "unknown")
_REFUSED: dict[tuple[str, str], str] = {}

Loc = tuple[str | int, ...]


class KeyedError(ValueError):
    """A validator's error at ``key``, a location below the validated object
    (``("snapshots", 1)`` inside ``[run]``); ``()`` is the object itself."""

    def __init__(self, message: str, key: Loc = ()):
        super().__init__(message)
        self.key = tuple(key)


def tagged(model: type[BaseModel], tag: str) -> Any:
    """``model`` as the variant ``tag`` of a discriminated union (registered here so that
    the tag is dropped from keys and names the model for "did you mean")."""
    _TAGS[tag] = model
    return typing.Annotated[model, Tag(tag)]


def refuse_key(tag: str, key: str, why: str) -> None:
    """Say ``why`` when ``key`` is given to the variant ``tag`` (rather than "unknown key")."""
    _REFUSED[(tag, key)] = why


def type_name(value: Any) -> str:
    """``value``'s TOML type in words (``"an integer"``, ``"a table"``)."""
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        return "a boolean"
    for kind, words in ((int, "an integer"), (float, "a number"), (str, "a string"),
                        (list | tuple, "an array"), (Mapping, "a table")):
        if isinstance(value, kind):
            return words
    return type(value).__name__


def short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def choice_message(value: Any, choices: Sequence[str]) -> str:
    """An unknown choice, with the closest one and the list."""
    if not isinstance(value, str):
        return f"expected a string, got {type_name(value)}"
    close = difflib.get_close_matches(value, choices, n=1, cutoff=0.5)
    hint = f"did you mean '{close[0]}'? " if close else ""
    return f"unknown value {short(value)}; {hint}expected one of {', '.join(choices)}"


def _printable(text: str) -> str:
    """One line: control characters (from quoted TOML keys or strings) escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _key(loc: Loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out


def _type_at(root: Any, loc: Loc) -> Any:
    """The declared type of the value at ``loc`` (a location with its tags), or None."""
    t: Any = root
    for part in loc:
        if isinstance(part, str) and part in _TAGS:
            t = _TAGS[part]
            continue
        t = _step(t, part)
        if t is None:
            return None
    return t


def _model_at(root: Any, loc: Loc) -> type[BaseModel] | None:
    """The model whose table is at ``loc``, or None."""
    return _only_model(_type_at(root, loc))


def _is_table(t: Any) -> bool:
    """Whether ``t`` is a model, or a union of models."""
    t = _strip(t)
    if typing.get_origin(t) in (typing.Union, types.UnionType):
        return any(_is_table(a) for a in _args(t))
    return isinstance(t, type) and issubclass(t, BaseModel)


def _args(t: Any) -> tuple:
    return typing.get_args(t)


def _strip(t: Any) -> Any:
    while typing.get_origin(t) is typing.Annotated:
        t = _args(t)[0]
    return t


def _step(t: Any, part: str | int) -> Any:
    t = _strip(t)
    origin = typing.get_origin(t)
    if origin in (typing.Union, types.UnionType):
        for a in _args(t):
            s = _step(a, part)
            if s is not None:
                return s
        return None
    if isinstance(part, int):
        return _args(t)[0] if origin in (list, tuple) and _args(t) else None
    if isinstance(t, type) and issubclass(t, BaseModel) and part in t.model_fields:
        return t.model_fields[part].annotation
    return None


def _only_model(t: Any) -> type[BaseModel] | None:
    t = _strip(t)
    if isinstance(t, type) and issubclass(t, BaseModel):
        return t
    if typing.get_origin(t) in (typing.Union, types.UnionType):
        found = [m for m in map(_only_model, _args(t)) if m is not None]
        return found[0] if len(found) == 1 else None
    return None


def _file_hint(value: Any, ctx: dict) -> str:
    """For a string where a table that may name a file is expected (``mesh = "a.msh"``):
    the table to write instead."""
    if isinstance(value, str) and "'file'" in str(ctx.get("missing", "")):
        return f"; a mesh file is written {{ file = \"{value}\" }}"
    return ""


def _first(errors: list[dict]) -> dict:
    """The error to report: the outermost table's first, and in a table an unknown key
    before the rest (a misspelt key is why a required one is missing)."""
    def rank(item: tuple[int, dict]) -> tuple[int, bool, int]:
        i, e = item
        depth = sum(1 for p in e["loc"] if not (isinstance(p, str) and p in _TAGS))
        return depth, e["type"] not in ("extra_forbidden", "invalid_key"), i
    return min(enumerate(errors), key=rank)[1]


def _message(e: dict, root: Any, loc: Loc) -> tuple[str, Loc]:
    """The error's text and its location (tags still in) for the key."""
    kind, value, ctx = e["type"], e.get("input"), e.get("ctx") or {}
    if kind == "value_error" and isinstance(ctx.get("error"), KeyedError):
        return str(ctx["error"]), loc + ctx["error"].key
    if kind == "value_error":
        return str(ctx.get("error", e["msg"])), loc
    if kind == "invalid_key":
        # a key, not an index: written run.5
        return (f"keys must be strings, got {short(value)} ({type(value).__name__})",
                loc[:-1] + (str(loc[-1]),))
    if kind == "extra_forbidden":
        key = str(loc[-1])
        for part in reversed(loc[:-1]):
            if (part, key) in _REFUSED:
                return _REFUSED[(part, key)], loc
        model = _model_at(root, loc[:-1])
        # and the keys a translation moved out of this table before validation
        allowed = (*model.model_fields, *getattr(model, "moved_keys", ())) if model else ()
        close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.5)
        hint = (f"; did you mean '{close[0]}'?" if close
                else f"; valid keys: {', '.join(allowed)}" if allowed else "")
        return f"unknown key '{key}'{hint}", loc
    if kind == "missing":
        return f"missing required key '{loc[-1]}'", loc
    if kind == "tag":  # a discriminated union whose tag key is missing or unknown
        key, choices = ctx["key"], ctx["choices"].split(",")
        if not isinstance(value, Mapping):  # e.g. mesh = "part.msh": say what the table holds
            return f"expected a table, got {type_name(value)}{_file_hint(value, ctx)}", loc
        if key not in value:
            return f"missing required key '{key}'{ctx.get('missing', '')}", loc + (key,)
        return choice_message(value[key], choices), loc + (key,)
    if kind == "literal_error":
        return choice_message(value, re.findall(r"'([^']*)'", ctx.get("expected", ""))), loc
    if kind in ("list_type", "too_short") and _is_table(_step(_type_at(root, loc), 0)):
        header = ".".join(p for p in loc if isinstance(p, str) and p not in _TAGS)
        return f"expected an array of tables ([[{header}]]), got {type_name(value)}", loc
    if kind == "list_type":  # an array of what the field's description says
        parent = _model_at(root, loc[:-1])
        field = parent.model_fields.get(str(loc[-1])) if parent else None
        if field is not None and field.description:
            return f"expected an array of {field.description}, got {type_name(value)}", loc
    words = {"model_type": "a table", "model_attributes_type": "a table", "dict_type": "a table",
             "list_type": "an array", "tuple_type": "an array", "string_type": "a string",
             "bool_type": "true or false", "int_type": "an integer", "float_type": "a number"}
    if kind in words:
        return f"expected {words[kind]}, got {type_name(value)}", loc
    bounds = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="),
              "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}
    if kind in bounds:
        name, op = bounds[kind]
        return f"must be {op} {ctx[name]}, got {value}", loc
    if kind in ("too_short", "too_long") and isinstance(value, list) and not value:
        return "expected a non-empty array, got an empty one", loc
    return e["msg"], loc  # a custom error's message is already ours


def input_error(exc: ValidationError, file: str, root: Any,
                alias: Mapping[Loc, Loc] | None = None) -> InputError:
    """The first error of ``exc`` (an unknown key before anything else) as one line.

    Args:
        exc: Raised by validating the document against ``root`` (a model or a union).
        file: The scenario file's name, said in every message.
        root: The type the document was validated as (for the allowed keys).
        alias: Locations moved before validation, mapped to where the user wrote them
            (the longest matching prefix applies).
    """
    e = _first(exc.errors(include_url=False))
    what, loc = _message(e, root, tuple(e["loc"]))
    loc = tuple(p for p in loc if not (isinstance(p, str) and p in _TAGS))
    for n in range(len(loc), 0, -1):
        if alias and loc[:n] in alias:
            loc = alias[loc[:n]] + loc[n:]
            break
    where = f"{file}, {_printable(_key(loc))}" if loc else file
    return InputError(f"{_printable(what)} ({where})")
