"""Mutated inputs: the readers return or raise ValueError, never crash."""

from __future__ import annotations

import numpy as np
from assocvae import data
from test_data_uji import GOOD as UJI_TEXT
from test_data_unipen import DATA_FILE

SEGMENTS = '.SEGMENT CHARACTER 0 ? "1"\n.SEGMENT CHARACTER 0:1-2:2 ? "7"\n.SEGMENT CHARACTER 3,2 OK "x"\n'
ALPHABET = list(b'0123456789 .-:,"\n\r\tABCDEFGHIJKLMNOPQRSTUVWXYZ_#?\\') + [0, 200, 255]


def _mutate(rng, text: bytes) -> bytes:
    b = bytearray(text)
    for _ in range(int(rng.integers(1, 6))):
        op = rng.integers(3)
        i = int(rng.integers(len(b) + 1))
        if op == 0 and b:
            del b[min(i, len(b) - 1)]
        elif op == 1:
            b.insert(i, int(rng.choice(ALPHABET)))
        elif b:
            b[min(i, len(b) - 1)] = int(rng.choice(ALPHABET))
    return bytes(b)


def test_unipen_mutations(tmp_path):
    rng = np.random.default_rng(0)
    text = (DATA_FILE + SEGMENTS).encode()
    outcomes = {"ok": 0, "error": 0}
    for _ in range(400):
        try:
            out = data.parse_unipen(_mutate(rng, text), "fuzz", tmp_path)
            assert all(np.all(np.isfinite(s)) for x in out for s in x.strokes)
            outcomes["ok"] += 1
        except ValueError:
            outcomes["error"] += 1
    assert outcomes["ok"] > 0 and outcomes["error"] > 0


def test_uji_mutations():
    rng = np.random.default_rng(1)
    text = UJI_TEXT.encode()
    for _ in range(400):
        try:
            data.parse_uji(_mutate(rng, text).decode("latin-1"), "fuzz")
        except ValueError:
            pass
