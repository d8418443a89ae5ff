"""Image files too large to import, written cheaply (in well under a second, a few MB on disk
at most): a sparse `.npy`, a compressed TIFF and a PNG of 20000 x 20000 px (issue 21)."""

import struct
import zlib

import numpy as np
import tifffile

#: The side of the images of the issue.
BIG = 20000


def big_npy(path, shape=(BIG, BIG), descr="<u2"):
    """A valid `.npy` of `shape` written as its header and a sparse file (no pixel written)."""
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(
            f, {"descr": descr, "fortran_order": False, "shape": shape}
        )
        f.truncate(f.tell() + int(np.prod(shape)) * np.dtype(descr).itemsize)
    return path


def big_tiff(path, shape=(BIG, BIG), tile=2048):
    """A zlib-compressed uint16 TIFF of zeros (a few MB): one tile compressed, written as the
    pre-compressed data of every tile."""
    data = zlib.compress(bytes(2 * tile * tile), 1)
    n = -(-shape[0] // tile) * -(-shape[1] // tile)
    tifffile.imwrite(
        path,
        data=(data for _ in range(n)),
        shape=shape,
        dtype="uint16",
        tile=(tile, tile),
        compression="zlib",
    )
    return path


def big_png(path, w=BIG, h=BIG):
    """A black 1-bit PNG (about 200 kB for 20000^2, which pillow calls a decompression bomb),
    its pixel stream deflated in blocks of rows."""

    def chunk(kind, data):
        crc = zlib.crc32(kind + data)
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    z = zlib.compressobj(1)
    rows = bytes(1 + (w + 7) // 8) * 100  # a filter byte and the row's bits, 100 rows
    idat = b"".join(z.compress(rows) for _ in range(h // 100)) + z.flush()
    ihdr = struct.pack(">IIBBBBB", w, h, 1, 0, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat))
        f.write(chunk(b"IEND", b""))
    return path
