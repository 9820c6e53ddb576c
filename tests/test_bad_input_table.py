"""docs/bad-input.md stays honest: every row cites tests, and every cited ``path::name`` is a
test function that exists (a renamed or deleted test fails here), the fuzzing rows cite
hypothesis properties, and every test written for the table is cited by it."""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "docs" / "bad-input.md"
#: `tests/x.py::test_name`, `tests/x.py::Class::test_name`, either with `[param id]`
CITATION = re.compile(r"^(tests/[\w/]+\.py)::((?:\w+::)?\w+)(\[[^\]]*\])?$")
LAYERS = [
    "Spec loading",
    "Checker",
    "Enforcer step",
    "Audit log",
    "Monitors",
    "Artifacts",
    "CLI",
    "Loops and adapters",
    "Fuzzing",
]


def _cells(row: str) -> list[str]:
    """The cells of a markdown table row (``\\|`` is a pipe inside a cell)."""
    body = row.strip().removeprefix("|").removesuffix("|")
    return [cell.strip().replace("\\|", "|") for cell in re.split(r"(?<!\\)\|", body)]


def table_rows(text: str) -> list[tuple[str, int, list[str]]]:
    """(section heading, line number, cells) of every body row of every table."""
    rows, section = [], ""
    for number, line in enumerate(text.splitlines(), 1):
        if line.startswith("## "):
            section = line.removeprefix("## ")
        elif line.startswith("|") and not re.fullmatch(r"\|[-| :]+\|", line.strip()):
            cells = _cells(line)
            if cells[:3] != ["input", "what happens", "test(s)"]:
                rows.append((section, number, cells))
    return rows


@cache
def defined_tests(path: str) -> dict[str, set[str]]:
    """The test functions a file defines (``name`` or ``Class::name``) and their decorators."""
    tree = ast.parse((ROOT / path).read_text(), filename=path)
    found: dict[str, set[str]] = {}

    def decorators(node: ast.FunctionDef | ast.AsyncFunctionDef) -> set[str]:
        return {ast.unparse(d).split("(")[0] for d in node.decorator_list}

    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            found[node.name] = decorators(node)
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    found[f"{node.name}::{item.name}"] = decorators(item)
    return {name: marks for name, marks in found.items() if name.split("::")[-1][:5] == "test_"}


def problems(text: str) -> list[str]:
    """Every way ``text`` (a bad-input table) fails to be honest, as readable lines."""
    out = []
    for section, number, cells in table_rows(text):
        where = f"line {number} ({section})"
        if len(cells) != 3:
            out.append(f"{where}: {len(cells)} cells, expected input | what happens | test(s)")
            continue
        cited = re.findall(r"`([^`]+)`", cells[2])
        if not cited:
            out.append(f"{where}: no test cited")
        for citation in cited:
            match = CITATION.match(citation)
            if not match:
                out.append(f"{where}: {citation!r} is not tests/<file>.py::<test name>")
                continue
            path, name, param = match.groups()
            if not (ROOT / path).is_file():
                out.append(f"{where}: {path} does not exist")
                continue
            marks = defined_tests(path).get(name)
            if marks is None:
                out.append(f"{where}: {path} defines no test {name}")
            elif param and not {"pytest.mark.parametrize", "given"} & marks:
                out.append(f"{where}: {path}::{name} is not parametrised, but cited {param}")
            elif section == "9. Fuzzing" and "given" not in marks:
                out.append(f"{where}: {path}::{name} is not a hypothesis property")
    return out


def citations(text: str) -> set[tuple[str, str]]:
    found = set()
    for _, _, cells in table_rows(text):
        for citation in re.findall(r"`([^`]+)`", cells[-1]):
            if match := CITATION.match(citation):
                found.add((match.group(1), match.group(2)))
    return found


def test_every_cited_test_exists() -> None:
    text = TABLE.read_text()
    assert len(table_rows(text)) > 60
    assert problems(text) == []


def test_the_table_has_a_section_for_every_layer() -> None:
    sections = [line.removeprefix("## ") for line in TABLE.read_text().splitlines()]
    headings = [s for s in sections if re.match(r"\d+\. ", s)]
    assert [h.split(". ", 1)[1] for h in headings] == LAYERS
    assert {section for section, _, _ in table_rows(TABLE.read_text())} == set(headings)


def test_the_fuzzing_section_covers_the_loader_the_enforcer_and_the_monitor() -> None:
    fuzzed = {name for path, name in citations(TABLE.read_text().split("## 9. Fuzzing")[1])}
    assert "test_arbitrary_bytes_raise_only_spec_errors" in fuzzed
    assert "test_step_never_raises_and_only_restricts" in fuzzed
    assert "test_monitor_step_never_raises_and_faults_exactly_on_unscorable_input" in fuzzed


def test_every_test_written_for_the_table_is_cited() -> None:
    cited = citations(TABLE.read_text())
    for path in sorted((ROOT / "tests").glob("test_bad_input_*.py")):
        if path.name == Path(__file__).name:
            continue
        relative = path.relative_to(ROOT).as_posix()
        for name in defined_tests(relative):
            assert (relative, name) in cited, f"{relative}::{name} is not in docs/bad-input.md"


@pytest.mark.parametrize(
    ("row", "complaint"),
    [
        ("| x | y | `tests/test_cli.py::test_no_such_test` |", "defines no test test_no_such_test"),
        ("| x | y | `tests/no_such_file.py::test_a` |", "does not exist"),
        ("| x | y | `test_cli.py::test_schema_is_json` |", "is not tests/<file>.py"),
        ("| x | y | nothing cited |", "no test cited"),
        ("| x | `tests/test_cli.py::test_schema_is_json` |", "2 cells"),
        ("| x | y | `tests/test_cli.py::test_schema_is_json[a]` |", "is not parametrised"),
    ],
)
def test_the_checker_catches_a_dishonest_row(row: str, complaint: str) -> None:
    text = "## 1. Spec loading\n\n| input | what happens | test(s) |\n|---|---|---|\n" + row
    (found,) = problems(text)
    assert complaint in found, found


def test_a_fuzzing_row_must_cite_a_hypothesis_property() -> None:
    row = "| x | y | `tests/test_cli.py::test_schema_is_json` |"
    text = "## 9. Fuzzing\n\n| input | what happens | test(s) |\n|---|---|---|\n" + row
    assert problems(text) == [
        "line 5 (9. Fuzzing): tests/test_cli.py::test_schema_is_json is not a hypothesis property"
    ]
    prop = "tests/test_enforcer.py::test_identity_passes_even_out_of_range_commands"
    assert problems(text.replace("tests/test_cli.py::test_schema_is_json", prop)) == []
