"""MkDocs hooks: pages made at build time from the sources they describe, so they never go stale.

- ``reference/api.md``: the API reference, rendered from the app's OpenAPI schema (no server is started);
- ``experiments/<date>.md``: the experiment logs, ``experiments/<date>/README.md`` beside their configs;
- ``experiments/index.md``: the list of those logs.
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def _first_paragraph(markdown: str) -> str:
    paragraphs = [block for block in markdown.split("\n\n") if block.strip() and not block.startswith("#")]
    return " ".join(paragraphs[0].split()) if paragraphs else ""


def on_files(files: Files, config: MkDocsConfig) -> Files:
    from backend.openapi_docs import openapi_schema, render_markdown

    files.append(File.generated(config, "reference/api.md", content=render_markdown(openapi_schema())))
    index = [
        "# Experiments",
        "",
        "Runs that are a record, by date: each folder of `experiments/` holds that day's run configs, each",
        "with its start user pinned, and this log. The configs of the shipped users are in `configs/`, their",
        "stages and figures in `sim/users/<name>/provenance.json` (see [Training](../guide/training.md)).",
        "",
    ]
    for log in sorted(EXPERIMENTS.glob("*/README.md"), reverse=True):
        date = log.parent.name
        configs = sorted(path.name for path in log.parent.glob("*.toml"))
        files.append(File.generated(config, f"experiments/{date}.md", abs_src_path=str(log)))
        index += [f"## [{date}]({date}.md)", "", _first_paragraph(log.read_text()), ""]
        index += [f"Configs: {', '.join(f'`{name}`' for name in configs)}.", ""]
    files.append(File.generated(config, "experiments/index.md", content="\n".join(index)))
    return files
