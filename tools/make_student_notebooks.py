"""Make the student copies of the lessons: solutions replaced by ``NotImplementedError``.

Every exercise cell of ``notebooks/NN_*.ipynb`` holds its solution between a line
``# BEGIN SOLUTION`` and a line ``# END SOLUTION``. This script writes
``notebooks/student/NN_*.ipynb`` (git-ignored) where each such block becomes one line
``raise NotImplementedError("Exercise: ...")`` at the indentation of the ``BEGIN`` line; the
rest of the cell is kept. Outputs are cleared in the copies.

    python tools/make_student_notebooks.py            # write the student copies
    python tools/make_student_notebooks.py --check    # only verify every marker pair

Taught in: notebooks/00_welcome.ipynb (how the exercises work).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import nbformat

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"
BEGIN = re.compile(r"^(?P<indent>[ \t]*)# BEGIN SOLUTION(?P<rest>.*)$")
END = re.compile(r"^(?P<indent>[ \t]*)# END SOLUTION\s*$")


class MarkerError(ValueError):
    """A solution marker pair is malformed (names the notebook, the cell and the line)."""


def lesson_paths(folder: Path = NOTEBOOKS) -> list[Path]:
    """The lesson notebooks ``NN_*.ipynb`` directly inside ``folder``, in order."""
    return sorted(p for p in folder.glob("[0-9][0-9]_*.ipynb") if p.is_file())


def check_cell(source: str, where: str) -> list[str]:
    """Every problem with the markers of one cell's source (empty when well formed)."""
    problems = []
    open_line = None
    open_indent = ""
    for number, line in enumerate(source.splitlines(), start=1):
        begin, end = BEGIN.match(line), END.match(line)
        if "SOLUTION" in line and "#" in line and not (begin or end):
            if re.search(r"#\s*(BEGIN|END)\s+SOLUTION", line):
                problems.append(f"{where}, line {number}: malformed marker {line.strip()!r}")
        if begin:
            if open_line is not None:
                problems.append(
                    f"{where}, line {number}: BEGIN SOLUTION inside the block opened "
                    f"at line {open_line}"
                )
            open_line, open_indent = number, begin["indent"]
        elif end:
            if open_line is None:
                problems.append(f"{where}, line {number}: END SOLUTION without BEGIN SOLUTION")
            else:
                if end["indent"] != open_indent:
                    problems.append(
                        f"{where}, line {number}: END SOLUTION indented differently from "
                        f"BEGIN SOLUTION at line {open_line}"
                    )
                if number == open_line + 1:
                    problems.append(f"{where}, line {open_line}: empty solution block")
                open_line = None
    if open_line is not None:
        problems.append(f"{where}, line {open_line}: BEGIN SOLUTION is never closed")
    return problems


def exercise_message(hint: str, title: str) -> str:
    """The text of the ``NotImplementedError``: always starts with "Exercise"."""
    text = (hint or title).strip()
    if re.match(r"exercise\s*\d", text, re.I):  # "Exercise 2: chairs at desks"
        return text
    if not text or re.fullmatch(r"exercises?:?", text, re.I):  # a bare "Exercises" heading
        return "Exercise: write your solution here"
    return f"Exercise: {text}"


def strip_solutions(source: str, title: str = "") -> tuple[str, int]:
    """Replace each marked block by ``raise NotImplementedError``; return (source, count).

    Text after ``# BEGIN SOLUTION`` on the marker line, if any, becomes the hint in the
    message; otherwise ``title`` (the exercise's heading) does.
    """
    out, inside, count = [], False, 0
    for line in source.splitlines():
        begin, end = BEGIN.match(line), END.match(line)
        if begin and not inside:
            inside, count = True, count + 1
            message = exercise_message(begin["rest"].strip(" :-"), title)
            out.append(f"{begin['indent']}raise NotImplementedError({message!r})")
        elif end and inside:
            inside = False
        elif not inside:
            out.append(line)
    return "\n".join(out), count


def exercise_title(cells: list, index: int) -> str:
    """A short name for the exercise in cell ``index``: the nearest heading above it."""
    for cell in reversed(cells[:index]):
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.lstrip().startswith("#"):
                    return line.lstrip("# ").strip()
    return ""


def check_notebook(path: Path) -> list[str]:
    """Every marker problem in one notebook (cells are numbered from 1)."""
    nb = nbformat.read(path, as_version=4)
    problems = []
    for i, cell in enumerate(nb.cells, start=1):
        if cell.cell_type == "code":
            problems += check_cell(cell.source, f"{path.name}, cell {i}")
        elif re.search(r"#\s*(BEGIN|END) SOLUTION", cell.source):
            problems.append(f"{path.name}, cell {i}: solution marker in a {cell.cell_type} cell")
    return problems


def make_student(path: Path, out_dir: Path) -> int:
    """Write the student copy of ``path`` into ``out_dir``; return the number of exercises."""
    nb = nbformat.read(path, as_version=4)
    total = 0
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        title = exercise_title(nb.cells, i)
        cell.source, count = strip_solutions(cell.source, title)
        total += count
        cell.outputs, cell.execution_count = [], None
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / path.name
    tmp = target.with_suffix(".ipynb.tmp")
    nbformat.write(nb, tmp)
    tmp.replace(target)
    return total


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only verify the markers")
    parser.add_argument("--notebooks", type=Path, default=NOTEBOOKS, help="lesson folder")
    parser.add_argument("--out", type=Path, default=None, help="default: <notebooks>/student")
    args = parser.parse_args(argv)
    paths = lesson_paths(args.notebooks)
    problems = [p for path in paths for p in check_notebook(path)]
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 1
    if args.check:
        print(f"{len(paths)} notebooks, solution markers well formed")
        return 0
    out_dir = args.out or args.notebooks / "student"
    for path in paths:
        count = make_student(path, out_dir)
        print(f"{out_dir / path.name}: {count} exercise(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
