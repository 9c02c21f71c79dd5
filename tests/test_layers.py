"""The layers of DESIGN.md hold: `lint-imports` checks the contracts in pyproject.toml.

coarse and continuum import neither each other nor dem_cases/reports; reports imports no
dem_cases; no package has an import cycle among its modules (function-level imports count too).
"""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    out = subprocess.run([str(lint), "--config", str(ROOT / "pyproject.toml"), "--no-cache"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert "Contracts: 4 kept, 0 broken." in out.stdout


def test_a_forbidden_import_breaks_the_contract(tmp_path):
    """The same contracts on a copy of the packages where coarse imports dem_cases: lint-imports fails."""
    for pkg in ("coarse", "continuum", "dem_cases", "reports"):
        dst = tmp_path / pkg
        for src in (ROOT / pkg).rglob("*.py"):
            target = dst / src.relative_to(ROOT / pkg)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(src.read_text())
    (tmp_path / "coarse" / "leak.py").write_text("import dem_cases.store\n")
    (tmp_path / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text())
    lint = Path(sys.executable).with_name("lint-imports")
    out = subprocess.run([str(lint), "--config", str(tmp_path / "pyproject.toml"), "--no-cache"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300, env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 1, out.stdout[-3000:]
    assert "coarse.leak -> dem_cases.store" in out.stdout


def test_imports_sit_at_module_top_unless_a_comment_says_why():
    """An import inside a function hides an edge from whoever reads the module's top: allowed only
    where a comment on the line or just above it says why (a heavy dependency one path needs)."""
    import ast

    hidden = []
    for pkg in ("coarse", "continuum", "dem_cases", "reports"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            lines = path.read_text().split("\n")
            for node in ast.walk(ast.parse("\n".join(lines))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    for sub in ast.walk(node):
                        if isinstance(sub, (ast.Import, ast.ImportFrom)):
                            around = lines[max(0, sub.lineno - 4):sub.lineno]
                            if not any("#" in line for line in around):
                                hidden.append(f"{path.relative_to(ROOT)}:{sub.lineno}: {lines[sub.lineno - 1].strip()}")
    assert not hidden, "\n".join(hidden)
