"""Faults on the wire: random bit errors and lost bytes, from one seeded generator each way."""

from __future__ import annotations

import math
import random


class LineNoise:
    """Corrupts a byte stream: each bit flips with probability `ber`, each byte is lost with `drop`.

    The gaps between events are drawn geometrically, so a clean line costs almost nothing.
    """

    def __init__(self, ber: float, drop: float, rng: random.Random) -> None:
        for name, p in (("ber", ber), ("drop", drop)):
            if not 0.0 <= p < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {p}")
        self.ber = ber
        self.drop = drop
        self._rng = rng
        self.bits_flipped = 0
        self.bytes_dropped = 0
        self.bytes_corrupted = 0
        self._bits_to_flip = self._gap(ber)
        self._bytes_to_drop = self._gap(drop)

    @property
    def active(self) -> bool:
        return self.ber > 0.0 or self.drop > 0.0

    @property
    def events(self) -> int:
        return self.bytes_corrupted + self.bytes_dropped

    def _gap(self, p: float) -> float:
        if p <= 0.0:
            return math.inf
        return math.floor(math.log(1.0 - self._rng.random()) / math.log(1.0 - p))

    def apply(self, data: bytes) -> bytes:
        return self.apply_tracked(data)[0]

    def apply_tracked(self, data: bytes) -> tuple[bytes, list[int]]:
        """The bytes after the line, and the positions (in `data`) it flipped or lost."""
        if not self.active or not data:
            return data, []
        n = len(data)
        if self._bits_to_flip >= 8 * n and self._bytes_to_drop >= n:
            self._bits_to_flip -= 8 * n
            self._bytes_to_drop -= n
            return data, []
        out = bytearray(data)
        damaged: list[int] = []
        bit = self._bits_to_flip
        while bit < 8 * n:
            out[int(bit) // 8] ^= 0x80 >> (int(bit) % 8)
            damaged.append(int(bit) // 8)
            self.bits_flipped += 1
            self.bytes_corrupted += 1
            bit += 1 + self._gap(self.ber)
        self._bits_to_flip = bit - 8 * n
        keep = bytearray()
        at = self._bytes_to_drop
        last = 0
        while at < n:
            keep += out[last : int(at)]
            damaged.append(int(at))
            self.bytes_dropped += 1
            last = int(at) + 1
            at += 1 + self._gap(self.drop)
        self._bytes_to_drop = at - n
        keep += out[last:]
        return bytes(keep), sorted(damaged)
