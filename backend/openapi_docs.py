"""The API reference as Markdown, rendered from the app's OpenAPI schema without starting a server.

The documentation's build renders it into the site (``docs/hooks.py``); ``python -m backend.openapi_docs [FILE]``
writes it to a file or standard output.
"""

from __future__ import annotations

import sys
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

from backend.app import create_app
from core.settings import Settings

METHODS = ("get", "post", "put", "patch", "delete")


def openapi_schema() -> dict[str, Any]:
    """The schema the API serves at /openapi.json, from an app built on a throwaway data folder."""
    with tempfile.TemporaryDirectory() as data_dir:
        return create_app(Settings(simuser_data_dir=Path(data_dir))).openapi()


def _text(text: Any) -> str:
    """Text on one line, its angle brackets shown rather than read as HTML (outside code spans)."""
    parts = " ".join(str(text).split()).split("`")
    return "`".join(part if i % 2 else part.replace("<", "&lt;").replace(">", "&gt;") for i, part in enumerate(parts))


def _cell(text: Any) -> str:
    """Text that stays inside one Markdown table cell."""
    return _text(text).replace("|", "\\|")


def _anchor(name: str) -> str:
    return name.lower()


def _type(schema: dict[str, Any]) -> str:
    """A schema in a few words, with links to the named ones."""
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        return f"[{name}](#{_anchor(name)})"
    for combined in ("anyOf", "oneOf", "allOf"):
        if combined in schema:
            options = [_type(option) for option in schema[combined] if option.get("type") != "null"]
            nullable = any(option.get("type") == "null" for option in schema[combined])
            return " or ".join(options) + (" or null" if nullable else "")
    if "enum" in schema:
        return "one of " + ", ".join(f"`{value}`" for value in schema["enum"])
    if "const" in schema:
        return f"`{schema['const']}`"
    kind = schema.get("type", "any")
    if kind == "array":
        items = schema.get("items")
        return f"array of {_type(items)}" if items else "array"
    if kind == "object" and "additionalProperties" in schema and isinstance(schema["additionalProperties"], dict):
        return f"object of {_type(schema['additionalProperties'])}"
    return f"{kind} ({schema['format']})" if "format" in schema else str(kind)


def _constraints(schema: dict[str, Any]) -> str:
    words = []
    for key, word in (
        ("minimum", "≥"),
        ("exclusiveMinimum", ">"),
        ("maximum", "≤"),
        ("exclusiveMaximum", "<"),
        ("minLength", "length ≥"),
        ("maxLength", "length ≤"),
        ("minItems", "items ≥"),
        ("maxItems", "items ≤"),
    ):
        if key in schema:
            value = schema[key]
            words.append(f"{word} {int(value) if isinstance(value, float) and value.is_integer() else value}")
    if "pattern" in schema:
        words.append(f"pattern `{schema['pattern']}`")
    if "default" in schema:
        words.append(f"default `{schema['default']}`")
    return ", ".join(words)


def _operation(method: str, path: str, operation: dict[str, Any]) -> list[str]:
    summary = f"**{operation.get('summary', '')}.** {_text(operation.get('description', ''))}"
    lines = [f"### {method.upper()} `{path}`", "", summary]
    if operation.get("security"):
        lines += ["", "Needs a bearer token."]
    parameters = operation.get("parameters", [])
    if parameters:
        lines += ["", "| parameter | in | type | required | description |", "|---|---|---|---|---|"]
        for parameter in parameters:
            schema = parameter.get("schema", {})
            notes = " ".join(filter(None, [parameter.get("description", ""), _constraints(schema)]))
            lines.append(
                f"| `{parameter['name']}` | {parameter['in']} | {_cell(_type(schema))} | "
                f"{'yes' if parameter.get('required') else 'no'} | {_cell(notes)} |"
            )
    body = operation.get("requestBody")
    if body:
        lines += [""]
        for content_type, content in body.get("content", {}).items():
            schema = content.get("schema", {})
            description = schema.get("description", "")
            lines.append(f"Body ({content_type}): {_type(schema)}. {_text(description)}".rstrip())
    lines += ["", "| status | meaning | body |", "|---|---|---|"]
    for status, response in operation.get("responses", {}).items():
        schemas = [content["schema"] for content in response.get("content", {}).values() if "schema" in content]
        body_type = _type(schemas[0]) if schemas and schemas[0] else ""
        lines.append(f"| {status} | {_cell(response.get('description', ''))} | {_cell(body_type)} |")
    return [*lines, ""]


def _component(name: str, schema: dict[str, Any]) -> list[str]:
    lines = [f"### {name}", ""]
    if schema.get("description"):
        lines += [_cell(schema["description"]), ""]
    if "enum" in schema:
        return [*lines, _type(schema), ""]
    properties = schema.get("properties", {})
    if not properties:
        return [*lines, f"Type: {_type(schema)}.", ""]
    required = set(schema.get("required", []))
    lines += ["| field | type | required | description |", "|---|---|---|---|"]
    for field, field_schema in properties.items():
        notes = " ".join(filter(None, [field_schema.get("description", ""), _constraints(field_schema)]))
        lines.append(
            f"| `{field}` | {_cell(_type(field_schema))} | {'yes' if field in required else 'no'} | {_cell(notes)} |"
        )
    if schema.get("additionalProperties") is False:
        lines += ["", "Other fields are refused."]
    return [*lines, ""]


def render_markdown(schema: dict[str, Any]) -> str:
    """The API reference: every operation grouped by tag, then every named schema."""
    info = schema["info"]
    lines = [
        "# API reference",
        "",
        f"{info.get('summary', info['title'])} API version {info['version']}, OpenAPI {schema['openapi']}. "
        "Generated from the schema the API serves at `/openapi.json`; the [API guide](../guide/api.md) "
        "shows it in use.",
        "",
    ]
    for name, scheme in schema.get("components", {}).get("securitySchemes", {}).items():
        kind = scheme.get("scheme", scheme["type"])
        lines += [f"Authentication ({name}): {kind}. {_text(scheme.get('description', ''))}", ""]
    by_tag: dict[str, list[tuple[str, str, dict[str, Any]]]] = defaultdict(list)
    for path, operations in schema["paths"].items():
        for method in METHODS:
            if method in operations:
                operation = operations[method]
                by_tag[(operation.get("tags") or ["other"])[0]].append((method, path, operation))
    for tag, operations in by_tag.items():
        lines += [f"## {tag.capitalize()}", ""]
        for method, path, operation in operations:
            lines += _operation(method, path, operation)
    lines += ["## Schemas", ""]
    for name, component in sorted(schema.get("components", {}).get("schemas", {}).items()):
        lines += _component(name, component)
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    markdown = render_markdown(openapi_schema())
    if args:
        Path(args[0]).write_text(markdown)
    else:
        sys.stdout.write(markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
