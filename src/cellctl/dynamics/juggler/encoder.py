"""The axes' position sensors: an encoder's quantization plus electrical noise.

    reading = quantum · round((q + n) / quantum),   n ~ N(0, noise_sd²)

The report's encoders are not specified; 4096 counts per load revolution (parameters.py) and a
noise of half a count are assumed. `noise_sd = 0` leaves the quantization alone.
"""

from __future__ import annotations

import numpy as np


class Encoder:
    """One axis's encoder; `rng` makes its noise reproducible."""

    def __init__(self, quantum: float, noise_sd: float, rng: np.random.Generator) -> None:
        if not (quantum > 0.0 and noise_sd >= 0.0):
            raise ValueError(
                f"Encoder: quantum > 0 and noise_sd ≥ 0 [rad], got {quantum}, {noise_sd}"
            )
        self.quantum = quantum
        self.noise_sd = noise_sd
        self._rng = rng

    def read(self, q: float) -> float:
        """The reading [rad] for the true position q [rad]."""
        if self.noise_sd:
            q = q + self.noise_sd * float(self._rng.standard_normal())
        return self.quantum * round(q / self.quantum)
