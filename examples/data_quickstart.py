"""Build a small (stroke, image) set from the built-in synthetic handwriting.

    PYTHONPATH=python python examples/data_quickstart.py [OUT_DIR]

Writes ``OUT_DIR/quickstart.npz`` and ``OUT_DIR/quickstart.png`` (default:
a temporary folder) and prints the writer-independent split sizes.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from assocvae import data
from assocvae.cli.data import save_grid


def main(out_dir: str | None = None) -> int:
    out = Path(out_dir or tempfile.mkdtemp(prefix="assocvae-"))
    samples = data.generate_synthetic(20, classes="0123456789abc", seed=0)
    hset = data.HandwritingSet.from_samples(samples, progress=False, meta={"source": "synthetic"})
    train, val, test = hset.split_by_writer((0.8, 0.1, 0.1), seed=0)
    print(hset, "-> train/val/test", len(train), len(val), len(test))
    print("saved", hset.save(out / "quickstart.npz"), "and", save_grid(hset, out / "quickstart.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
