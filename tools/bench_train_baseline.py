"""The baseline's side of ``python -m tools.bench train``, run in a checkout of the old
revision so that its ``perception/train.py`` imports the modules of its own time.

``tools.bench_train`` runs this file's source with ``python -c`` in that checkout, one
measurement a call, and reads one JSON line back:

- ``encode DATA THREADS VIEWS FLIGHT...``: every flight's views (``VIEWS``: JSON pairs of
  mirrored and look) through ``cached_features``, the seconds it took (nothing cached yet:
  it encodes; all cached: it reads);
- ``epoch ARRAYS THREADS``: one ``train_decoder`` epoch on the arrays of ``ARRAYS`` (an
  ``.npz``), its set-up and epoch seconds.

Imports, the encoder's loading and torch's start-up are outside every figure.
"""

from __future__ import annotations

import importlib
import json
import sys
import time
from pathlib import Path


def main(argv: list[str]) -> None:
    kind, *rest = argv
    import numpy as np
    import torch

    train = importlib.import_module("perception.train")
    if kind == "encode":
        data, threads, views, *flights = rest
        torch.set_num_threads(int(threads))
        encoders = importlib.import_module("perception.encoders")
        encoder = encoders.load_encoder("compact", encoders.DEFAULT_ENCODER)
        files = [Path(flight) for flight in flights]
        started_s = time.perf_counter()
        for mirrored, look in json.loads(views):
            train.cached_features(encoder, "old", Path(data), files, mirrored, look)
        print(json.dumps({"seconds": time.perf_counter() - started_s}))
    elif kind == "epoch":
        arrays, threads = rest
        torch.set_num_threads(int(threads))
        with np.load(arrays) as saved:
            inputs = [saved[name] for name in ("features", "state", "targets", "validation")]
        started_s = time.perf_counter()
        _, history = train.train_decoder(*inputs, 1, 0)
        total_s = time.perf_counter() - started_s
        epoch_s = history[0]["epoch_s"]
        print(json.dumps({"setup_s": total_s - epoch_s, "epoch_s": epoch_s}))
    else:
        raise SystemExit(f"unknown measurement {kind!r}: encode or epoch")


if __name__ == "__main__":
    main(sys.argv[1:])
