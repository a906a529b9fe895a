"""The package layout of issue 15 item 7, checked on the source: the library does not import
its applications, no test imports the demo, and refdoe stands alone (no import of refdem)."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def _hits(files, prefix):
    return {str(p.relative_to(ROOT)): sorted(m for m in _imports(p) if m == prefix or m.startswith(prefix + "."))
            for p in files if any(m == prefix or m.startswith(prefix + ".") for m in _imports(p))}


def test_the_library_does_not_import_the_applications():
    lib = [p for p in (ROOT / "refdem").rglob("*.py") if "app" not in p.relative_to(ROOT / "refdem").parts]
    assert len(lib) > 20
    assert _hits(lib, "refdem.app") == {}


def test_no_test_imports_the_demo():
    tests = list((ROOT / "tests").rglob("*.py"))
    assert _hits(tests, "refdem.app.demo") == {}


def test_refdoe_does_not_import_refdem():
    files = list((ROOT / "doe" / "refdoe").rglob("*.py"))
    assert files
    assert _hits(files, "refdem") == {}


@pytest.mark.parametrize("name", ["cli", "demo", "bench", "studies"])
def test_the_applications_left_the_library_root(name):
    assert not (ROOT / "refdem" / f"{name}.py").exists()
    assert (ROOT / "refdem" / "app" / f"{name}.py").is_file()


def test_the_console_script_names_the_moved_command_line():
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    target = project["scripts"]["refdem"]
    module, func = target.split(":")
    import importlib

    assert callable(getattr(importlib.import_module(module), func))
