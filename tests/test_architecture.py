"""The layer order of docs/architecture.md, checked by import-linter (the contract lives in
pyproject.toml): a module that imports a layer above it fails the suite."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _lint_imports() -> str:
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or "lint-imports"
    out = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    return out.stdout


def test_the_import_contract_holds():
    assert re.search(r"Contracts: \d+ kept, 0 broken", _lint_imports())


def test_the_contract_states_the_documented_layer_order():
    """docs/architecture.md is the one place the order is stated; the contract mirrors it line for line."""
    import tomllib

    layers = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]["layers"]
    contract = [sorted(m.strip().removeprefix("ovgrasp_studio.") for m in re.split(r"[:|]", layer)) for layer in layers]
    block = (ROOT / "docs" / "architecture.md").read_text().split("## Layers", 1)[1].split("```")[1]
    documented = [sorted(n.strip().rstrip("/").removesuffix(".py") for n in line.split("  ")[0].split(","))
                  for line in block.strip().splitlines()]
    assert documented == contract
