"""The code's shape a newcomer can read (docs/testing.md): no module over 900 lines, no function
over 80 lines, and no compiled kernel over 120, in the package, the scripts, the benchmarks and
the tests. A function's length counts from its ``def`` to its last line, docstring included.
The checker is shown to fail on sources over each limit."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Where the limits hold: everything the repository's Python lives in.
CHECKED = ("rocker_bogie_sim", "scripts", "benchmarks", "test", "examples", "interfaces")
MODULE_LINES = 900
FUNCTION_LINES = 80
#: A compiled kernel (numba forces a kernel to hand its arrays through its arguments, so the
#: steps of the thesis's program are longer there).
KERNEL_LINES = 120
KERNEL_DECORATORS = ("kernel", "inline_kernel", "parallel_kernel")


def _is_kernel(fn: ast.FunctionDef) -> bool:
    return any(isinstance(d, ast.Name) and d.id in KERNEL_DECORATORS for d in fn.decorator_list)


def shape_faults(source: str, where: str) -> list[str]:
    """What in ``source`` is over the limits, one line each, naming ``where``."""
    faults = []
    lines = source.count("\n") + (not source.endswith("\n") and bool(source))
    if lines > MODULE_LINES:
        faults.append(f"{where}: {lines} lines, at most {MODULE_LINES}")
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            most = KERNEL_LINES if _is_kernel(node) else FUNCTION_LINES
            if length > most:
                faults.append(f"{where}:{node.lineno} {node.name}: {length} lines, at most {most}")
    return faults


def _sources() -> list[Path]:
    return sorted(p for d in CHECKED if (ROOT / d).is_dir() for p in (ROOT / d).rglob("*.py"))


def test_the_checker_sees_every_kind_of_source():
    names = {p.relative_to(ROOT).parts[0] for p in _sources()}
    assert {"rocker_bogie_sim", "scripts", "benchmarks", "test"} <= names
    assert any(p.name == "step.py" for p in _sources())


def test_no_module_function_or_kernel_is_over_its_limit():
    faults = [f for p in _sources() for f in shape_faults(p.read_text(), str(p.relative_to(ROOT)))]
    assert not faults, "\n".join(faults)


def _function(name: str, lines: int, decorator: str = "") -> str:
    head = f"@{decorator}\n" if decorator else ""
    return head + f"def {name}():\n" + "    x = 1\n" * (lines - 2) + "    return x\n"


def _indented(source: str) -> str:
    return "".join("    " + line for line in source.splitlines(keepends=True))


@pytest.mark.parametrize(
    "source, fault",
    [
        (_function("long", FUNCTION_LINES + 1), "long: 81 lines, at most 80"),
        (_function("long_kernel", KERNEL_LINES + 1, "kernel"), "long_kernel: 121 lines, at most 120"),
        ("class A:\n" + _indented(_function("method", FUNCTION_LINES + 1)), "method: 81 lines, at most 80"),
        ("x = 1\n" * (MODULE_LINES + 1), "901 lines, at most 900"),
    ],
)
def test_the_checker_fails_on_each_limit(source, fault):
    faults = shape_faults(source, "scratch.py")
    assert len(faults) == 1 and faults[0].endswith(fault), faults


def test_the_checker_lets_the_limits_themselves_pass():
    assert shape_faults(_function("at_limit", FUNCTION_LINES), "a.py") == []
    assert shape_faults(_function("kernel_at_limit", KERNEL_LINES, "kernel"), "a.py") == []
    assert shape_faults(_function("not_a_kernel", KERNEL_LINES, "other"), "a.py") != []
    assert shape_faults("x = 1\n" * MODULE_LINES, "a.py") == []
