"""mkdocs hooks: the generated pages (the settings and command-line references from quadplan.reference, one
API page per subpackage for mkdocstrings) are written into the site when it is built, never committed."""

from __future__ import annotations

import pkgutil
from pathlib import Path

from mkdocs.structure.files import File

import quadplan
from quadplan.reference import cli_markdown, settings_markdown, sources

API_GROUPS = {"": "The top-level modules", "world": "Worlds, robots, geometry and the free space",
              "planning": "Planning", "trajectory": "Trajectories", "flight": "Flight", "bench": "Benchmarks",
              "viz": "Figures and animations", "cli": "The command line"}


def api_pages() -> dict[str, str]:
    """{docs path: Markdown} of the API reference: per subpackage, a `::: module` block for each of its public
    modules (found by walking the package, so a new module is documented without a list to edit)."""
    root = Path(quadplan.__file__).parent
    groups: dict[str, list[str]] = {g: [] for g in API_GROUPS}
    for info in pkgutil.walk_packages([str(root)], "quadplan."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts[1:]) or info.name.startswith("quadplan.examples"):
            continue
        group = parts[1] if len(parts) > 2 or info.ispkg else ""
        groups.setdefault(group, []).append(info.name)
    pages = {}
    for group, modules in groups.items():
        title = API_GROUPS.get(group, group)
        name = f"quadplan.{group}" if group else "quadplan"
        body = [f"# {title}", "", f"The API of `{name}`, from its docstrings.", ""]
        if not group:
            body += ["::: quadplan", "    options:", "      members: false", ""]
        for m in sorted(modules):
            body += [f"::: {m}", ""]
        pages[f"api/{group or 'quadplan'}.md"] = "\n".join(body)
    return pages


def on_files(files, config):
    """Add the generated pages to the site's files."""
    src = sources()
    pages = {"reference/settings.md": settings_markdown(src=src), "reference/cli.md": cli_markdown(src=src),
             **api_pages()}
    for path, text in pages.items():
        files.append(File.generated(config, path, content=text))
    return files
