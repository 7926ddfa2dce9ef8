"""Read the X Window Dump files that ``xwd`` writes (TrueColor, 24 or 32 bits per
pixel) into (H, W, 3) uint8 arrays, row 0 at the top. Pillow has no XWD reader."""
from __future__ import annotations

import struct

import numpy as np


def read_xwd(data: bytes) -> np.ndarray:
    """Decode an XWD (version 7) image of a TrueColor visual."""
    fields = struct.unpack(">25I", data[:100])
    header_size, version = fields[0], fields[1]
    if version != 7:
        raise ValueError(f"not an XWD version 7 file (version {version})")
    width, height = fields[4], fields[5]
    byte_order, bpp, bytes_per_line = fields[7], fields[11], fields[12]
    masks = fields[14:17]
    ncolors = fields[19]
    if bpp not in (24, 32):
        raise ValueError(f"XWD with {bpp} bits per pixel is not supported")
    start = header_size + 12 * ncolors
    rows = np.frombuffer(data, np.uint8, height * bytes_per_line, start).reshape(height, bytes_per_line)
    step = bpp // 8
    px = rows[:, :width * step].reshape(height, width, step).astype(np.uint32)
    order = range(step) if byte_order == 0 else range(step - 1, -1, -1)  # 0: LSB first
    value = np.zeros((height, width), np.uint32)
    for shift, k in enumerate(order):
        value |= px[:, :, k] << (8 * shift)
    out = np.empty((height, width, 3), np.uint8)
    for c, mask in enumerate(masks):
        low = (mask & -mask).bit_length() - 1
        out[:, :, c] = ((value & mask) >> low).astype(np.uint8)
    return out
