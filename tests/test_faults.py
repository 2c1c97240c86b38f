"""Every command against bad files, bad arguments, interrupts and generated scenes.

Each refused run must: exit non-zero, say why in one line on stderr (no traceback), leave
every existing file exactly as it was and leave no temporary file behind. Most runs call
``grains_lite.cli.main`` in this process; the interrupts and the closed pipe run the command
in a child process (``python -m grains_lite.cli``).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grains_lite.cli import main
from grains_lite.scenes.format import MAX_OBJECTS, check_scene_dict, save_scenes, scene_from_dict
from grains_lite.scenes.synth import generate_scene, generate_scenes

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """Good scenes, a tiny checkpoint, and one bad file of every kind."""
    from model_helpers import tiny_config

    from grains_lite.model.train import train_model, trees_of_scenes

    d = tmp_path_factory.mktemp("faults_inputs")
    scenes = generate_scenes("bedroom", 6, seed=5)
    save_scenes(d / "good.jsonl", scenes)
    train_model(
        trees_of_scenes(scenes), "bedroom", d / "m.pt", 1, cfg=tiny_config(), batch_size=3,
        show_progress=False,
    )  # fmt: skip
    one = scenes[0].to_dict()
    line = json.dumps(one)

    def variant(change) -> str:
        d2 = json.loads(line)
        change(d2)
        return json.dumps(d2)

    bad = {
        "empty": "",
        "truncated": line[: len(line) // 2],
        "wrong_shape": variant(lambda s: s["objects"][0].update(center=[0.0, 1.0])),
        "nan": line.replace(str(one["objects"][0]["size"][0]), "NaN", 1),
        "huge": variant(lambda s: s["objects"][-1].update(size=[1e308, 1.0, 1.0])),
        "too_many_objects": variant(
            lambda s: s["objects"].extend([s["objects"][-1]] * (MAX_OBJECTS + 1))
        ),
    }
    files = {}
    for kind, text in bad.items():
        files[kind] = d / f"{kind}.jsonl"
        files[kind].write_text(text + ("\n" if text else ""))
    files["binary"] = d / "binary.jsonl"
    files["binary"].write_bytes(bytes(range(256)) * 4)
    files["bad_gzip"] = d / "bad.jsonl.gz"
    files["bad_gzip"].write_bytes(b"not gzip at all\n")
    files["directory"] = d / "folder"
    files["directory"].mkdir()
    files["missing"] = d / "missing.jsonl"
    ckpt = d / "m.pt"
    raw = ckpt.read_bytes()
    checkpoints = {k: v for k, v in files.items() if k in ("missing", "empty", "directory")}
    checkpoints["binary"] = files["binary"]
    checkpoints["truncated"] = d / "truncated.pt"
    checkpoints["truncated"].write_bytes(raw[: len(raw) // 2])
    checkpoints["wrong_shape"] = d / "foreign.pt"
    torch.save({"weights": [1, 2, 3]}, checkpoints["wrong_shape"])
    state = torch.load(ckpt, weights_only=True)
    first = next(iter(state["model"]))
    state["model"][first] = torch.full_like(state["model"][first], float("nan"))
    checkpoints["nan"] = d / "nan.pt"
    torch.save(state, checkpoints["nan"])
    return {"dir": d, "good": d / "good.jsonl", "ckpt": ckpt, "scenes": files, "ckpts": checkpoints}


@pytest.fixture
def outdir(tmp_path):
    """A folder of existing outputs, each holding known bytes."""
    for name in ("r.png", "t.json", "m.pt", "m.log.jsonl", "x.obj", "s.jsonl", "trees.json"):
        (tmp_path / name).write_bytes(f"old {name}\n".encode())
    for folder in ("g", "rep"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "kept.txt").write_text("old\n")
    return tmp_path


def snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*.tmp")]


def assert_refused(rc: int, err: str, before: dict, folder: Path, command: str) -> None:
    assert rc != 0, f"{command}: exit 0"
    assert "Traceback" not in err, err
    lines = [x for x in err.splitlines() if x.strip()]
    if command == "validate" and rc == 1 and not lines:
        pass  # validate's problems are its report, on stdout
    else:
        assert len(lines) == 1, f"{command}: stderr is {lines}"
    assert snapshot(folder) == before, f"{command}: an existing file changed"
    assert temporaries(folder) == [], f"{command}: temporary files left"


def run_main(capsys, argv: list) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    got = capsys.readouterr()
    return rc, got.out, got.err


# --- bad input files, every command that reads one -------------------------------------------


def train_argv(data, out, *extra) -> list:
    """``train`` on ``data`` for one epoch (unless ``extra`` says otherwise), to ``out``."""
    epochs = [] if "--epochs" in extra else ["--epochs", "1"]
    return ["train", "--room", "bedroom", "--data", data, *epochs, *extra, "--out", out]


SCENE_COMMANDS = {
    "validate": lambda f, o, i: ["validate", f],
    "render": lambda f, o, i: ["render", f, "--out", o / "r.png", "--top-down"],
    "hierarchy": lambda f, o, i: ["hierarchy", f, "--out", o / "t.json"],
    "export-grains": lambda f, o, i: ["export-grains", f, "--out", o / "g"],
    "export": lambda f, o, i: ["export", f, "--out", o / "x.obj"],
    "train": lambda f, o, i: train_argv(f, o / "m.pt"),
    "evaluate --samples": lambda f, o, i: ["evaluate", "--samples", f, "--reference", i["good"]],
    "evaluate --reference": lambda f, o, i: ["evaluate", "--samples", i["good"], "--reference", f],
    "evaluate --train": lambda f, o, i: [
        "evaluate",
        "--samples",
        i["good"],
        "--reference",
        i["good"],
        "--train",
        f,
    ],  # fmt: skip
    "complete --partial": lambda f, o, i: [
        "complete",
        "--checkpoint",
        i["ckpt"],
        "--partial",
        f,
        "-k",
        "1",
        "--out",
        o / "s.jsonl",
    ],  # fmt: skip
    "report --reference": lambda f, o, i: [
        "report",
        "--checkpoint",
        i["ckpt"],
        "--reference",
        f,
        "-n",
        "4",
        "--out",
        o / "rep",
    ],  # fmt: skip
}
SCENE_FAULTS = [
    "missing", "empty", "directory", "binary", "bad_gzip", "truncated", "wrong_shape", "nan",
    "huge", "too_many_objects",
]  # fmt: skip
SCENE_ALLOWED: set[tuple[str, str]] = set()  # every fault is refused by every command


@pytest.mark.parametrize("fault", SCENE_FAULTS)
@pytest.mark.parametrize("command", list(SCENE_COMMANDS))
def test_bad_scene_file(inputs, outdir, capsys, command, fault):
    if (command, fault) in SCENE_ALLOWED:
        pytest.skip("not a fault for this command")
    argv = SCENE_COMMANDS[command](inputs["scenes"][fault], outdir, inputs)
    before = snapshot(outdir)
    rc, _, err = run_main(capsys, argv)
    assert_refused(rc, err, before, outdir, command.split()[0])


CHECKPOINT_COMMANDS = {
    "sample": lambda f, o, i: ["sample", "--checkpoint", f, "-n", "3", "--out", o / "s.jsonl"],
    "bench": lambda f, o, i: ["bench", "--checkpoint", f],
    "report": lambda f, o, i: [
        "report",
        "--checkpoint",
        f,
        "--reference",
        i["good"],
        "-n",
        "4",
        "--out",
        o / "rep",
    ],  # fmt: skip
    "train --resume": lambda f, o, i: train_argv(i["good"], f, "--resume"),
    "complete": lambda f, o, i: [
        "complete",
        "--checkpoint",
        f,
        "--partial",
        i["good"],
        "-k",
        "1",
        "--out",
        o / "s.jsonl",
    ],  # fmt: skip
}
CHECKPOINT_FAULTS = ["missing", "empty", "directory", "binary", "truncated", "wrong_shape", "nan"]


@pytest.mark.parametrize("fault", CHECKPOINT_FAULTS)
@pytest.mark.parametrize("command", list(CHECKPOINT_COMMANDS))
def test_bad_checkpoint(inputs, outdir, capsys, command, fault):
    if command == "train --resume" and fault in ("missing", "directory"):
        pytest.skip("--resume without a checkpoint starts afresh; a folder is a bad --out")
    path = inputs["ckpts"][fault]
    if command == "train --resume":  # the checkpoint is also the output: work on a copy
        if path.exists():
            (outdir / "resume.pt").write_bytes(path.read_bytes())
            path = outdir / "resume.pt"
    argv = CHECKPOINT_COMMANDS[command](path, outdir, inputs)
    before = snapshot(outdir)
    rc, _, err = run_main(capsys, argv)
    assert_refused(rc, err, before, outdir, command.split()[0])


@pytest.mark.parametrize("fault", ["missing", "empty", "directory", "binary", "truncated"])
def test_bad_grains_files(inputs, outdir, capsys, fault):
    f = inputs["scenes"][fault]
    argv = ["import-grains", "--boxes", f, "--ops", f, "--relpos", f, "--room", "bedroom"]
    before = snapshot(outdir)
    rc, _, err = run_main(capsys, [*argv, "--out", outdir / "s.jsonl"])
    assert_refused(rc, err, before, outdir, "import-grains")


# --- bad arguments ---------------------------------------------------------------------------


def bad_arguments(i: dict, o: Path) -> dict[str, list]:
    good, ckpt = i["good"], i["ckpt"]
    train = ["train", "--room", "bedroom", "--data", good, "--out", o / "m.pt"]
    sample = ["sample", "--checkpoint", ckpt, "--out", o / "s.jsonl"]
    report = ["report", "--checkpoint", ckpt, "--reference", good, "--out", o / "rep"]
    return {
        "synth -n 0": ["synth", "--room", "bedroom", "-n", "0", "--out", o / "s.jsonl"],
        "synth -n 10**7": ["synth", "--room", "bedroom", "-n", "10000000", "--out", o / "s.jsonl"],
        "synth --seed -1": [
            "synth",
            "--room",
            "bedroom",
            "-n",
            "2",
            "--seed",
            "-1",
            "--out",
            o / "s.jsonl",
        ],  # fmt: skip
        "synth --out folder": ["synth", "--room", "bedroom", "-n", "2", "--out", o / "g"],
        "synth --out under a file": [
            "synth",
            "--room",
            "bedroom",
            "-n",
            "2",
            "--out",
            o / "r.png" / "s.jsonl",
        ],  # fmt: skip
        "sample -n 0": [*sample, "-n", "0"],
        "sample -n -3": [*sample, "-n", "-3"],
        "sample -n 10**7": [*sample, "-n", "10000000"],
        "sample -n 200000 --guide": [*sample, "-n", "200000", "--guide"],
        "sample --guide -1": [*sample, "-n", "2", "--guide", "-1"],
        "sample --seed x": [*sample, "-n", "2", "--seed", "x"],
        "sample --device cuda:7": [*sample, "-n", "2", "--device", "cuda:7"],
        "sample --device tpu": [*sample, "-n", "2", "--device", "tpu"],
        "sample --trees --resolve": [*sample, "-n", "2", "--trees", o / "trees.json", "--resolve"],
        "train --epochs 0": [*train, "--epochs", "0"],
        "train --batch-size 0": [*train, "--epochs", "1", "--batch-size", "0"],
        "train --batch-size -3": [*train, "--epochs", "1", "--batch-size", "-3"],
        "train --device cuda": [*train, "--epochs", "1", "--device", "cuda"],
        "train --out folder": [*train[:-1], o / "g", "--epochs", "1"],
        "train --data folder": train_argv(o, o / "m.pt"),
        "render --index 99": ["render", good, "--index", "99", "--out", o / "r.png"],
        "render --index -99": ["render", good, "--index", "-99", "--out", o / "r.png"],
        "render --out x.jpg": ["render", good, "--out", o / "r.jpg"],
        "export --index 6": ["export", good, "--index", "6", "--out", o / "x.obj"],
        "export --out x.stl": ["export", good, "--out", o / "x.stl"],
        "hierarchy --out folder": ["hierarchy", good, "--out", o / "g"],
        "export-grains --out file": ["export-grains", good, "--out", o / "r.png"],
        "export-grains --scale 0": ["export-grains", good, "--out", o / "g", "--scale", "0"],
        "import-grains --scale nan": [
            "import-grains",
            "--boxes",
            good,
            "--ops",
            good,
            "--relpos",
            good,
            "--room",
            "bedroom",
            "--scale",
            "nan",
            "--out",
            o / "s.jsonl",
        ],  # fmt: skip
        "bench --threads 0": ["bench", "--threads", "0"],
        "report -n 3": [*report, "-n", "3"],
        "report --realfake-epochs 0": [*report, "--realfake-epochs", "0"],
        "report --out file": [*report[:-1], o / "r.png"],
        "evaluate wrong room": ["evaluate", "--samples", i["office"], "--reference", good],
        "unknown command": ["frobnicate"],
    }


@pytest.fixture(scope="module")
def office(inputs):
    path = inputs["dir"] / "office.jsonl"
    save_scenes(path, generate_scenes("office", 2, seed=1))
    return path


ARGUMENT_CASES = list(bad_arguments({"good": "", "ckpt": "", "office": ""}, Path(".")))


@pytest.mark.parametrize("case", ARGUMENT_CASES)
def test_bad_argument(inputs, office, outdir, capsys, case):
    argv = bad_arguments({**inputs, "office": office}, outdir)[case]
    before = snapshot(outdir)
    rc, _, err = run_main(capsys, argv)
    assert rc == 2, (case, rc, err)
    assert_refused(rc, err, before, outdir, case.split()[0])


def test_debug_shows_the_traceback(inputs, outdir, capsys):
    argv = ["--debug", "export", inputs["good"], "--index", "9", "--out", outdir / "x.obj"]
    with pytest.raises(ValueError, match="index 9"):
        main([str(a) for a in argv])


# --- failures part way, interrupts, closed pipes ---------------------------------------------


def test_failure_after_writing_keeps_old_outputs(inputs, outdir, capsys, monkeypatch):
    """sample writes its scenes, then fails writing --trees: the scenes file stays as it was."""
    import grains_lite.model.sample as sample

    def broken(node):
        raise OSError(28, "No space left on device", str(outdir / "trees.json"))

    monkeypatch.setattr(sample, "tree_to_dict", broken)
    argv = ["sample", "--checkpoint", inputs["ckpt"], "-n", "3", "--out", outdir / "s.jsonl"]
    before = snapshot(outdir)
    rc, _, err = run_main(capsys, [*argv, "--trees", outdir / "trees.json"])
    assert_refused(rc, err, before, outdir, "sample")
    assert "No space left" in err


def _child(argv: list, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "grains_lite.cli", *map(str, argv)]
    return subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True, **kw)


def _wait_for_temporary(proc: subprocess.Popen, folder: Path, limit: float = 120.0) -> None:
    """Wait (not a timed assertion: only a guard against a hang) until the run has begun
    writing, which shows as a temporary file beside its output."""
    end = time.monotonic() + limit
    while not temporaries(folder):
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < end, "the run never began writing"
        time.sleep(0.05)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_sample_and_train(inputs, outdir, sig):
    runs = {
        "sample": [
            "sample",
            "--checkpoint",
            inputs["ckpt"],
            "-n",
            "900000",
            "--out",
            outdir / "s.jsonl",
        ],  # fmt: skip
        "train": train_argv(
            inputs["good"], outdir / "m.pt", "--epochs", "100000", "--batch-size", "3"
        ),
    }
    for name, argv in runs.items():
        before = snapshot(outdir)
        proc = _child(argv, stdout=subprocess.DEVNULL)
        _wait_for_temporary(proc, outdir)
        proc.send_signal(sig)
        err = proc.communicate(timeout=120)[1]
        assert proc.returncode == (130 if sig == signal.SIGINT else 143), err
        last = err.replace("\r", "\n").strip().splitlines()[-1]
        assert "existing files left as they were" in last and "Traceback" not in err, err
        assert snapshot(outdir) == before and temporaries(outdir) == [], name


def test_closed_pipe(inputs, tmp_path):
    many = tmp_path / "many.jsonl"
    many.write_text("{}\n" * 20000)
    proc = _child(["validate", many], stdout=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 141 and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err


# --- reruns ----------------------------------------------------------------------------------


def test_same_seed_same_bytes(inputs, tmp_path, capsys):
    """Two same-seed runs of each writing command give byte-identical files."""
    good = inputs["good"]
    for run in ("a", "b"):
        o = tmp_path / run
        argvs = [
            ["synth", "--room", "kitchen", "-n", "3", "--seed", "4", "--out", o / "s.jsonl.gz"],
            [
                "sample",
                "--checkpoint",
                inputs["ckpt"],
                "-n",
                "5",
                "--seed",
                "2",
                "--out",
                o / "x.jsonl",
                "--trees",
                o / "trees.json",
            ],  # fmt: skip
            ["hierarchy", good, "--out", o / "t.json"],
            [
                "report",
                "--checkpoint",
                inputs["ckpt"],
                "--reference",
                good,
                "-n",
                "8",
                "--seed",
                "3",
                "--out",
                o / "rep",
            ],  # fmt: skip
            ["export", good, "--out", o / "x.obj"],
            ["export-grains", good, "--out", o / "g"],
            train_argv(good, o / "m.pt", "--batch-size", "3", "--seed", "1"),
        ]
        for argv in argvs:
            assert run_main(capsys, argv)[0] == 0, argv
    a, b = snapshot(tmp_path / "a"), snapshot(tmp_path / "b")
    assert a.keys() == b.keys() and len(a) >= 8
    header = (tmp_path / "a" / "g" / "boxes.mat").read_bytes()[:116]  # no creation date
    assert (
        header.startswith(b"MATLAB 5.0 MAT-file, written by grains_lite")
        and b"Created" not in header
    )
    assert [k for k in a if a[k] != b[k]] == []


def test_streamed_sampling_is_one_draw(inputs):
    """Chunks of 16 rooms give the rooms of one call (the codes are drawn alike)."""
    from grains_lite.model.sample import SampleReport, load_model, sample_scenes, stream_scenes

    model = load_model(inputs["ckpt"])
    once = sample_scenes(model, 40, seed=3)
    report = SampleReport(n=0, hit_depth=0, hit_nodes=0)
    streamed = list(stream_scenes(model, 40, 3, report, chunk=16))
    assert [s.to_json() for s in streamed] == [s.to_json() for s in once]
    assert report.n == 40 and len(report.closure_before_snap) == 40


# --- generated scenes ------------------------------------------------------------------------


@st.composite
def scenes(draw):
    """A synthetic room, then objects removed, moved, turned and resized (within the limits)."""
    room = draw(st.sampled_from(["bedroom", "living_room", "kitchen", "office"]))
    scene = generate_scene(room, np.random.default_rng(draw(st.integers(0, 10**6))), "gen")
    d = scene.to_dict()
    furniture = [i for i, o in enumerate(d["objects"]) if o["category"] not in ("floor", "wall")]
    drop = draw(st.sets(st.sampled_from(furniture))) if furniture else set()
    d["objects"] = [o for i, o in enumerate(d["objects"]) if i not in drop]
    for o in d["objects"]:
        if o["category"] in ("floor", "wall") or not draw(st.booleans()):
            continue
        dx, dy = draw(st.floats(-1, 1)), draw(st.floats(-1, 1))
        o["center"] = [round(o["center"][0] + dx, 4), round(o["center"][1] + dy, 4), o["center"][2]]
        o["yaw"] = round(draw(st.floats(-math.pi, math.pi)), 6)
        o["size"] = [max(0.01, round(v * draw(st.floats(0.5, 2.0)), 4)) for v in o["size"]]
    return d


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_generated_scenes_validate_build_rebuild_export(tmp_path_factory, d):
    from grains_lite.structure.grains_format import export_grains
    from grains_lite.structure.hierarchy import build_hierarchy
    from grains_lite.structure.reconstruct import reconstruct
    from grains_lite.viz.meshes import export_scene

    assert check_scene_dict(d) == []
    scene = scene_from_dict(d)
    h = build_hierarchy(scene)
    back = reconstruct(h.root, scene.room_type, scene.id)
    assert len(back.objects) == len(scene.objects) - len(h.dropped)
    out = tmp_path_factory.mktemp("gen")
    export_scene(scene, out / "x.obj")
    export_grains([scene], out / "g", scene.room_type)
    assert (out / "x.obj").stat().st_size > 0 and temporaries(out) == []


JSON = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
    lambda kids: (
        st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=200, deadline=None)
@given(JSON)
def test_any_json_is_checked_never_raises(value):
    faults = check_scene_dict(value)
    assert faults and all(isinstance(f, str) and isinstance(m, str) for f, m in faults)
