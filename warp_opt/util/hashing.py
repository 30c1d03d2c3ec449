"""Content digests: one helper for texts and one for arrays, so every cache key and
resume check hashes the same way."""
from __future__ import annotations

import hashlib

import numpy as np


def text_digest(text: str, algorithm: str = "sha256") -> str:
    """Hex digest of a text (UTF-8)."""
    return hashlib.new(algorithm, text.encode()).hexdigest()


def array_digest(*arrays, algorithm: str = "sha256", shapes: bool = False, digest_size: int | None = None) -> str:
    """Hex digest of the arrays' bytes, in order (C order); ``shapes`` also hashes each shape,
    so that arrays with the same bytes but other shapes differ."""
    h = hashlib.blake2b(digest_size=digest_size) if algorithm == "blake2b" else hashlib.new(algorithm)
    for a in arrays:
        a = np.ascontiguousarray(a)
        if shapes:
            h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()
