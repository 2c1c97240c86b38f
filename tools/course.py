"""The course's tooling: student copies, the autograder bundles and grading, on otter-grader.

The lessons ``notebooks/NN_*.ipynb`` are the one source of every exercise. They are written in
otter-grader's assignment format (``docs/course.md`` says how): each exercise is a question
block with an id and points, a solution, public tests (visible to the student, run by
``grader.check``) and hidden tests (only in the autograder). From them:

    python tools/course.py student [--force]        # notebooks/student/NN_*.ipynb (make lab)
    python tools/course.py assign [--out dist]      # student/, autograder/ (zips), solutions/
    python tools/course.py grade SUBMISSIONS [--autograder dist/autograder] [--out grades]
    python tools/course.py table                    # the exercise table of docs/course.md
    python tools/course.py check                    # every question well formed

``student`` never overwrites a copy that exists (a student's work); ``--force`` does. ``grade``
runs ``otter run`` once per submitted notebook in its own process with a time limit, so a
submission that crashes, hangs or kills its kernel scores zero and never stops the others. It
writes ``gradebook.csv`` (one row per submission, one column per question) and one feedback
file per submission, each renamed into place only when complete. Grading runs the lessons in
their fast configuration (``GRAINS_FAST=1``) unless ``--full`` is given.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
import psutil
import yaml
from tqdm import tqdm

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"
STUDENT = NOTEBOOKS / "student"
DIST = REPO / "dist"
GRADE_TIMEOUT_S = 900  # one submission, the whole lesson executed
GRADE_ATTEMPTS = 2  # runs of a submission that times out before it scores zero
QUESTION_ID = re.compile(r"^e\d\d_\d+$")  # e06_2: lesson 06, exercise 2


class CourseError(ValueError):
    """A lesson or a submission is not what the course expects (names file and cell)."""


# --------------------------------------------------------------------------- lessons


def lesson_paths(folder: Path = NOTEBOOKS) -> list[Path]:
    """The lesson notebooks ``NN_*.ipynb`` directly inside ``folder``, in order."""
    return sorted(p for p in folder.glob("[0-9][0-9]_*.ipynb") if p.is_file())


def raw_config(cell, marker: str) -> dict | None:
    """The YAML under ``marker`` in a raw cell (``# BEGIN QUESTION`` ...), else None."""
    if cell.cell_type != "raw":
        return None
    lines = cell.source.strip().splitlines()
    if not lines or lines[0].strip().upper() != marker:
        return None
    return yaml.safe_load("\n".join(lines[1:])) or {}


@dataclass
class Question:
    """One exercise of a lesson: its id, points, kind and tests."""

    lesson: str
    name: str
    points: float
    manual: bool
    title: str
    public: int = 0
    hidden: int = 0
    cells: list[int] = field(default_factory=list)

    @property
    def kind(self) -> str:
        return "written (rubric)" if self.manual else "code (autograded)"


def _title(cell) -> str:
    """The exercise's name from its heading: "Exercise 2 (`e01_2`, 1 point): x" gives "x"."""
    for line in cell.source.splitlines():
        text = re.sub(r"\*\*", "", line.strip().lstrip("#").strip())
        if text:
            return re.sub(r"^Exercise\s*\d+\s*(\([^)]*\))?\s*:\s*", "", text)
    return ""


def test_output_problem(source: str) -> str:
    """Why a test cell would print (otter runs tests as doctests: any output fails them)."""
    import ast

    try:
        tree = ast.parse(source)
    except SyntaxError as exc:
        return f"test cell does not parse: {exc.msg}"
    first = tree.body[0] if tree.body else None
    config = isinstance(first, ast.Expr) and isinstance(getattr(first, "value", None), ast.Constant)
    body = tree.body[1:] if config else tree.body
    if any(isinstance(node, ast.Expr) and not isinstance(node.value, ast.Call) for node in body):
        return "a bare expression in a test cell prints its value (assign it, or assert on it)"
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") in ("print", "display"):
            return "a test cell must not print (otter compares its output with nothing)"
    return ""


def questions(path: Path) -> list[Question]:
    """Every question block of one lesson, checked for form (raises :class:`CourseError`)."""
    nb = nbformat.read(path, as_version=4)
    found: list[Question] = []
    current: Question | None = None
    in_tests = False
    where = path.name
    for i, cell in enumerate(nb.cells, start=1):
        text = cell.source.strip().upper() if cell.cell_type == "raw" else ""
        begin = raw_config(cell, "# BEGIN QUESTION")
        if begin is not None:
            if current is not None:
                raise CourseError(f"{where}, cell {i}: BEGIN QUESTION inside {current.name}")
            name = str(begin.get("name", ""))
            if not QUESTION_ID.match(name) or name[1:3] != path.name[:2]:
                raise CourseError(
                    f"{where}, cell {i}: question name {name!r} is not e{path.name[:2]}_<k>"
                )
            if "points" not in begin:
                raise CourseError(f"{where}, cell {i}: question {name} has no points")
            current = Question(
                path.stem, name, float(begin["points"]), bool(begin.get("manual")), ""
            )
            current.cells.append(i)
            continue
        if text == "# END QUESTION":
            if current is None:
                raise CourseError(f"{where}, cell {i}: END QUESTION without BEGIN QUESTION")
            if not current.manual and current.public + current.hidden == 0:
                raise CourseError(f"{where}: question {current.name} has no tests")
            if not current.manual and current.hidden == 0:
                raise CourseError(f"{where}: question {current.name} has no hidden test")
            found.append(current)
            current = None
            continue
        if current is None:
            continue
        current.cells.append(i)
        if text == "# BEGIN TESTS":
            in_tests = True
        elif text == "# END TESTS":
            in_tests = False
        elif in_tests and cell.cell_type == "code":
            problem = test_output_problem(cell.source)
            if problem:
                raise CourseError(f"{where}, cell {i} ({current.name}): {problem}")
            if re.search(r"hidden:\s*true", cell.source.split("# END TEST CONFIG")[0]):
                current.hidden += 1
            else:
                current.public += 1
        elif cell.cell_type == "markdown" and not current.title:
            current.title = _title(cell)
    if current is not None:
        raise CourseError(f"{where}: question {current.name} is never closed")
    names = [q.name for q in found]
    if len(set(names)) != len(names):
        raise CourseError(f"{where}: question names repeat: {names}")
    return found


def all_questions(paths: list[Path] | None = None) -> list[Question]:
    return [q for p in paths or lesson_paths() for q in questions(p)]


# --------------------------------------------------------------------------- otter assign


def _kill_tree(pid: int) -> None:
    """Kill a process and everything it started, the kernels of its own sessions included."""
    try:
        root = psutil.Process(pid)
        family = [*root.children(recursive=True), root]
    except psutil.NoSuchProcess:
        return
    for proc in family:
        try:
            proc.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(family, timeout=10)


def _otter(*args: str, cwd: Path | None = None, env: dict | None = None, timeout=None):
    """``python -m otter ARGS``; past ``timeout`` seconds, otter and the kernel it started are
    killed and ``subprocess.TimeoutExpired`` carries what they had printed."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "otter", *args],
            cwd=cwd,
            env=env,
            stdout=out,
            stderr=err,
        )
        try:
            proc.wait(timeout=timeout)
            timed_out = False
        except subprocess.TimeoutExpired:
            _kill_tree(proc.pid)
            proc.wait()
            timed_out = True
        out.seek(0)
        err.seek(0)
        printed, errors = out.read(), err.read()
    if timed_out:
        raise subprocess.TimeoutExpired(proc.args, timeout, printed, errors)
    return subprocess.CompletedProcess(proc.args, proc.returncode, printed, errors)


def assign_one(path: Path, out: Path, run_tests: bool = False) -> tuple[Path, Path]:
    """``otter assign`` one lesson into a scratch folder; return (student copy, autograder zip)."""
    path, out = path.resolve(), out.resolve()
    scratch = Path(tempfile.mkdtemp(prefix=f".assign_{path.stem}_", dir=out))
    args = ["assign", "--no-pdfs"] + ([] if run_tests else ["--no-run-tests"])
    done = _otter(*args, str(path), str(scratch / "dist"), cwd=path.parent)
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        shutil.rmtree(scratch, ignore_errors=True)
        raise CourseError(f"{path.name}: otter assign failed: {tail[0]}")
    student = scratch / "dist" / "student" / path.name
    zips = sorted((scratch / "dist" / "autograder").glob("*.zip"))
    if not student.exists() or len(zips) != 1:
        raise CourseError(f"{path.name}: otter assign wrote no student copy or autograder")
    return student, zips[0]


def solutions_of(student: Path) -> Path:
    """The solved student-form notebook otter assign writes beside the autograder."""
    return student.parents[1] / "autograder" / student.name


def _replace(src: Path, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.partial")
    shutil.copyfile(src, tmp)
    tmp.replace(target)


def tidy_student(path: Path) -> None:
    """Put otter's init cell after the lesson's title (otter writes it first)."""
    nb = nbformat.read(path, as_version=4)
    if nb.cells and "otter.Notebook(" in nb.cells[0].source and len(nb.cells) > 1:
        init = nb.cells.pop(0)
        nb.cells.insert(1, init)
        nbformat.write(nb, path)


def make_students(out: Path = STUDENT, force: bool = False, paths: list[Path] | None = None):
    """Write the student copies; a copy that exists is kept unless ``force``."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for path in paths or lesson_paths():
        target = out / path.name
        if target.exists() and not force:
            print(f"{target}: kept (exists; --force replaces it)")
            continue
        student, _ = assign_one(path, out)
        tidy_student(student)
        _replace(student, target)
        shutil.rmtree(student.parents[2], ignore_errors=True)
        written.append(target)
        print(f"{target}: {len(questions(path))} exercise(s)")
    return written


def make_assign(out: Path = DIST, paths: list[Path] | None = None, run_tests: bool = False):
    """The release: ``out/student/NN.ipynb`` and ``out/autograder/NN.zip`` for every lesson."""
    out.mkdir(parents=True, exist_ok=True)
    for path in paths or lesson_paths():
        student, bundle = assign_one(path, out, run_tests=run_tests)
        tidy_student(student)
        _replace(student, out / "student" / path.name)
        _replace(bundle, out / "autograder" / f"{path.stem}.zip")
        _replace(solutions_of(student), out / "solutions" / path.name)
        shutil.rmtree(student.parents[2], ignore_errors=True)
        qs = questions(path)
        print(
            f"{path.stem}: {len(qs)} question(s), {sum(q.points for q in qs):g} points "
            f"-> {out / 'student' / path.name}, {out / 'autograder' / (path.stem + '.zip')}"
        )


# --------------------------------------------------------------------------- grading


def assignment_of(submission: Path, known: list[str]) -> str:
    """Which lesson a submitted notebook is: otter's metadata, the ASSIGNMENT CONFIG cell of a
    teacher copy, else the longest lesson name in the file name."""
    try:
        nb = nbformat.reads(submission.read_text(encoding="utf-8"), as_version=4)
    except Exception as exc:  # any unreadable file: not a notebook
        raise CourseError(f"{submission.name}: not a notebook ({exc.__class__.__name__})") from exc
    name = nb.get("metadata", {}).get("otter", {}).get("assignment_name")
    for cell in nb.cells:
        config = raw_config(cell, "# ASSIGNMENT CONFIG")
        if not name and config:
            name = config.get("name")
    if name:
        return str(name)
    matches = sorted((k for k in known if k in submission.name), key=len)
    if matches:
        return matches[-1]
    raise CourseError(f"{submission.name}: cannot tell which lesson it is (no otter metadata)")


@dataclass
class Graded:
    """The outcome of grading one submission."""

    submission: str
    assignment: str
    status: str  # "graded", or what went wrong
    scores: dict[str, float]
    possible: dict[str, float]
    messages: dict[str, list[str]]

    @property
    def total(self) -> float:
        return sum(self.scores.values())

    @property
    def max_total(self) -> float:
        return sum(self.possible.values())


def _case_messages(output: str) -> list[str]:
    """The failed cases of one question, from otter's output: message, else the assertion."""
    failed = []
    blocks = re.split(r"\n\s*(?=\S+ - \d+ (?:message|result):)", output)
    messages: dict[str, str] = {}
    for block in blocks:
        head = re.match(r"\s*(\S+ - \d+) (message|result):", block)
        if not head:
            continue
        case, kind = head.groups()
        if kind == "message":
            messages[case] = block.split("message:", 1)[1].strip().splitlines()[0]
        elif "Test case failed" in block:
            errors = re.findall(r"^\s*(\w*Error: .+|\w*Error)\s*$", block, re.M)
            failed.append(messages.get(case) or (errors[-1].strip() if errors else "failed"))
    unsolved = [m for m in failed if m.startswith("not solved yet")]
    return unsolved or failed


def _last_line(exc: subprocess.TimeoutExpired) -> str:
    lines = f"{exc.stderr or ''}\n{exc.stdout or ''}".strip().splitlines()
    return f" (last printed: {lines[-1][:200]})" if lines else " (nothing printed)"


def grade_one(
    submission: Path,
    autograder: Path,
    full: bool = False,
    timeout=GRADE_TIMEOUT_S,
    attempts: int = GRADE_ATTEMPTS,
):
    """Grade one notebook with ``otter run`` in a child process; never raises on its content.
    A run past ``timeout`` is killed with its kernel and run again, ``attempts`` runs in all: a
    kernel now and then never answers a cell, and one such hang must not cost a student the
    grade (a notebook that really loops costs ``attempts`` time-outs)."""
    try:
        lesson = assignment_of(submission, [z.stem for z in autograder.glob("*.zip")])
    except CourseError as exc:
        return Graded(submission.name, "?", f"not graded: {exc}", {}, {}, {})
    bundle = autograder / f"{lesson}.zip"
    if not bundle.exists():
        return Graded(
            submission.name, lesson, f"not graded: no autograder {bundle.name}", {}, {}, {}
        )
    possible = _possible(bundle)
    zero = dict.fromkeys(possible, 0.0)
    with tempfile.TemporaryDirectory(prefix="grade_") as work:
        work = Path(work)
        copy = work / f"{lesson}.ipynb"
        nb = nbformat.reads(submission.read_text(encoding="utf-8"), as_version=4)
        nb.metadata.setdefault("otter", {})["assignment_name"] = lesson  # lost when cells move
        nbformat.write(nb, copy)
        env = dict(os.environ, GRAINS_FAST="0" if full else "1", MPLBACKEND="Agg")
        env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
        for attempt in range(1, attempts + 1):
            try:
                done = _otter(
                    "run",
                    "--no-logo",
                    "-a",
                    str(bundle.resolve()),
                    "-o",
                    str(work),
                    str(copy),
                    cwd=work,
                    env=env,
                    timeout=timeout,
                )
                break
            except subprocess.TimeoutExpired as exc:
                if attempt == attempts:
                    times = f"{attempts} times " if attempts > 1 else ""
                    why = f"timed out {times}after {timeout} s"
                    return Graded(submission.name, lesson, why, zero, possible, {})
                tqdm.write(
                    f"{submission.name}: timed out after {timeout} s{_last_line(exc)}; "
                    f"grading it again ({attempt + 1} of {attempts})",
                    file=sys.stderr,
                )
        results = work / "results.json"
        if done.returncode != 0 or not results.exists():
            lines = (done.stderr or done.stdout or "").strip().splitlines()
            why = lines[-1] if lines else f"exit status {done.returncode}"
            return Graded(submission.name, lesson, f"grading failed: {why}", zero, possible, {})
        data = json.loads(results.read_text())
    scores, messages = dict(zero), {}
    for test in data.get("tests", []):
        name = test.get("name")
        if name in possible:
            scores[name] = float(test.get("score") or 0.0)
            if scores[name] < possible[name]:
                messages[name] = _case_messages(test.get("output", ""))
    return Graded(submission.name, lesson, "graded", scores, possible, messages)


def _possible(bundle: Path) -> dict[str, float]:
    """Question -> points of the autograded questions in an autograder zip."""
    points = {}
    with zipfile.ZipFile(bundle) as z:
        for name in sorted(z.namelist()):
            if name.startswith("tests/") and name.endswith(".py"):
                text = z.read(name).decode()
                match = re.search(r"'points':\s*([\d.]+)", text)
                points[Path(name).stem] = float(match.group(1)) if match else 1.0
    return points


def feedback_text(g: Graded, manual: list[Question]) -> str:
    """The feedback a student gets: score per question, what failed, what is graded by hand."""
    out = io.StringIO()
    out.write(f"# Feedback: {g.submission} ({g.assignment})\n\n")
    if g.status != "graded":
        out.write(
            f"**{g.status}.** Autograded questions score 0; fix the notebook and resubmit.\n\n"
        )
    out.write(f"Autograded score: {g.total:g} / {g.max_total:g}\n\n")
    out.write("| question | score | what failed |\n|---|---|---|\n")
    for name in g.possible:
        failed = "; ".join(g.messages.get(name, [])) or (
            "" if g.scores[name] == g.possible[name] else "-"
        )
        out.write(f"| {name} | {g.scores[name]:g} / {g.possible[name]:g} | {failed} |\n")
    if manual:
        out.write("\nGraded by hand with the rubric in the teacher copy:\n\n")
        for q in manual:
            out.write(f"- {q.name} ({q.points:g} points): {q.title}\n")
    return out.getvalue()


def _write_atomic(target: Path, text: str) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.partial")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(target)


def grade_folder(
    submissions: Path,
    autograder: Path,
    out: Path,
    full: bool = False,
    timeout=GRADE_TIMEOUT_S,
    attempts: int = GRADE_ATTEMPTS,
) -> list[Graded]:
    """Grade every ``*.ipynb`` under ``submissions``; write the gradebook and the feedback."""
    paths = sorted(p for p in submissions.rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)
    if not paths:
        raise CourseError(f"{submissions}: no submitted notebooks (*.ipynb)")
    by_lesson = {p.stem: [q for q in questions(p) if q.manual] for p in lesson_paths()}
    graded = []
    for path in tqdm(paths, desc="grading", unit="notebook", file=sys.stderr):
        g = grade_one(path, autograder, full=full, timeout=timeout, attempts=attempts)
        g.submission = str(path.relative_to(submissions))
        graded.append(g)
        name = g.submission.replace(os.sep, "__").removesuffix(".ipynb")
        _write_atomic(
            out / "feedback" / f"{name}.md", feedback_text(g, by_lesson.get(g.assignment, []))
        )
    columns = sorted({q for g in graded for q in g.possible})
    by_hand = sorted({q.name for g in graded for q in by_lesson.get(g.assignment, [])})
    buf = io.StringIO()
    writer = csv.writer(buf)
    header = [*columns, *(f"{q} (rubric)" for q in by_hand)]
    writer.writerow(["submission", "assignment", "status", "score", "max_score", *header])
    for g in graded:
        row = [g.scores.get(c, "") for c in columns] + [""] * len(by_hand)
        writer.writerow(
            [g.submission, g.assignment, g.status, f"{g.total:g}", f"{g.max_total:g}", *row]
        )
    _write_atomic(out / "gradebook.csv", buf.getvalue())
    return graded


# --------------------------------------------------------------------------- the table


def exercise_table(paths: list[Path] | None = None) -> str:
    """The markdown table of every exercise: lesson, id, title, type, points."""
    rows = ["| lesson | id | exercise | type | points |", "|---|---|---|---|---|"]
    for q in all_questions(paths):
        rows.append(f"| {q.lesson} | `{q.name}` | {q.title} | {q.kind} | {q.points:g} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("student", help="write the student copies (make lab)")
    p.add_argument("--out", type=Path, default=STUDENT)
    p.add_argument("--force", action="store_true", help="replace copies that exist")
    p.add_argument("lessons", nargs="*", type=Path)
    p = sub.add_parser("assign", help="student release and autograder bundles")
    p.add_argument("--out", type=Path, default=DIST)
    p.add_argument("--run-tests", action="store_true", help="let otter run the solutions too")
    p.add_argument("lessons", nargs="*", type=Path)
    p = sub.add_parser("grade", help="grade a folder of submitted notebooks")
    p.add_argument("submissions", type=Path)
    p.add_argument("--autograder", type=Path, default=DIST / "autograder")
    p.add_argument("--out", type=Path, default=REPO / "grades")
    p.add_argument("--full", action="store_true", help="run lessons in full, not GRAINS_FAST")
    p.add_argument("--timeout", type=int, default=GRADE_TIMEOUT_S, help="seconds per notebook")
    p.add_argument(
        "--attempts",
        type=int,
        default=GRADE_ATTEMPTS,
        help="runs of a notebook that times out before it scores zero",
    )
    sub.add_parser("table", help="print the exercise table")
    sub.add_parser("check", help="check every question block")
    args = parser.parse_args(argv)
    try:
        if args.command == "student":
            make_students(args.out, force=args.force, paths=args.lessons or None)
        elif args.command == "assign":
            make_assign(args.out, paths=args.lessons or None, run_tests=args.run_tests)
        elif args.command == "grade":
            if not args.submissions.is_dir():
                raise CourseError(f"{args.submissions}: not a folder of submissions")
            if not args.autograder.is_dir():
                raise CourseError(f"{args.autograder}: no autograder bundles (run make assign)")
            graded = grade_folder(
                args.submissions, args.autograder, args.out, args.full, args.timeout, args.attempts
            )
            for g in graded:
                print(f"{g.submission}: {g.total:g} / {g.max_total:g} ({g.status})")
            print(f"wrote {args.out / 'gradebook.csv'} and {len(graded)} feedback file(s)")
        elif args.command == "table":
            print(exercise_table())
        elif args.command == "check":
            qs = all_questions()
            print(
                f"{len(lesson_paths())} lessons, {len(qs)} questions, "
                f"{sum(q.points for q in qs):g} points, well formed"
            )
    except CourseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
