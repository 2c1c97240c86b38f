"""The shipped checkpoints sample the very same rooms, byte for byte, release after release.

The digests are those of ``grains-lite sample -n 200 --seed 0`` (the rooms and, with
``--trees``, their trees) recorded before the package was rearranged into layers: a change of
structure must not change one byte of what the models sample. A change that means to change
the rooms (new checkpoints, another decoding rule) records new digests here, on purpose. They
are those of torch 2.13 on a CPU, one thread (the trees' vectors are rounded to 6 decimals, and
a matrix product on two threads may round its last bit otherwise); another build of torch may
round differently, and so may another kind of CPU: its matrix kernels sum in another order, and
a last bit that differs shows in the digests. Each room type therefore keeps one pair of digests
per kind of CPU they were recorded on (the same code gives the first pair on one machine and the
second on an AMD EPYC without AVX-512); a machine of a new kind records its pair here, on purpose,
after checking that the code it runs samples the recorded rooms elsewhere.
"""

from __future__ import annotations

import hashlib

import pytest
import torch

from grains_lite.cli import main
from grains_lite.lesson import DATA

DIGESTS = {  # room -> {(sha256 of the rooms' .jsonl, of the trees' .json), one per kind of CPU}
    "bedroom": {
        (
            "b7ef0139c7115b3bc73cd9add6a01156c93a5431e4569478508dd6948ded9d7a",
            "5d6d0003827ea37789aba9d7648fe93cea5f0ec739443230cdf407ff3402fb16",
        ),
        (
            "320bb4692a1f76951d7da8871349bec3cbd223e80c4930b7e48c8d67e5c41a84",
            "46057a782064d6ae6bb149cfbc179e68af9fd5a1d6b2360e06597fd879fde08c",
        ),
    },
    "kitchen": {
        (
            "bdb0d55aae598e2ff9ba8d7e830090ced3fbd4814e8b90d31a797e61425b70b0",
            "7ec168b1cd67bf96353835e7e62fc26db2199b24ea389b346af85d657485c627",
        ),
        (
            "c6424ce9227dc17885c2598487c88bc32c7f746b628761c2e3a5f7a71663a241",
            "7e523e697c58c72f68c3fb7aa327f88c48147f7727b26ed58403dbdfc1dee39a",
        ),
    },
    "living_room": {
        (
            "c0b92fbd04b337de08e029cce8e7631d0e141e99e44d637aa9ea18018c901edc",
            "b9a25ac4d83e19369e7a796024d19a9c39d2d7b53c66956123891ef232934290",
        ),
        (
            "46201d91a2d8488c37b975f69f50677ab2fee2c36f7700b9dc58e64f4e6f2fe8",
            "938075817cf7c6fdf5b547db253e170d9ee1c088eb3526eb81e2ffc2b3a9fc2e",
        ),
    },
    "office": {
        (
            "2977adef075db0da71c8c4eaf7983bfcd5374a86538a2130c65c426aa140e027",
            "025a21966ce31d83254edd0d065dfa67391886d0e697b7734621cae626d0a010",
        ),
        (
            "ad63b95ce1b292a994c8a3a0178cb7095860c007862686b9cbb0e2ac6a29a7fb",
            "0921ce298439e8513da4844b47b08cf8aefa2ae496e9ab24bde6171d5eef822b",
        ),
    },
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
    assert (_sha256(out), _sha256(trees)) in DIGESTS[room]
