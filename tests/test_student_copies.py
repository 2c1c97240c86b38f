"""The student copies run top to bottom, every check fails on its stub, and grading works.

The release (``tools/course.py assign``: student copies and autograder bundles) is made once
for the session. Each untouched student copy is then executed as a student's "Run All" would:
no cell may raise (unsolved exercises are stubs, their check cells report instead of raising),
and every autograded exercise's check cell must say "not solved yet". Grading is tried on
lesson 01 with a solved, an untouched, a mistaken, a broken and a crashing submission, and
with one whose kernel hangs the first time it runs.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import course_tool
import nbformat
import psutil
import pytest
from nbclient import NotebookClient

REPO = Path(__file__).resolve().parent.parent
LESSONS = sorted((REPO / "notebooks").glob("[0-9][0-9]_*.ipynb"))
CELL_TIMEOUT_S = 900

pytestmark = pytest.mark.slow


course = course_tool.load()


@pytest.fixture(scope="session")
def release(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("release")
    course.make_assign(out)
    return out


def _text(output) -> str:
    if output.get("output_type") == "stream":
        return output.get("text", "")
    if output.get("output_type") == "error":
        return f"{output.get('ename')}: {output.get('evalue')}"
    return str(output.get("data", {}).get("text/plain", ""))


@pytest.mark.parametrize("path", LESSONS, ids=[p.stem for p in LESSONS])
def test_untouched_student_copy_runs_to_the_end(path, release, tmp_path):
    student = tmp_path / path.name
    shutil.copyfile(release / "student" / path.name, student)
    nb = nbformat.read(student, as_version=4)
    source = "\n".join(c.source for c in nb.cells)
    assert "BEGIN SOLUTION" not in source and "hidden: true" not in source
    assert '"hidden": true' not in student.read_text()  # otter keeps public tests in metadata
    NotebookClient(
        nb,
        timeout=CELL_TIMEOUT_S,
        kernel_name="python3",
        allow_errors=True,
        resources={"metadata": {"path": str(tmp_path)}},
    ).execute()
    errors = [
        (i, _text(o))
        for i, c in enumerate(nb.cells, start=1)
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.get("output_type") == "error"
    ]
    assert not errors, f"{path.name}: cells that raised in the untouched student copy: {errors}"
    checks = {}
    for cell in nb.cells:
        if cell.cell_type == "code" and cell.source.startswith("grader.check("):
            name = cell.source.split('"')[1]
            checks[name] = "\n".join(_text(o) for o in cell.outputs)
    graded = [q.name for q in course.questions(path) if not q.manual]
    assert sorted(checks) == sorted(graded), f"{path.name}: check cells {sorted(checks)}"
    passing = [name for name, text in checks.items() if "not solved yet" not in text]
    assert not passing, f"{path.name}: checks that do not fail on their stub: {passing}"


def test_grading_a_folder_of_submissions(release, tmp_path):
    lesson = "01_scenes_and_data"
    subs = tmp_path / "submissions"
    subs.mkdir()
    shutil.copyfile(release / "student" / f"{lesson}.ipynb", subs / f"untouched_{lesson}.ipynb")
    shutil.copyfile(release / "solutions" / f"{lesson}.ipynb", subs / f"solved_{lesson}.ipynb")
    nb = nbformat.read(REPO / "notebooks" / f"{lesson}.ipynb", as_version=4)
    planted = 0
    for cell in nb.cells:
        if "def stand_groups_per_100" in cell.source:  # a fraction instead of per 100 rooms
            cell.source = cell.source.replace("return 100 * sum(", "return sum(")
            planted += 1
    assert planted == 1
    nbformat.write(nb, subs / f"mistaken_{lesson}.ipynb")
    dying = nbformat.read(REPO / "notebooks" / f"{lesson}.ipynb", as_version=4)
    dying.cells.insert(3, nbformat.v4.new_code_cell("import os\nos._exit(3)"))
    nbformat.write(dying, subs / f"dying_{lesson}.ipynb")
    (subs / f"garbage_{lesson}.ipynb").write_bytes(b"\x00\x01 not a notebook")

    out = tmp_path / "grades"
    graded = course.grade_folder(subs, release / "autograder", out, timeout=600)
    by_name = {Path(g.submission).stem.split("_")[0]: g for g in graded}
    assert set(by_name) == {"untouched", "solved", "mistaken", "dying", "garbage"}

    full = by_name["solved"]
    assert full.status == "graded" and full.total == full.max_total > 0
    assert by_name["untouched"].status == "graded" and by_name["untouched"].total == 0
    mistaken = by_name["mistaken"]
    assert 0 < mistaken.total < full.total
    assert mistaken.scores["e01_2"] < mistaken.possible["e01_2"]
    assert all(mistaken.scores[q] == full.scores[q] for q in full.scores if q != "e01_2")
    assert by_name["dying"].total < full.total
    assert by_name["garbage"].total == 0 and "not a notebook" in by_name["garbage"].status

    rows = list(csv.DictReader((out / "gradebook.csv").open()))
    assert len(rows) == 5 and {"e01_1", "e01_2", "e01_3", "e01_4 (rubric)"} <= set(rows[0])
    feedback = {p.name: p.read_text() for p in (out / "feedback").glob("*.md")}
    assert len(feedback) == 5
    note = feedback[f"mistaken_{lesson}.md"]
    assert "per 100 rooms" in note and "e01_4" in note  # names the mistake; rubric part listed
    assert "not solved yet" in feedback[f"untouched_{lesson}.md"]
    assert not list(out.rglob(".*.partial"))
    json.dumps([g.scores for g in graded])  # plain numbers


def test_a_hung_run_is_killed_with_its_kernel_and_graded_again(release, tmp_path):
    lesson = "01_scenes_and_data"
    marker = tmp_path / "first_kernel.pid"
    nb = nbformat.v4.new_notebook(
        cells=[
            nbformat.v4.new_code_cell(
                "import os, pathlib, time\n"
                f"marker = pathlib.Path({str(marker)!r})\n"
                "if not marker.exists():\n"
                "    marker.write_text(str(os.getpid()))\n"
                "    time.sleep(3600)  # the first run hangs\n"
                "answer = 42"
            )
        ],
        metadata={"otter": {"assignment_name": lesson}},
    )
    subs = tmp_path / "submissions"
    subs.mkdir()
    nbformat.write(nb, subs / f"hangs_once_{lesson}.ipynb")
    # killed after the time limit, then run again: graded (no exercise done, so 0 points)
    (g,) = course.grade_folder(subs, release / "autograder", tmp_path / "grades", timeout=45)
    assert g.status == "graded" and g.total == 0 and g.max_total > 0
    first_kernel = int(marker.read_text())
    assert not psutil.pid_exists(first_kernel) or (
        psutil.Process(first_kernel).status() == psutil.STATUS_ZOMBIE
    )
    # with one attempt the same hang scores zero, and the reason is in the gradebook
    marker.unlink()
    (g,) = course.grade_folder(
        subs, release / "autograder", tmp_path / "grades", timeout=45, attempts=1
    )
    assert g.status == "timed out after 45 s" and g.total == 0
