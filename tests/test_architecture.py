"""The folders form a stack and no module imports itself round a circle (imports inside
functions count; the lazy ``.plot()`` of a result is the one way up)."""

from pathlib import Path

import grimp
import tomllib

ROOT = Path(__file__).resolve().parents[1]
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
STACK = CONFIG["contracts"][0]
ALLOWED = {tuple(s.split(" -> ")) for s in STACK["ignore_imports"]}


def _graph():
    return grimp.build_graph("supercav_ctrl", exclude_type_checking_imports=True)


def test_no_module_imports_itself_round_a_circle():
    g = _graph()
    edges = {m: {t for t in g.find_modules_directly_imported_by(m) if (m, t) not in ALLOWED}
             for m in g.modules}
    index, low, on, stack, circles = {}, {}, set(), [], []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while not part or part[-1] != v:
                part.append(stack.pop())
                on.discard(part[-1])
            if len(part) > 1:
                circles.append(sorted(part))

    for m in sorted(edges):
        if m not in index:
            visit(m)
    assert circles == []


def test_a_folder_imports_only_the_folders_below_it():
    g = _graph()
    layers = [[f"supercav_ctrl.{name.strip()}" for name in layer.split("|")]
              for layer in STACK["layers"]]
    height = {pkg: i for i, layer in enumerate(reversed(layers)) for pkg in layer}

    def folder(module):
        return next((p for p in height if module == p or module.startswith(p + ".")), None)

    upward = []
    for m in g.modules:
        for t in g.find_modules_directly_imported_by(m):
            a, b = folder(m), folder(t)
            if a and b and a != b and height[b] >= height[a] and (m, t) not in ALLOWED:
                upward.append((m, t))
    assert upward == []
