"""The lessons' form: stripped outputs, the agreed structure, well-formed exercises.

Runs over every ``notebooks/NN_*.ipynb`` that exists; executing them is nbmake's job
(``make test``) and the browser suite's (``tests/browser``).
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"
TOOL = REPO / "tools" / "make_student_notebooks.py"
LESSONS = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
SETUP_CALL = re.compile(
    r"from\s+grains_lite\.lesson\s+import\s+[^\n]*\bsetup\b[\s\S]*\bsetup\(|grains_lite\.lesson\.setup\("
)


def _tool():
    spec = importlib.util.spec_from_file_location("make_student_notebooks", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


msn = _tool()


def _headings(nb) -> list[str]:
    return [
        line.lstrip("#").strip()
        for cell in nb.cells
        if cell.cell_type == "markdown"
        for line in cell.source.splitlines()
        if line.startswith("#")
    ]


def _solution_blocks(source: str) -> list[list[str]]:
    blocks, current = [], None
    for line in source.splitlines():
        if msn.BEGIN.match(line):
            current = []
        elif msn.END.match(line):
            blocks.append(current)
            current = None
        elif current is not None:
            current.append(line)
    return blocks


@pytest.mark.parametrize("path", LESSONS, ids=[p.stem for p in LESSONS])
def test_lesson_is_committed_stripped(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [
        i
        for i, cell in enumerate(nb.cells, start=1)
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)
    ]
    assert not dirty, f"{path.name}: cells {dirty} have outputs or execution counts; strip them"


@pytest.mark.parametrize("path", LESSONS, ids=[p.stem for p in LESSONS])
def test_lesson_structure(path):
    nb = nbformat.read(path, as_version=4)
    first = nb.cells[0] if nb.cells else None
    assert first is not None and first.cell_type == "markdown", f"{path.name}: no title cell"
    assert first.source.lstrip().startswith("# "), f"{path.name}: first cell is not a # title"
    headings = [h.lower() for h in _headings(nb)]
    assert any("learning goals" in h for h in headings), f"{path.name}: no 'Learning goals'"
    assert any("summary" in h for h in headings), f"{path.name}: no 'Summary' section"
    code = [c.source for c in nb.cells if c.cell_type == "code"]
    assert any(SETUP_CALL.search(src) for src in code), (
        f"{path.name}: no setup cell calling grains_lite.lesson.setup"
    )


@pytest.mark.parametrize("path", LESSONS, ids=[p.stem for p in LESSONS])
def test_lesson_exercises_are_well_formed(path):
    assert msn.check_notebook(path) == []
    nb = nbformat.read(path, as_version=4)
    blocks = [b for c in nb.cells if c.cell_type == "code" for b in _solution_blocks(c.source)]
    assert blocks, f"{path.name}: no exercise (no '# BEGIN SOLUTION' ... '# END SOLUTION')"


@pytest.mark.parametrize("path", LESSONS, ids=[p.stem for p in LESSONS])
def test_student_copy_hides_solutions(path, tmp_path):
    count = msn.make_student(path, tmp_path)
    teacher = nbformat.read(path, as_version=4)
    student = nbformat.read(tmp_path / path.name, as_version=4)
    assert len(student.cells) == len(teacher.cells)
    raised = 0
    for i, (t, s) in enumerate(zip(teacher.cells, student.cells, strict=True), start=1):
        if t.cell_type != "code":
            assert s.source == t.source
            continue
        blocks = _solution_blocks(t.source)
        raises = re.compile(r"raise NotImplementedError\(['\"]Exercise")
        added = len(raises.findall(s.source)) - len(raises.findall(t.source))
        assert added == len(blocks), f"{path.name}, cell {i}"
        raised += len(blocks)
        assert "BEGIN SOLUTION" not in s.source and "END SOLUTION" not in s.source
        kept = set(s.source.splitlines())
        outside = set(t.source.splitlines()) - {ln for b in blocks for ln in b}
        leaked = [ln for b in blocks for ln in b if ln.strip() and ln in kept - outside]
        assert not leaked, f"{path.name}, cell {i}: solution lines left in: {leaked}"
    assert raised == count > 0


def test_generator_on_a_made_up_notebook(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_markdown_cell("### Exercise 1: the area"),
        nbformat.v4.new_code_cell(
            "def area(w, h):\n    # BEGIN SOLUTION\n    return w * h\n    # END SOLUTION\n\n"
            "assert area(2, 3) == 6"
        ),
        nbformat.v4.new_code_cell(
            "# BEGIN SOLUTION use a loop\ntotal = sum(range(4))\n# END SOLUTION"
        ),
    ]
    src = tmp_path / "00_demo.ipynb"
    nbformat.write(nb, src)
    out = tmp_path / "student"
    assert msn.make_student(src, out) == 2
    cells = nbformat.read(out / src.name, as_version=4).cells
    assert cells[1].source == (
        "def area(w, h):\n    raise NotImplementedError('Exercise 1: the area')\n\n"
        "assert area(2, 3) == 6"
    )
    assert cells[2].source == "raise NotImplementedError('Exercise: use a loop')"


@pytest.mark.parametrize(
    ("hint", "title", "message"),
    [
        ("", "Exercise 2: chairs at desks", "Exercise 2: chairs at desks"),
        ("", "Exercises", "Exercise: write your solution here"),
        ("", "", "Exercise: write your solution here"),
        ("", "5. Sampling", "Exercise: 5. Sampling"),
        ("count the beds", "Exercises", "Exercise: count the beds"),
    ],
)
def test_exercise_message(hint, title, message):
    assert msn.exercise_message(hint, title) == message


@pytest.mark.parametrize(
    ("source", "problem"),
    [
        ("# BEGIN SOLUTION\nx = 1", "never closed"),
        ("x = 1\n# END SOLUTION", "without BEGIN"),
        ("# BEGIN SOLUTION\n# BEGIN SOLUTION\nx = 1\n# END SOLUTION", "inside the block"),
        ("if True:\n    # BEGIN SOLUTION\n    x = 1\n# END SOLUTION", "indented differently"),
        ("# BEGIN SOLUTION\n# END SOLUTION", "empty solution"),
        ("#BEGIN SOLUTION\nx = 1\n# END SOLUTION", "malformed marker"),
    ],
)
def test_check_finds_bad_markers(source, problem):
    problems = msn.check_cell(source, "x.ipynb, cell 1")
    assert any(problem in p for p in problems), problems


def test_command_line_check_and_generate(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("# BEGIN SOLUTION\nx = 1\n# END SOLUTION")]
    nbformat.write(nb, tmp_path / "01_x.ipynb")
    run = [sys.executable, str(TOOL), "--notebooks", str(tmp_path)]
    ok = subprocess.run([*run, "--check"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    made = subprocess.run(run, capture_output=True, text=True)
    assert made.returncode == 0, made.stderr
    assert "NotImplementedError" in (tmp_path / "student" / "01_x.ipynb").read_text()
    nb.cells.append(nbformat.v4.new_code_cell("# BEGIN SOLUTION\ny = 2"))
    nbformat.write(nb, tmp_path / "01_x.ipynb")
    bad = subprocess.run([*run, "--check"], capture_output=True, text=True)
    assert bad.returncode == 1 and "never closed" in bad.stderr
