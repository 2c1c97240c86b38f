"""The lessons' form: stripped outputs, the agreed structure, well-formed graded exercises.

Runs over every ``notebooks/NN_*.ipynb``; executing the teacher copies is nbmake's job
(``make test``), executing the student copies is ``tests/test_student_copies.py``'s.
"""

from __future__ import annotations

import re
from pathlib import Path

import course_tool
import nbformat
import pytest

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"
LESSONS = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
SETUP_CALL = re.compile(
    r"from\s+grains_lite\.lesson\s+import\s+[^\n]*\bsetup\b[\s\S]*\bsetup\(|grains_lite\.lesson\.setup\("
)
OUTSIDE = re.compile(r"SPEC|shared/|calibration\.md|issue [0-9]")


course = course_tool.load()
ids = [p.stem for p in LESSONS]


def _headings(nb) -> list[str]:
    return [
        line.lstrip("#").strip()
        for cell in nb.cells
        if cell.cell_type == "markdown"
        for line in cell.source.splitlines()
        if line.startswith("#")
    ]


@pytest.mark.parametrize("path", LESSONS, ids=ids)
def test_lesson_is_committed_stripped(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [
        i
        for i, cell in enumerate(nb.cells, start=1)
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)
    ]
    assert not dirty, f"{path.name}: cells {dirty} have outputs or execution counts; strip them"


@pytest.mark.parametrize("path", LESSONS, ids=ids)
def test_lesson_structure(path):
    nb = nbformat.read(path, as_version=4)
    first = nb.cells[0] if nb.cells else None
    assert first is not None and first.cell_type == "markdown", f"{path.name}: no title cell"
    assert first.source.lstrip().startswith("# "), f"{path.name}: first cell is not a # title"
    assert re.search(r"run time", first.source, re.I), f"{path.name}: no run time in the intro"
    headings = [h.lower() for h in _headings(nb)]
    assert any("learning goals" in h for h in headings), f"{path.name}: no 'Learning goals'"
    assert any("summary" in h for h in headings), f"{path.name}: no 'Summary' section"
    code = [c.source for c in nb.cells if c.cell_type == "code"]
    assert any(SETUP_CALL.search(src) for src in code), (
        f"{path.name}: no setup cell calling grains_lite.lesson.setup"
    )


@pytest.mark.parametrize("path", LESSONS, ids=ids)
def test_lesson_is_an_assignment(path):
    nb = nbformat.read(path, as_version=4)
    configs = [course.raw_config(c, "# ASSIGNMENT CONFIG") for c in nb.cells]
    configs = [c for c in configs if c is not None]
    assert len(configs) == 1 and configs[0]["name"] == path.stem, (
        f"{path.name}: needs one ASSIGNMENT CONFIG cell named {path.stem}"
    )
    questions = course.questions(path)  # raises on a malformed block
    assert questions, f"{path.name}: no graded exercise"
    assert any(not q.manual for q in questions), f"{path.name}: no autograded exercise"
    for q in questions:
        assert q.points > 0 and q.title, f"{path.name}: {q.name} needs points and a title"
        assert f"`{q.name}`" in nbformat.read(path, as_version=4).cells[q.cells[1] - 1].source, (
            f"{path.name}: the prompt of {q.name} does not name its id"
        )


@pytest.mark.parametrize("path", LESSONS, ids=ids)
def test_solution_cells_only_define(path):
    """A solution cell's stub must not be used in the same cell (Run All would stop there)."""
    nb = nbformat.read(path, as_version=4)
    inside = False
    for i, cell in enumerate(nb.cells, start=1):
        if cell.cell_type == "raw" and cell.source.strip().upper() == "# BEGIN SOLUTION":
            inside = True
        elif cell.cell_type == "raw" and cell.source.strip().upper() == "# END SOLUTION":
            inside = False
        elif inside and cell.cell_type == "code":
            tail = cell.source.split("# END SOLUTION")[-1]
            loose = [
                ln
                for ln in tail.splitlines()
                if ln.strip() and not ln.startswith((" ", "\t", "#", ")", "]", "}"))
            ]
            assert not loose, f"{path.name}, cell {i}: code after the solution: {loose[:2]}"


@pytest.mark.parametrize("path", LESSONS, ids=ids)
def test_lesson_stands_alone(path):
    text = "\n".join(c.source for c in nbformat.read(path, as_version=4).cells)
    assert not OUTSIDE.findall(text), f"{path.name} refers to files outside the repository"


def test_question_ids_are_unique_across_the_course():
    names = [q.name for q in course.all_questions(LESSONS)]
    assert len(names) == len(set(names))


def test_course_guide_lists_every_exercise():
    guide = (REPO / "docs" / "course.md").read_text()
    assert course.exercise_table(LESSONS) in guide, (
        "docs/course.md's exercise table is stale: paste `python tools/course.py table`"
    )


def test_check_finds_malformed_blocks(tmp_path):
    nb = nbformat.v4.new_notebook()
    raw, code = nbformat.v4.new_raw_cell, nbformat.v4.new_code_cell
    nb.cells = [
        raw("# BEGIN QUESTION\nname: e42_1\npoints: 1"),
        code("x = 1"),
        raw("# END QUESTION"),
    ]
    path = tmp_path / "42_demo.ipynb"
    nbformat.write(nb, path)
    with pytest.raises(course.CourseError, match="no tests"):
        course.questions(path)
    nb.cells[0] = raw("# BEGIN QUESTION\nname: q1\npoints: 1")
    nbformat.write(nb, path)
    with pytest.raises(course.CourseError, match="not e42_<k>"):
        course.questions(path)
    nb.cells[0] = raw("# BEGIN QUESTION\nname: e42_1")
    nbformat.write(nb, path)
    with pytest.raises(course.CourseError, match="no points"):
        course.questions(path)
    nb.cells = nb.cells[:2]
    nb.cells[0] = raw("# BEGIN QUESTION\nname: e42_1\npoints: 1\nmanual: true")
    nbformat.write(nb, path)
    with pytest.raises(course.CourseError, match="never closed"):
        course.questions(path)


def test_solved_tells_stubs_from_answers():
    from grains_lite.lesson import solved

    def stub(x): ...

    def documented(x):
        """Doc."""
        ...

    def answer(x):
        return x

    assert not solved(stub) and not solved(documented) and not solved(...) and not solved(None)
    assert solved(answer) and solved(0) and solved(lambda x: x) and solved([])
