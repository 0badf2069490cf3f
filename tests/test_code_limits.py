"""The size limits the code keeps (so that each piece can be read alone): no module of the
package or the CLI over 700 lines, no function over 90, no Taichi kernel with more than 10
arguments, and one kernel in the package, the engine's (the fixed-step schemes that only
the benchmark uses live in benchmarks/)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted([*(ROOT / "taichi_gear").rglob("*.py"), *(ROOT / "cli").rglob("*.py")])
MAX_MODULE_LINES = 700
MAX_FUNCTION_LINES = 90
MAX_KERNEL_ARGUMENTS = 10


def _functions(path: Path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def _is_kernel(node) -> bool:
    return any(ast.unparse(d) in ("ti.kernel", "taichi.kernel") for d in node.decorator_list)


def test_the_sources_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in SOURCES}
    assert {"taichi_gear/engine/kernel.py", "cli/main.py", "taichi_gear/jobs/maps.py"} <= names


def test_no_module_is_longer_than_700_lines():
    long = {p.relative_to(ROOT).as_posix(): n for p in SOURCES
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, long


def test_no_function_is_longer_than_90_lines():
    long = {f"{p.relative_to(ROOT).as_posix()}:{f.name}": f.end_lineno - f.lineno + 1
            for p in SOURCES for f in _functions(p)
            if f.end_lineno - f.lineno + 1 > MAX_FUNCTION_LINES}
    assert not long, long


def test_the_package_has_one_kernel_with_at_most_10_arguments():
    kernels = {f"{p.relative_to(ROOT).as_posix()}:{f.name}": len(f.args.args)
               for p in SOURCES for f in _functions(p) if _is_kernel(f)}
    assert list(kernels) == ["taichi_gear/engine/kernel.py:integrate_points"], kernels
    assert all(n <= MAX_KERNEL_ARGUMENTS for n in kernels.values()), kernels


def test_the_limits_would_catch_a_long_function_and_a_wide_kernel(tmp_path):
    planted = tmp_path / "planted.py"
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    args = ", ".join(f"a{i}" for i in range(MAX_KERNEL_ARGUMENTS + 1))
    planted.write_text(f"def long():\n{body}\n\n@ti.kernel\ndef wide({args}):\n    pass\n")
    found = {f.name: (f.end_lineno - f.lineno + 1, _is_kernel(f), len(f.args.args))
             for f in _functions(planted)}
    assert found["long"][0] > MAX_FUNCTION_LINES
    assert found["wide"][1] and found["wide"][2] > MAX_KERNEL_ARGUMENTS
