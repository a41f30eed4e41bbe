"""The API reference is rendered from the OpenAPI schema, without a server."""

from backend.openapi_docs import main, openapi_schema, render_markdown


def test_every_operation_and_schema_is_in_the_reference():
    schema = openapi_schema()
    markdown = render_markdown(schema)
    for path, operations in schema["paths"].items():
        for method in operations:
            assert f"### {method.upper()} `{path}`" in markdown
    for name in schema["components"]["schemas"]:
        assert f"### {name}\n" in markdown
    assert "| `episodes` | integer | no | Deterministic episodes to run. ≥ 1, ≤ 1000, default `100` |" in markdown


def test_the_markdown_shows_angle_brackets_and_keeps_table_rows_on_one_line():
    markdown = render_markdown(openapi_schema())
    assert "'shipped:&lt;name&gt;'" in markdown and "'shipped:<name>'" not in markdown
    rows = [line for line in markdown.splitlines() if line.startswith("|")]
    assert rows and all(line.endswith("|") for line in rows)


def test_the_command_writes_a_file(tmp_path):
    out = tmp_path / "api.md"
    assert main([str(out)]) == 0
    assert out.read_text().startswith("# API reference\n")
