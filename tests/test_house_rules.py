"""House rules that hold for the whole package (checked on the source, not by convention)."""

from __future__ import annotations

import ast
from pathlib import Path

SNA = Path(__file__).resolve().parents[1] / "sna"
MAX_FUNCTION_LINES = 80


def _is_kernel(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    """A numba kernel (exempt: one compiled loop reads better whole)."""
    text = " ".join(ast.unparse(d) for d in node.decorator_list)
    return "njit" in text or "_jit" in text or "numba" in text


def test_no_function_in_sna_is_longer_than_80_lines() -> None:
    long = []
    for path in sorted(SNA.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not _is_kernel(node):
                lines = (node.end_lineno or node.lineno) - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(
                        f"{path.relative_to(SNA.parent)}:{node.lineno} {node.name}: {lines}"
                    )
    assert long == [], "functions longer than 80 lines (def to last line):\n" + "\n".join(long)


def test_jsbsim_and_mcap_are_imported_in_one_place_each() -> None:
    importers: dict[str, set[str]] = {"jsbsim": set(), "mcap": set()}
    for path in sorted(SNA.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                root = name.split(".")[0]
                if root in importers:
                    importers[root].add(str(path.relative_to(SNA.parent)))
    assert importers["jsbsim"] == {"sna/dynamics/jsbsim_fdm.py"}
    assert all(p.startswith("sna/telemetry/") for p in importers["mcap"]), importers["mcap"]
