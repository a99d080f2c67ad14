"""Helpers for the overlay GUI tests: a PNG reader (zlib + struct, no PIL),
pixel measures against the colour map, and a stand-in face-sizing builder.

Importable anywhere numpy is (no FreeCAD, no Qt at import time).
"""

import struct
import zlib

import numpy as np


# --- PNG ---------------------------------------------------------------------

def read_png(path):
    """Pixels of an 8-bit RGB / RGBA / grey PNG as a uint8 array (h, w, 3)
    (alpha dropped, grey expanded): matplotlib's reader when it loads, else
    :func:`decode_png`."""
    try:
        import matplotlib.image as mimg
        img = mimg.imread(str(path))
    except Exception:
        return decode_png(path)
    if img.dtype != np.uint8:
        img = np.round(np.asarray(img) * 255.0).astype(np.uint8)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    return img[:, :, :3]


def decode_png(path):
    """Pixels of an 8-bit RGB / RGBA / grey PNG as a uint8 array (h, w, 3)
    (alpha dropped, grey expanded), with zlib and struct only (slow on
    average/Paeth-filtered rows).  Raises ValueError for other formats."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("%s is not a PNG file" % path)
    pos, idat, header = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise ValueError("PNG without IHDR")
    w, h, depth, ctype, _, _, interlace = header
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(ctype)
    if depth != 8 or channels is None or interlace:
        raise ValueError("unsupported PNG (depth %d, colour type %d, interlace %d)"
                         % (depth, ctype, interlace))
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), dtype=np.uint8)
    stride = w * channels
    raw = raw.reshape(h, stride + 1)
    out = np.zeros((h, stride), dtype=np.int32)
    prev = np.zeros(stride, dtype=np.int32)
    bpp = channels
    for y in range(h):
        ftype, line = raw[y, 0], raw[y, 1:].astype(np.int32)
        if ftype == 0:
            cur = line
        elif ftype == 1:
            cur = (np.cumsum(line.reshape(w, bpp), axis=0) & 255).ravel()
        elif ftype == 2:
            cur = (line + prev) & 255
        elif ftype == 3:
            cur = line.copy()
            for x in range(stride):
                left = cur[x - bpp] if x >= bpp else 0
                cur[x] = (cur[x] + ((left + prev[x]) >> 1)) & 255
        elif ftype == 4:
            cur = line.copy()
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                c = prev[x - bpp] if x >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
                cur[x] = (cur[x] + pred) & 255
        else:
            raise ValueError("bad PNG filter type %d" % ftype)
        out[y] = cur
        prev = cur
    img = out.reshape(h, w, channels).astype(np.uint8)
    if channels in (1, 2):
        img = np.repeat(img[:, :, :1], 3, axis=2)
    return img[:, :, :3]


# --- pixels against the colour map ------------------------------------------

def colormap_match(img, table_rgb, tol=0.06, samples=512):
    """For each pixel, (close, t): whether its colour lies within `tol`
    (RGB in [0, 1], Euclidean) of the colour map through `table_rgb`
    (control colours (k, 3), linear interpolation), and the map position t
    of the nearest map colour.  Computed from the table here, independently
    of sizingwb.gui.colors."""
    table = np.asarray(table_rgb, dtype=float)
    t = np.linspace(0.0, 1.0, samples)
    x = t * (len(table) - 1)
    i = np.minimum(x.astype(int), len(table) - 2)
    f = (x - i)[:, None]
    cmap = (1 - f) * table[i] + f * table[i + 1]
    px = img.reshape(-1, 3).astype(float) / 255.0
    best = np.empty(len(px))
    arg = np.empty(len(px), dtype=int)
    for lo in range(0, len(px), 20000):
        d = np.linalg.norm(px[lo:lo + 20000, None, :] - cmap[None], axis=2)
        arg[lo:lo + 20000] = d.argmin(axis=1)
        best[lo:lo + 20000] = d.min(axis=1)
    shape = img.shape[:2]
    return (best <= tol).reshape(shape), t[arg].reshape(shape)


def dark_mask(img, level=90):
    """Pixels whose channels are all below `level` (text, lines)."""
    return np.all(img < level, axis=2)


# --- stand-in face sizings ----------------------------------------------------

class StandInSizing:
    """A face sizing built only from the boundary (no sources): boundary
    vertices with the mean adjacent segment length, natural-neighbor
    interpolation (the duck-typed interface the overlay needs)."""

    def __init__(self, name, face, domain, background):
        self.name = name
        self.face = face
        self.domain = domain
        self.background = background
        self.ok = True

    def sizes_at(self, uv):
        return self.background.sizes_at(uv)

    @property
    def background_points(self):
        return self.background.points

    @property
    def background_triangles(self):
        return self.background.triangles

    @property
    def background_sizes(self):
        return self.background.sizes

    @property
    def sources(self):
        return self.background.sources


def standin_face_sizings(shape, global_size, graded=None):
    """Stand-in sizings of every face of `shape` (FreeCAD needed at call
    time).  `graded` (optional) maps a world point (3,) to a size factor,
    to give the field more than boundary variation."""
    from sizingwb.cad.edges import EdgeMesh, face_boundary
    from sizingwb.cad.face import FaceDomain
    from sizingwb.core.background import BackgroundMesh
    em = EdgeMesh(shape, global_size)
    out = []
    for i, f in enumerate(shape.Faces):
        dom = FaceDomain(f, "Face%d" % (i + 1))
        fb = face_boundary(dom, em)
        bm = BackgroundMesh(dom.bounds)
        for (u, v), s, p in zip(fb.uv, fb.sizes, fb.xyz):
            k = 1.0 if graded is None else float(graded(p))
            bm.add_vertex(u, v, s * k, "boundary")
        out.append(StandInSizing(dom.name, f, dom, bm))
    return out
