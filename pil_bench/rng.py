"""One seed per run, split into an independent random stream per source.

Each stream's SeedSequence is keyed by the source's name, so adding a source, or changing how many
numbers another source draws, leaves every other stream's draws untouched; and a run in-process
and the same run over a link see the same numbers bit for bit.
"""

from __future__ import annotations

import zlib

import numpy as np


def stream(seed: int, source: str) -> np.random.Generator:
    key = zlib.crc32(source.encode("utf-8"))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(key,))))


class NormalTriples:
    """Standard-normal 3-vectors from one stream, drawn in blocks so a step costs no numpy call.

    numpy draws a stream's normals one after another whatever the size of each call, so the
    triples are the stream's in order for any block size (tests/test_steps.py). A block is held
    as one flat list of its BLOCK x 3 numbers in the stream's order (a triple at 3 i): no list per
    triple to allocate. BLOCK is small so that no step waits long for its refill: at 4096 the
    three sensor streams' refills cost ~1.7 ms, in the step that also sampled 4096 steps of the
    reference, a deadline missed every 4096 steps at 250 Hz
    (docs/notebooks/2026-12-17-realtime-stalls.md); at 256 a refill costs ~35 us."""

    BLOCK = 256

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.block: list = []
        self.i = 3 * self.BLOCK  # the next triple's first number in the block

    def next(self) -> tuple[float, float, float]:
        i = self.i
        if i >= 3 * self.BLOCK:
            self.block = self.rng.standard_normal(3 * self.BLOCK).tolist()
            i = 0
        b = self.block
        self.i = i + 3
        return b[i], b[i + 1], b[i + 2]
