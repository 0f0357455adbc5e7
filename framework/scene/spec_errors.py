"""Refusal messages of the specs: one line per offending field, named by its path in the input.

pydantic reports where validation failed as a location tuple that also holds the labels of
union members (``potentials.0.generalized_entropic.kn``). :func:`error_lines` turns it into
the path a user writes (``potentials[0].kn``), says what was expected and what was given, and
for an unknown field or kind names the closest valid one (difflib): ``potentials[0].kN:
unknown field; did you mean 'kn'?``.
"""
from __future__ import annotations

import difflib
import math
import re
import types
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

_RANGE = {"greater_than": ("greater than", "gt"), "greater_than_equal": ("greater than or equal to", "ge"),
          "less_than": ("less than", "lt"), "less_than_equal": ("less than or equal to", "le")}
_EXPECT = {"float_type": "a number", "float_parsing": "a number", "int_type": "an integer",
           "int_from_float": "an integer", "string_type": "a string", "bool_type": "true or false",
           "list_type": "a list", "dict_type": "a table", "model_type": "a table", "model_attributes_type": "a table",
           "none_required": "none", "tuple_type": "a list"}
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")


def show(value: Any) -> str:
    """A short description of a value given in a spec."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list | tuple):
        return "a list"
    if value is None:
        return "none"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def path_text(parts) -> str:
    """``('potentials', 0, 'kn')`` -> ``potentials[0].kn``; keys that are not names are quoted."""
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        elif _IDENT.match(str(p)):
            out += f".{p}" if out else str(p)
        else:
            out += f"[{str(p)!r}]"
    return out


def closest(name: str, valid) -> str:
    """'; did you mean 'x'?' for the closest of ``valid``, else the list of valid names."""
    valid = [str(v) for v in valid]
    best = difflib.get_close_matches(str(name), valid, n=1, cutoff=0.6)
    if not best:
        best = [v for v in valid if v.lower() == str(name).lower()]
    if best:
        return f"; did you mean {best[0]!r}?"
    return f"; valid: {', '.join(valid)}" if valid else ""


def _data_path(loc, data, missing: bool):
    """The input path of a pydantic loc, with the labels of union members dropped, and its value."""
    path, node = [], data
    for i, part in enumerate(loc):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
        elif missing and i == len(loc) - 1:
            node = None
        else:  # a union member's label
            continue
        path.append(part)
    return path, node


def _members(tp) -> list:
    while typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        out = []
        for a in typing.get_args(tp):
            out += _members(a)
        return out
    return [tp]


def _model_of(tp, node):
    """The model class an annotation resolves to for this input node (a union picks by ``kind``)."""
    models = [m for m in _members(tp) if isinstance(m, type) and issubclass(m, BaseModel)]
    if len(models) > 1 and isinstance(node, dict):
        models = [m for m in models if "kind" in m.model_fields and m.model_fields["kind"].default == node.get("kind")]
    return models[0] if len(models) == 1 else None


def _item_type(tp, part):
    for m in _members(tp):
        args = typing.get_args(m)
        origin = typing.get_origin(m)
        if origin is list and isinstance(part, int):
            return args[0]
        if origin is dict and isinstance(part, str):
            return args[1]
    return None


def type_at(root: type[BaseModel], data, path):
    """The annotation that validates the input node at ``path`` (None if none is found)."""
    tp, node = root, data
    for part in path:
        model = _model_of(tp, node)
        if model is not None and isinstance(part, str) and part in model.model_fields:
            tp = model.model_fields[part].annotation
        else:
            tp = _item_type(tp, part)
            if tp is None:
                return None
        node = node[part] if isinstance(node, dict | list) and part in (node if isinstance(node, dict) else
                                                                         range(len(node))) else None
    return tp


def model_at(root: type[BaseModel], data, path) -> type[BaseModel] | None:
    """The model that validates the input node at ``path`` (None if it is not a model)."""
    tp = type_at(root, data, path)
    return _model_of(tp, _value_at(data, path)) if tp is not None else None


def _kinds_at(root, data, path) -> list[str]:
    tp = type_at(root, data, path)
    return [m.model_fields["kind"].default for m in _members(tp) if isinstance(m, type) and
            issubclass(m, BaseModel) and "kind" in m.model_fields] if tp is not None else []


def _reason(root, data, path) -> str:
    """A field's ``json_schema_extra["bounds_reason"]``: why its bounds are what they are."""
    model = model_at(root, data, path[:-1]) if path else None
    info = model.model_fields.get(path[-1]) if model is not None and isinstance(path[-1], str) else None
    extra = info.json_schema_extra if info is not None and isinstance(info.json_schema_extra, dict) else {}
    why = extra.get("bounds_reason")
    return why.format(value=show(_value_at(data, path))) if why else ""


