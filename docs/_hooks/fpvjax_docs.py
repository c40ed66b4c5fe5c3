"""mkdocs hooks of the fpvjax documentation (``hooks:`` in ``mkdocs.yml``).

- ``on_config``: drops navigation entries whose page does not exist (so the slots for
  pages other branches add never break ``mkdocs build --strict``) and fills the
  ``Examples`` section with one entry per ``notebooks/*.ipynb``.
- ``on_pre_build``: puts the executed notebooks into ``docs/examples/`` (git-ignored):
  the copies the test suite executed when they are fresh, otherwise it executes them
  here (quick settings), see ``notebooks.py``.
- ``on_page_markdown``: replaces each ``<!-- bench: NAME -->`` line by the table that
  ``bench_tables.TABLES[NAME]`` generates from ``benchmarks/results/*.json``, and each
  ``<!-- api: fpvjax.PACKAGE -->`` line by a mkdocstrings block listing the names the
  package's ``__init__.py`` re-exports (``from ._x import name as name``), so the API
  reference follows the public faces without a hand-kept list; and each inline
  ``{{ FILE:key/path:FORMAT }}`` by one number of a result file (``FILE`` is a name in
  ``benchmarks/results/`` or ``studies/NAME`` in ``calibrate/studies/results/``; list
  items by index; ``FORMAT`` a Python format spec such as ``.1f`` or ``.0%``).
"""

from __future__ import annotations

import ast
import logging
import os
import re
import shutil
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_tables  # noqa: E402
import notebooks  # noqa: E402

log = logging.getLogger("mkdocs.hooks.fpvjax")
RESULTS = notebooks.ROOT / "benchmarks" / "results"
EXAMPLES = "examples"
MARKER = re.compile(r"^<!-- bench: (\w+) -->$", re.MULTILINE)
VALUE = re.compile(r"(?<!`)\{\{ *([\w/]+):([^:}]+?)(?::([^}]*?))? *\}\}")
API_MARKER = re.compile(r"^<!-- api: ([\w.]+) -->$", re.MULTILINE)


def _title(path: Path) -> str:
    import nbformat

    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("# "):
                    return line[2:].strip()
    return path.stem.replace("_", " ")


def _prune(items, docs_dir: Path):
    """The nav without entries whose markdown page is absent (logged at info level)."""
    kept = []
    for item in items:
        title, target = next(iter(item.items())) if isinstance(item, dict) else (None, item)
        if isinstance(target, list):
            sub = _prune(target, docs_dir)
            if sub or title == "Examples":
                kept.append({title: sub})
            continue
        if isinstance(target, str) and target.endswith(".md") and "://" not in target and not (docs_dir / target).exists():
            log.info("nav: %s is not written yet, left out", target)
            continue
        kept.append(item)
    return kept


def on_config(config):
    docs_dir = Path(config["docs_dir"])
    nav = _prune(config["nav"] or [], docs_dir)
    for item in nav:
        if isinstance(item, dict) and "Examples" in item:
            item["Examples"] = [{_title(p): f"{EXAMPLES}/{p.name}"} for p in notebooks.notebooks()]
    config["nav"] = nav
    return config


def on_pre_build(config):
    target = Path(config["docs_dir"]) / EXAMPLES
    target.mkdir(exist_ok=True)
    for stale in target.glob("*.ipynb"):
        if not (notebooks.NOTEBOOK_DIR / stale.name).exists():
            stale.unlink()
    copies = {p: notebooks.fresh_copy(p) for p in notebooks.notebooks()}
    todo = [p for p, copy in copies.items() if copy is None]
    if todo and os.environ.get("FPVJAX_DOCS_EXECUTE", "1") == "0":
        for path in todo:
            log.warning("%s: no fresh executed copy and FPVJAX_DOCS_EXECUTE=0: rendered without outputs", path.name)
    elif todo:
        # Each notebook runs in its own kernel (a process), so threads run them side by side, one per core;
        # a failing assert cell raises here and fails the build.
        log.info("executing %s (quick settings) into %s", ", ".join(p.name for p in todo), notebooks.executed_dir())

        def run(path):
            with tempfile.TemporaryDirectory() as work:
                notebooks.execute(path, Path(work))

        with ThreadPoolExecutor(max_workers=max(1, min(len(todo), os.cpu_count() or 1))) as pool:
            for future in [pool.submit(run, p) for p in todo]:
                future.result()
        copies.update({p: notebooks.executed_dir() / p.name for p in todo})
    for path, copy in copies.items():
        copy = copy or path
        dest = target / path.name
        if not dest.exists() or dest.read_bytes() != copy.read_bytes():
            shutil.copyfile(copy, dest)


def public_names(package: str) -> list[str]:
    """Names ``package``'s ``__init__.py`` re-exports as ``name as name``, in source order, private ones left out."""
    init = notebooks.ROOT.joinpath(*package.split(".")) / "__init__.py"
    names = []
    for node in ast.parse(init.read_text()).body:
        if isinstance(node, ast.ImportFrom):
            names += [a.asname for a in node.names if a.asname == a.name and not a.name.startswith("_")]
    return list(dict.fromkeys(names))


def _api_block(match):
    package = match.group(1)
    members = public_names(package)
    return f"::: {package}\n    options:\n      members: [{', '.join(members)}]\n"


def result_value(name: str, path: str, spec: str | None):
    """One number (or string) of a result file, formatted."""
    if name.startswith("studies/"):
        file = notebooks.ROOT / "calibrate" / "studies" / "results" / f"{name.split('/', 1)[1]}.json"
    else:
        file = RESULTS / f"{name}.json"
    value = bench_tables.json.loads(file.read_text())
    for key in path.strip().split("/"):
        value = value[int(key)] if isinstance(value, list) else value[key]
    return format(value, spec.strip()) if spec else str(value)


def on_page_markdown(markdown, page, config, files):
    def table(match):
        name = match.group(1)
        if name not in bench_tables.TABLES:
            log.warning("%s: unknown benchmark table %r (known: %s)", page.file.src_uri, name, ", ".join(bench_tables.TABLES))
            return match.group(0)
        try:
            return bench_tables.TABLES[name](RESULTS)
        except (FileNotFoundError, KeyError, TypeError, ValueError) as err:
            log.warning("%s: benchmark table %r could not be generated: %r", page.file.src_uri, name, err)
            return f"*(table {name} unavailable: {err!r})*"

    def value(match):
        try:
            return result_value(*match.groups())
        except (FileNotFoundError, KeyError, IndexError, TypeError, ValueError) as err:
            log.warning("%s: %s could not be read: %r", page.file.src_uri, match.group(0), err)
            return match.group(0)

    return API_MARKER.sub(_api_block, VALUE.sub(value, MARKER.sub(table, markdown)))
