"""The code style is part of the build: ruff, with the rules of pyproject.toml, over the repo."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", str(ROOT)],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def _imports(path: Path) -> set[str]:
    """Every module a file imports, at any depth of the file, relative imports made absolute."""
    import ast

    rel = path.relative_to(ROOT).with_suffix("")
    package = list(rel.parts[:-1])  # a module's package, or the package of an __init__
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            out.add(module)
            out |= {f"{module}.{a.name}" for a in node.names}  # from pkg import submodule
    return out


def _files(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


def _within(module: str, *packages: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def test_each_room_imports_only_what_docs_architecture_allows():
    """docs/architecture.md: mavhil imports neither side (the standard library, pymavlink and
    pyserial only); firmware_stub neither pil_bench nor numpy/scipy; pil_bench reaches
    firmware_stub only in pil_bench/link/; nothing but pil_bench/studies itself and the command
    line's entry points (pil_bench/cli.py) imports a study; the C firmware's Python helpers never
    import pil_bench."""
    allowed_by_mavhil = set(sys.stdlib_module_names) | {"mavhil", "pymavlink", "serial"}
    broken = []
    for f in _files("mavhil"):
        broken += [(f, m) for m in _imports(f) if m.split(".")[0] not in allowed_by_mavhil]
    for f in _files("firmware_stub"):
        broken += [(f, m) for m in _imports(f) if _within(m, "pil_bench", "numpy", "scipy")]
    for f in _files("pil_bench"):
        if (ROOT / "pil_bench" / "link") not in f.parents:
            broken += [(f, m) for m in _imports(f) if _within(m, "firmware_stub")]
        if (ROOT / "pil_bench" / "studies") not in f.parents and f != ROOT / "pil_bench/cli.py":
            broken += [(f, m) for m in _imports(f) if _within(m, "pil_bench.studies")]
    for f in _files("firmware") + _files("mavhil") + _files("firmware_stub") \
            + _files("benchmarks"):
        broken += [(f, m) for m in _imports(f) if _within(m, "pil_bench.studies")
                   or (f.parts[len(ROOT.parts)] != "benchmarks" and _within(m, "pil_bench"))]
    assert not broken, "\n".join(f"{f.relative_to(ROOT)} imports {m}" for f, m in broken)
    # and the rule sees what it is meant to see
    assert "firmware_stub.endpoint" in _imports(ROOT / "pil_bench/link/inproc.py")
    assert "mavhil.signing" in _imports(ROOT / "pil_bench/link/inproc.py")
    assert "pil_bench.studies.tsmbaadc.cli" in _imports(ROOT / "pil_bench/cli.py")
