"""Benchmark of the decoder's training step in each of ``perception.train``'s precisions.

The shipped decoder's shape (2,048 features and the 8 state inputs), batches of
``perception.train.BATCH_SIZE``, fused AdamW, on torch's default threads: samples per
second of training steps in bfloat16 under autocast and in float32, medians of
``REPEATS`` runs over ``samples`` synthetic rows, alternated; ``native_bfloat16`` is 1 where
the CPU does bfloat16 in hardware (what ``--precision auto`` picks it for).
"""

from __future__ import annotations

import statistics
import time

REPEATS = 3


def run(samples: str = "20000") -> dict[str, float]:
    """Training steps per second in each precision, and their ratio."""
    import torch

    from perception.network import DEFAULT_DECODER, WaypointDecoder
    from perception.train import BATCH_SIZE, native_bfloat16

    count = int(samples)
    generator = torch.Generator().manual_seed(0)
    inputs = torch.randn(count, 2048 + 8, generator=generator)
    targets = torch.randn(count, 5, generator=generator)
    rates: dict[str, list[float]] = {"bfloat16": [], "float32": []}
    for _ in range(REPEATS):
        for precision in rates:
            decoder = WaypointDecoder(2048, DEFAULT_DECODER)
            optimiser = torch.optim.AdamW(decoder.parameters(), lr=1e-4, fused=True)
            dtype = torch.bfloat16 if precision == "bfloat16" else torch.float32
            rows = inputs.to(dtype)
            started_s = time.perf_counter()
            for start in range(0, count, BATCH_SIZE):
                batch = rows[start : start + BATCH_SIZE]
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bfloat16"):
                    predicted = decoder.layers(batch).float()
                loss = torch.nn.functional.mse_loss(predicted, targets[start : start + BATCH_SIZE])
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
            rates[precision].append(count / (time.perf_counter() - started_s))
    bfloat16, float32 = (statistics.median(rates[p]) for p in ("bfloat16", "float32"))
    return {
        "bfloat16_samples_per_s": bfloat16,
        "float32_samples_per_s": float32,
        "float32_over_bfloat16": float32 / bfloat16,
        "native_bfloat16": float(native_bfloat16()),
        "threads": float(torch.get_num_threads()),
    }
