"""The layering: p2os at the bottom; cpsnav's core uses p2os; hil uses both; cpsnav/cli/ is on
top and the only place in cpsnav that imports hil.

Two checks: every module of a layer imports in a fresh interpreter with the layers above it
blocked (an import of a blocked package fails loudly), and a scan of the sources finds no import
statement of a higher layer anywhere, including imports inside functions that the first check
cannot reach."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_PROBE = r"""
import importlib, json, pkgutil, sys

blocked = tuple(json.loads(sys.argv[1]))
packages = json.loads(sys.argv[2])

class LayerViolation(ImportError):
    pass

class Block:
    def find_spec(self, name, path=None, target=None):
        if any(name == b or name.startswith(b + ".") for b in blocked):
            raise LayerViolation(f"imports {name}")
        return None

sys.meta_path.insert(0, Block())
bad, other, ok = [], [], 0
for pkg in packages:
    mod = importlib.import_module(pkg)
    names = [pkg] + [m.name for m in pkgutil.walk_packages(mod.__path__, pkg + ".")]
    for name in names:
        if any(name == b or name.startswith(b + ".") for b in blocked):
            continue
        try:
            importlib.import_module(name)
            ok += 1
        except LayerViolation as exc:
            bad.append(f"{name}: {exc}")
        except ImportError as exc:   # an optional native library missing: not a layering matter
            other.append(f"{name}: {exc}")
print(json.dumps({"bad": bad, "other": other, "ok": ok}))
"""

LAYERS = {
    "p2os": (["p2os"], ["cpsnav", "hil"]),
    "cpsnav core": (["cpsnav"], ["hil", "cpsnav.cli", "cpsnav.__main__"]),   # __main__: `python -m cpsnav`, the CLI
    "hil": (["hil"], ["cpsnav.cli"]),
}


@pytest.mark.parametrize("layer", list(LAYERS))
def test_layer_imports_with_the_layers_above_blocked(layer):
    packages, blocked = LAYERS[layer]
    r = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(blocked), json.dumps(packages)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["bad"] == [], out["bad"]
    assert out["ok"] >= 5


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return out


def _under(name: str, pkg: str) -> bool:
    return name == pkg or name.startswith(pkg + ".")


def test_no_source_file_imports_a_higher_layer():
    bad = []
    for path in sorted(ROOT.glob("p2os/**/*.py")):
        bad += [f"{path.relative_to(ROOT)}:{ln}: {n}" for ln, n in _imports(path)
                if _under(n, "cpsnav") or _under(n, "hil")]
    for path in sorted(ROOT.glob("cpsnav/**/*.py")):
        if path.relative_to(ROOT).parts[:2] in (("cpsnav", "cli"), ("cpsnav", "__main__.py")):
            continue  # the command line is the top layer
        bad += [f"{path.relative_to(ROOT)}:{ln}: {n}" for ln, n in _imports(path)
                if _under(n, "hil") or _under(n, "cpsnav.cli")]
    for path in sorted(ROOT.glob("hil/**/*.py")):
        bad += [f"{path.relative_to(ROOT)}:{ln}: {n}" for ln, n in _imports(path) if _under(n, "cpsnav.cli")]
    assert bad == [], "\n".join(bad)


def test_the_scan_sees_imports_inside_functions(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from hil.lockstep import Lockstep\n    import hil.world\n")
    assert [n for _, n in _imports(f)] == ["hil.lockstep", "hil.lockstep.Lockstep", "hil.world"]
