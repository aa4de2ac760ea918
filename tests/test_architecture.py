"""docs/architecture.md names every module of engine/ and app/, and only modules that exist;
the engine never imports the web layer."""
import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")


def _modules() -> set[str]:
    """Every .py file of engine/ and app/ that holds more than a docstring."""
    def has_code(p: Path) -> bool:
        body = ast.parse(p.read_text(encoding="utf-8")).body
        return len(body) > (1 if body and isinstance(body[0], ast.Expr) else 0)
    return {p.relative_to(ROOT).as_posix() for pkg in ("engine", "app") for p in (ROOT / pkg).rglob("*.py")
            if "__pycache__" not in p.parts and has_code(p)}


def test_every_module_has_its_line():
    missing = sorted(m for m in _modules() if f"`{m}`" not in DOC)
    assert not missing, f"docs/architecture.md: add a line on the job of {', '.join(missing)}"


def test_every_path_named_exists():
    named = set(re.findall(r"`((?:engine|app)/[\w/.]+)`", DOC))
    assert named and not [p for p in named if not (ROOT / p).exists()]


def test_the_engine_never_imports_the_web_layer():
    for path in (ROOT / "engine").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            assert not [n for n in names if n == "app" or n.startswith("app.")], path
