"""Strict construction of frozen configuration dataclasses from TOML tables.

One mechanism serves every configuration file (robot specs, scenarios): a frozen
dataclass declares the schema through its type hints, and :func:`from_mapping`
builds it from a parsed TOML table, rejecting unknown keys, missing required keys
and values of the wrong type with an error that names the dotted key.

Supported field types: ``bool``, ``int``, ``float`` (an integer is accepted),
``str``, ``tuple[float, ...]`` / ``tuple[X, Y]``, ``dict[str, X]``, ``X | None``,
``Literal[...]``, nested frozen dataclasses (``tuple[Dataclass, ...]`` for arrays
of tables) and ``Any`` (passed through, for tables validated elsewhere).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

from bipedctl.errors import BipedctlError

T = TypeVar("T")


def read_toml(path: Path, error: type[BipedctlError]) -> dict[str, Any]:
    """Parse a TOML file, turning syntax errors into ``error`` naming the file."""
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})", "fix the syntax at that line") from exc


def named_file(
    name_or_path: str | Path, shipped: dict[str, Path], kind: str, error: type[BipedctlError]
) -> Path:
    """The file of a shipped ``kind`` (scenario, sweep ...) by name, or a path to one.

    Raises:
        error: Neither a shipped name nor an existing file (the message lists the names).
    """
    text = str(name_or_path)
    if text in shipped:
        return shipped[text]
    path = Path(text)
    if not path.is_file():
        raise error(
            f"'{text}' is neither a shipped {kind} nor a file",
            f"use one of: {', '.join(shipped)}, or the path of a {kind} TOML",
        )
    return path


def from_mapping(
    cls: type[T], data: Any, where: str, error: type[BipedctlError], source: str = ""
) -> T:
    """Build the frozen dataclass ``cls`` from the mapping ``data``.

    Args:
        cls: A dataclass type whose fields are the allowed keys.
        data: The parsed TOML table.
        where: Dotted name of this table, used in messages ("" for the top level).
        error: The BipedctlError subclass to raise.
        source: File name prefixed to messages.

    Returns:
        The dataclass instance.

    Raises:
        error: On an unknown key, a missing required key or a value of the wrong type.
    """
    prefix = f"{source}: " if source else ""
    if not isinstance(data, dict):
        raise error(
            f"{prefix}'{where}' must be a table, got {type(data).__name__}",
            f"write it as a [{where}] table of key = value lines",
        )
    hints, fields = _schema(cls)  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise error(
            f"{prefix}unknown key '{_join(where, unknown[0])}'",
            f"allowed keys in '{where or 'top level'}' are: {', '.join(sorted(fields))}",
        )
    values: dict[str, Any] = {}
    for name, field in fields.items():
        key = _join(where, name)
        if name not in data:
            no_default = (
                field.default is dataclasses.MISSING
                and field.default_factory is dataclasses.MISSING
            )
            if no_default:
                raise error(f"{prefix}missing required key '{key}'", f"add '{name} = ...'")
            continue
        values[name] = _convert(hints[name], data[name], key, error, prefix)
    return cls(**values)


@functools.cache
def _schema(cls: type) -> tuple[dict[str, Any], dict[str, dataclasses.Field[Any]]]:
    """A dataclass's resolved type hints and fields (resolving hints is the slow part)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    return get_type_hints(cls), fields


def _join(where: str, name: str) -> str:
    return f"{where}.{name}" if where else name