def _value_at(data, path):
    for part in path:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _one(err: dict, value, root, data, path) -> str:
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind == "finite_number":
        return f"must be a finite number, got {value}"
    if kind in _RANGE:
        op, key = _RANGE[kind]
        bound = ctx.get(key)
        bound = f"{bound:g}" if isinstance(bound, float) else bound
        return _reason(root, data, path) or f"must be {op} {bound}, got {show(value)}"
    if kind == "extra_forbidden":
        model = model_at(root, data, path[:-1])
        valid = list(model.model_fields) if model is not None else []
        return "unknown field" + closest(path[-1], valid)
    if kind == "missing":
        return "required field missing"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        tags = _kinds_at(root, data, path[:-1])
        if kind == "union_tag_not_found":
            near = _value_at(data, path[:-1])
            near = difflib.get_close_matches("kind", [str(k) for k in near], n=1) if isinstance(near, dict) else []
            hint = f" ({near[0]!r}: a misspelling of 'kind'?)" if near else ""
            return f"missing; give one of {', '.join(tags)}{hint}"
        tag = value
        from rheosim.core.registry import failed_plugins

        broken = failed_plugins()
        hint = ("; plugins that failed to load (they may provide it): "
                + "; ".join(f"{n} ({w})" for n, w in broken.items())) if broken else ""
        return f"unknown kind {show(tag) if not isinstance(tag, str) else repr(tag)}" + closest(tag, tags) + hint
    if kind == "literal_error":
        options = re.findall(r"'([^']*)'", ctx.get("expected", ""))
        hint = closest(value, options) if isinstance(value, str) and options else ""
        hint = hint if "did you mean" in hint else ""
        return f"expected {ctx.get('expected')}, got {show(value)}{hint}"
    if kind in _EXPECT:
        tail = " (write numbers without quotes)" if isinstance(value, str) and kind.startswith(("float", "int")) else ""
        return f"expected {_EXPECT[kind]}, got {show(value)}{tail}"
    msg = err["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
    return msg


def _merge(errs: list[dict], value) -> dict:
    """One error for the members of a union that all refused the same value."""
    finite = [e for e in errs if e["type"] == "finite_number"]
    if finite:
        return finite[0]
    if isinstance(value, int | float) and not isinstance(value, bool):
        ranged = [e for e in errs if e["type"] in _RANGE]
        if ranged:
            return ranged[0]
    expected = []
    for e in errs:
        if e["type"] == "literal_error":
            expected.append((e.get("ctx") or {}).get("expected", ""))
        elif e["type"] in _EXPECT:
            expected.append(_EXPECT[e["type"]])
        elif e["type"] in _RANGE:
            op, key = _RANGE[e["type"]]
            bound = (e.get("ctx") or {}).get(key)
            expected.append(f"a number {op} {f'{bound:g}' if isinstance(bound, float) else bound}")
        else:
            return e
    words = list(dict.fromkeys(w for w in expected if w))
    hint = ""
    if isinstance(value, str):
        hint = closest(value, re.findall(r"'([^']*)'", " ".join(words)))
        hint = hint if "did you mean" in hint else ""
    return {"type": "union", "msg": f"expected {' or '.join(words)}, got {show(value)}{hint}"}


def error_lines(err: ValidationError, data, root: type[BaseModel]) -> list[tuple[tuple, str]]:
    """(input path, ``path: what is wrong``) per offending field."""
    groups: dict[tuple, list] = {}
    values: dict[tuple, Any] = {}
    for e in err.errors():
        path, value = _data_path(e["loc"], data, e["type"] == "missing")
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            path = path + ["kind"]
            value = value.get("kind") if isinstance(value, dict) else value
        elif e["type"] != "missing":
            value = e.get("input", value)
        if isinstance(value, float) and not math.isfinite(value):
            e = {**e, "type": "finite_number"}  # whatever refused it: NaN and inf get their own word
        key = tuple(path)
        groups.setdefault(key, []).append(e)
        values[key] = value
    lines = []
    for key, errs in groups.items():
        value = values[key]
        e = errs[0] if len(errs) == 1 else _merge(errs, value)
        where = path_text(key)
        text = _one(e, value, root, data, list(key)) if e["type"] != "union" else e["msg"]
        # the text names its field already (as a whole name: 'u' is not named by 'unknown field')
        named = re.search(rf"(?<![\w.]){re.escape(where)}(?![\w])", text) if where else None
        if not where or named:
            lines.append((key, text))
        else:
            lines.append((key, f"{where}: {text}"))
    return lines
