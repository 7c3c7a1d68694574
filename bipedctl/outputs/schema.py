"""JSON Schema of ``metrics.json``, generated from the :class:`~bipedctl.outputs.summary.Summary`.

The shipped ``bipedctl/outputs/metrics.schema.json`` is :func:`metrics_schema`'s
output (a test keeps them equal); regenerate it after changing a record with::

    python -m bipedctl.outputs.schema > bipedctl/outputs/metrics.schema.json

Types map as: ``bool`` → boolean, ``int`` → integer, ``float`` → number, ``str`` →
string, ``X | None`` → X or null, ``tuple[X, ...]`` → array of X, ``dict[str, X]``
→ object of X, ``Literal[...]`` → enum, a record → an object with exactly its
fields, all required; ``Annotated[X, Bounds(...)]`` bounds a number. Each
field's description is its line under ``Attributes:`` in the record's docstring.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
import types
import typing
from typing import Any, get_args, get_origin, get_type_hints

from bipedctl.outputs.summary import Bounds, Summary

_SCALARS = {bool: "boolean", int: "integer", float: "number", str: "string"}


def metrics_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a ``metrics.json``."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "bipedctl metrics.json",
        "description": (
            "What bipedctl.outputs.metrics.summarize returns, as written by bipedctl run."
            " Strict JSON (RFC 8259): a missing, undefined or infinite value is null, never"
            " NaN or Infinity. Units: docs/simulation.md. Generated from"
            " bipedctl.outputs.summary.Summary (python -m bipedctl.outputs.schema)."
        ),
        **_record(Summary),
    }


def _record(cls: type) -> dict[str, Any]:
    hints = get_type_hints(cls, include_extras=True)
    notes = _attribute_docs(cls)
    properties = {}
    for field in dataclasses.fields(cls):
        schema = _type(hints[field.name])
        if field.name in notes:
            schema = {"description": notes[field.name], **schema}
        properties[field.name] = schema
    return {
        "type": "object",
        "additionalProperties": False,
        "required": [field.name for field in dataclasses.fields(cls)],
        "properties": properties,
    }


def _type(tp: Any) -> dict[str, Any]:
    origin, args = get_origin(tp), get_args(tp)
    if origin is typing.Annotated:
        bounds = next(a for a in args[1:] if isinstance(a, Bounds))
        limits = {"minimum": bounds.minimum}
        if bounds.maximum is not None:
            limits["maximum"] = bounds.maximum
        return {**_type(args[0]), **limits}
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        (single,) = inner
        schema = _type(single)
        if set(schema) == {"type"} and isinstance(schema["type"], str):
            return {"type": [schema["type"], "null"]}
        return {"oneOf": [schema, {"type": "null"}]}
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return _record(tp)
    if origin is typing.Literal:
        return {"enum": list(args)}
    if origin is tuple:
        (item,) = [a for a in args if a is not Ellipsis]
        return {"type": "array", "items": _type(item)}
    if origin is dict:
        return {"type": "object", "additionalProperties": _type(args[1])}
    if tp in _SCALARS:
        return {"type": _SCALARS[tp]}
    raise TypeError(f"no JSON Schema for {tp!r}")  # pragma: no cover - a record's new type


def _attribute_docs(cls: type) -> dict[str, str]:
    """``name: text`` of the ``Attributes:`` section of ``cls``'s docstring, lines joined."""
    doc = (inspect.getdoc(cls) or "").split("Attributes:", 1)
    if len(doc) < 2:
        return {}
    notes: dict[str, str] = {}
    name = None
    for line in doc[1].splitlines():
        match = re.match(r"\s{4}(\w+): (.*)", line)
        if match:
            name, text = match.groups()
            notes[name] = text.strip()
        elif name and line.strip():
            notes[name] += " " + line.strip()
    return notes


def main() -> None:
    """Print the schema (the shipped file's content)."""
    print(json.dumps(metrics_schema(), indent=2, ensure_ascii=False))


if __name__ == "__main__":
    main()