def _convert(tp: Any, value: Any, key: str, error: type[BipedctlError], prefix: str) -> Any:
    if tp is Any:
        return value
    origin = get_origin(tp)
    args = get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:  # JSON's null (TOML has none)
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _convert(inner[0], value, key, error, prefix)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return from_mapping(tp, value, key, error, prefix.removesuffix(": "))
    if origin is Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise error(f"{prefix}'{key}' = {value!r} is not allowed", f"use one of {choices}")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise error(
                f"{prefix}'{key}' must be an array, got {type(value).__name__}",
                f"write it as {key.rsplit('.', 1)[-1]} = [..]",
            )
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(
                _convert(args[0], v, f"{key}[{i}]", error, prefix) for i, v in enumerate(value)
            )
        if len(value) != len(args):
            raise error(
                f"{prefix}'{key}' must have {len(args)} entries, got {len(value)}",
                f"give exactly {len(args)} values",
            )
        return tuple(
            _convert(a, v, f"{key}[{i}]", error, prefix)
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if origin is dict:
        if not isinstance(value, dict):
            raise error(
                f"{prefix}'{key}' must be a table, got {type(value).__name__}",
                f"write it as a [{key}] table",
            )
        return {k: _convert(args[1], v, f"{key}.{k}", error, prefix) for k, v in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise error(
                f"{prefix}'{key}' must be a number, got {value!r}",
                "write a plain number, e.g. 0.2 (no quotes)",
            )
        return float(value)
    if tp is bool or tp is int or tp is str:
        ok = isinstance(value, tp) and not (tp is int and isinstance(value, bool))
        if not ok:
            raise error(
                f"{prefix}'{key}' must be of type {tp.__name__}, got {value!r}",
                {
                    "bool": "write true or false",
                    "int": "write a whole number",
                    "str": 'write a quoted string, e.g. "name"',
                }[tp.__name__],
            )
        return value
    raise TypeError(f"config field type {tp!r} of '{key}' is not supported")  # pragma: no cover


def to_toml(instance: Any, header: str = "") -> str:
    """The TOML text of a frozen config dataclass: :func:`from_mapping` reads it back equal.

    Fields set to None are left out (None means "the default rule"); nested
    dataclasses become tables, tuples of dataclasses arrays of tables, tuples
    arrays. Floats are written with ``repr`` (the shortest text that reads back as
    the same double), so a value survives the round trip bit for bit.

    Args:
        instance: A dataclass instance built by :func:`from_mapping` or by code.
        header: Comment lines written first (each prefixed with ``# ``).
    """
    return mapping_toml(to_mapping(instance), header)


def mapping_toml(table: dict[str, Any], header: str = "") -> str:
    """TOML text of a mapping as ``tomllib`` parses it (the writer behind :func:`to_toml`)."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    _write_table(lines, "", table, array=False)
    return "\n".join(lines).lstrip("\n") + "\n"


def to_mapping(instance: Any) -> Any:
    """A config dataclass as the plain tables and lists :func:`from_mapping` reads back.

    Tuples become lists; fields set to None are left out (None means "the default
    rule", which an absent key gives too).
    """
    if dataclasses.is_dataclass(instance) and not isinstance(instance, type):
        values = {f.name: getattr(instance, f.name) for f in dataclasses.fields(instance)}
        return {name: to_mapping(value) for name, value in values.items() if value is not None}
    if isinstance(instance, tuple | list):
        return [to_mapping(x) for x in instance]
    if isinstance(instance, dict):
        return {key: to_mapping(value) for key, value in instance.items()}
    return instance


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(x, dict) for x in value)


def _write_table(lines: list[str], where: str, table: dict[str, Any], *, array: bool) -> None:
    scalars = {k: v for k, v in table.items()
               if v is not None and not isinstance(v, dict) and not _is_table_array(v)}  # fmt: skip
    if where:
        lines += ["", f"[[{where}]]" if array else f"[{where}]"]
    lines += [f"{_key(k)} = {_value(v)}" for k, v in scalars.items()]
    for key, value in table.items():
        name = _join(where, _key(key))
        if isinstance(value, dict):
            _write_table(lines, name, value, array=False)
        elif _is_table_array(value):
            for item in value:
                _write_table(lines, name, item, array=True)


def _key(key: str) -> str:
    bare = key and all(c.isalnum() or c in "-_" for c in key) and key.isascii()
    return key if bare else json.dumps(key, ensure_ascii=False)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if value == value else "nan"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_value(x) for x in value) + "]"
    raise TypeError(f"cannot write {value!r} ({type(value).__name__}) as TOML")
