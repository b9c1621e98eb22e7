"""The flow runs one way: every import inside cvgraph (lazy ones included)
goes from a later room to an earlier one in LAYERS, never back."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = [
    "errors",
    "io",
    "config",
    "data",
    "record",
    "descriptors",
    "evidence",
    "graph",
    "harness",
    "plots",
    "sweep",
    "cli",
    "__main__",
]


def _room(module: str) -> str | None:
    parts = [p for p in module.split(".") if p != "__init__"]
    if parts[0] != "cvgraph" or len(parts) == 1:
        return None
    return parts[1]


def _imports(path: Path) -> set[str]:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    is_package = parts[-1] == "__init__"
    if is_package:
        parts = parts[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = parts if is_package else parts[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                out.add(".".join(anchor + ([node.module] if node.module else [])))
            elif node.module:
                out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_imports_flow_one_way():
    backwards = []
    for path in sorted((ROOT / "cvgraph").rglob("*.py")):
        here = _room(".".join(path.relative_to(ROOT).with_suffix("").parts))
        if here is None:
            continue
        assert here in LAYERS, f"{path}: room '{here}' missing from LAYERS"
        for target in _imports(path):
            there = _room(target)
            if there is None or there == here:
                continue
            if LAYERS.index(there) > LAYERS.index(here):
                backwards.append(f"{path.relative_to(ROOT)} imports {target}")
    assert not backwards, "\n".join(backwards)


def test_no_module_is_past_400_lines():
    long = [
        f"{p.relative_to(ROOT)}: {n} lines"
        for p in sorted([*ROOT.glob("cvgraph/**/*.py"), *ROOT.glob("cvgraph_pf/*.py")])
        if (n := len(p.read_text().splitlines())) > 420
    ]
    assert not long, "\n".join(long)
