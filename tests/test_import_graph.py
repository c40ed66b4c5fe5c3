"""The modules of fpvjax import each other without cycles (every import statement counted, function-local ones too)."""

import ast
from pathlib import Path

import fpvjax

PACKAGE = Path(fpvjax.__file__).parent


def _modules(root: Path) -> dict[str, tuple[Path, bool]]:
    """Dotted name -> (file, is a package) for every module under ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def import_graph(root: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the package modules its import statements load (a ``from X import y`` of a submodule
    counts as an import of ``X.y``; imports of a module's own parent packages, which are always loaded
    before it, are not edges)."""
    modules = _modules(root)
    graph = {}
    for name, (path, is_package) in modules.items():
        package = name if is_package else name.rpartition(".")[0]
        ancestors = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                submodules = [f"{source}.{a.name}" for a in node.names if f"{source}.{a.name}" in modules]
                targets = submodules if len(submodules) == len(node.names) else [source, *submodules]
            else:
                continue
            edges.update(t for t in targets if t in modules and t != name and t not in ancestors)
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle ``[a, b, ..., a]`` of ``graph``, or None (iterative depth-first search)."""
    state = dict.fromkeys(graph, 0)  # 0 unseen, 1 on the current path, 2 done
    for start in sorted(graph):
        if state[start]:
            continue
        path, stack = [start], [iter(sorted(graph[start]))]
        state[start] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state[nxt] == 1:
                return path[path.index(nxt):] + [nxt]
            elif state[nxt] == 0:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph[nxt])))
    return None


def test_the_cycle_finder_sees_a_cycle_through_a_function_local_import(tmp_path):
    pkg = tmp_path / "toy"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .sub import _a\n")
    (pkg / "sub" / "__init__.py").write_text("from . import _a as _a\n")
    (pkg / "sub" / "_a.py").write_text("from .._c import C\n")
    (pkg / "_c.py").write_text("def f():\n    from .sub._a import A\n")
    graph = import_graph(pkg)
    assert graph["toy.sub"] == {"toy.sub._a"} and graph["toy.sub._a"] == {"toy._c"}
    assert find_cycle(graph) == ["toy.sub._a", "toy._c", "toy.sub._a"]
    (pkg / "_c.py").write_text("import json\n")
    assert find_cycle(import_graph(pkg)) is None


def test_fpvjax_has_no_import_cycle():
    graph = import_graph()
    assert len(graph) > 100 and "fpvjax.model" in graph["fpvjax.sim._run"]
    assert find_cycle(graph) is None
