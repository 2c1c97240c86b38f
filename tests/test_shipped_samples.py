"""The shipped checkpoints sample the very same rooms, byte for byte, release after release.

The digests are those of ``grains-lite sample -n 200 --seed 0`` (the rooms and, with
``--trees``, their trees) recorded before the package was rearranged into layers: a change of
structure must not change one byte of what the models sample. A change that means to change
the rooms (new checkpoints, another decoding rule) records new digests here, on purpose. They
are those of torch 2.13 on a CPU, one thread (the trees' vectors are rounded to 6 decimals, and
a matrix product on two threads may round its last bit otherwise); another build of torch may
round differently.
"""

from __future__ import annotations

import hashlib

import pytest
import torch

from grains_lite.cli import main
from grains_lite.lesson import DATA

DIGESTS = {  # room -> (sha256 of the rooms' .jsonl, of the trees' .json)
    "bedroom": (
        "b7ef0139c7115b3bc73cd9add6a01156c93a5431e4569478508dd6948ded9d7a",
        "5d6d0003827ea37789aba9d7648fe93cea5f0ec739443230cdf407ff3402fb16",
    ),
    "kitchen": (
        "bdb0d55aae598e2ff9ba8d7e830090ced3fbd4814e8b90d31a797e61425b70b0",
        "7ec168b1cd67bf96353835e7e62fc26db2199b24ea389b346af85d657485c627",
    ),
    "living_room": (
        "c0b92fbd04b337de08e029cce8e7631d0e141e99e44d637aa9ea18018c901edc",
        "b9a25ac4d83e19369e7a796024d19a9c39d2d7b53c66956123891ef232934290",
    ),
    "office": (
        "2977adef075db0da71c8c4eaf7983bfcd5374a86538a2130c65c426aa140e027",
        "025a21966ce31d83254edd0d065dfa67391886d0e697b7734621cae626d0a010",
    ),
}


def _sha256(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.parametrize("room", sorted(DIGESTS))
def test_same_seed_same_rooms_as_recorded(room, tmp_path, capsys, one_thread):
    out, trees = tmp_path / "s.jsonl", tmp_path / "t.json"
    ckpt = DATA / "checkpoints" / f"{room}.pt"
    argv = ["sample", "--checkpoint", ckpt, "-n", "200", "--seed", "0", "--out", out]
    assert main([str(a) for a in [*argv, "--trees", trees]]) == 0, capsys.readouterr().err
    assert (_sha256(out), _sha256(trees)) == DIGESTS[room]
