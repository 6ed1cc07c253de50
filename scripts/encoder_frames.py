"""The uint8 frames the encoder fixtures and tests share (the Rust tests compute the same)."""
import numpy as np


def frames(n, h, w):
    """The frames both sides use: hashed noise over a gradient, same formula as the Rust tests."""
    y, x, c = np.meshgrid(np.arange(h), np.arange(w), np.arange(3), indexing="ij")
    out = []
    for i in range(n):
        hsh = (x.astype(np.uint64) * 73856093) ^ (y.astype(np.uint64) * 19349663)
        hsh ^= c.astype(np.uint64) * 83492791 ^ np.uint64(i * 2654435761)
        hsh &= 0xFFFFFFFF
        v = ((hsh >> 13) & 127) + ((x + y) * 128) // (w + h)
        out.append(v.astype(np.uint8))
    return np.stack(out)
