"""JSON Schema of a config dataclass, derived from its fields: types, defaults, declared ranges
(:mod:`sim.bounds`) and the one-line docstring under each field.

The platform describes each task's parameters with it (``python -m sim.tasks``), so that the API's
validation and the web form are derived from the task's config and never written again.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import itertools
import textwrap
import types
import typing
from typing import Any

from sim.bounds import field_range


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """Each field's docstring (the string literal right under it in the class body), first paragraph only."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    body = ast.parse(source).body[0]
    assert isinstance(body, ast.ClassDef)
    docs: dict[str, str] = {}
    statements = body.body
    for statement, following in itertools.pairwise(statements):
        if (
            isinstance(statement, ast.AnnAssign)
            and isinstance(statement.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            paragraph = inspect.cleandoc(following.value.value).split("\n\n")[0]
            docs[statement.target.id] = " ".join(paragraph.split())
    return docs


def _type_schema(annotation: Any) -> dict[str, Any]:
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return {"enum": list(typing.get_args(annotation))}
    if origin in (typing.Union, types.UnionType):
        options = [option for option in typing.get_args(annotation) if option is not type(None)]
        schema = _type_schema(options[0]) if len(options) == 1 else {"anyOf": [_type_schema(o) for o in options]}
        return {"anyOf": [schema, {"type": "null"}]}
    if origin is tuple:
        items = typing.get_args(annotation)
        if len(items) == 2 and items[1] is Ellipsis:
            return {"type": "array", "items": _type_schema(items[0])}
        return {"type": "array", "items": _type_schema(items[0]), "minItems": len(items), "maxItems": len(items)}
    simple = {bool: "boolean", int: "integer", float: "number", str: "string"}
    if annotation in simple:
        return {"type": simple[annotation]}
    raise TypeError(f"no JSON Schema for {annotation!r}")


def _plain(value: Any) -> Any:
    return [_plain(item) for item in value] if isinstance(value, tuple | list) else value


def field_schema(cls: type, field: dataclasses.Field) -> dict[str, Any]:
    """The JSON Schema of one field of ``cls``: type, default, range and description."""
    schema = _type_schema(typing.get_type_hints(cls)[field.name])
    allowed = field_range(field)
    if allowed is not None:
        bounds = {"exclusiveMinimum" if allowed.low_open else "minimum": allowed.low, "maximum": allowed.high}
        # A range bounds each item of a tuple field.
        (schema["items"] if schema.get("type") == "array" else schema).update(bounds)
    if field.default is not dataclasses.MISSING:
        schema["default"] = _plain(field.default)
    doc = field_docs(cls).get(field.name)
    if doc:
        schema["description"] = doc
    return schema


def config_schema(cls: type, names: typing.Iterable[str] | None = None) -> dict[str, Any]:
    """A JSON Schema object of the dataclass ``cls`` (only the fields ``names``, if given); no field is
    required and no other key is allowed."""
    wanted = None if names is None else set(names)
    fields = [field for field in dataclasses.fields(cls) if wanted is None or field.name in wanted]
    if wanted is not None and len(fields) != len(wanted):
        unknown = wanted - {field.name for field in fields}
        raise ValueError(f"{cls.__name__} has no field(s) {sorted(unknown)}")
    return {
        "type": "object",
        "title": cls.__name__,
        "description": " ".join(inspect.cleandoc(cls.__doc__ or "").split("\n\n")[0].split()),
        "properties": {field.name: field_schema(cls, field) for field in fields},
        "additionalProperties": False,
    }
