#!/usr/bin/env python3
"""A second decoder of the `.odtl` format 1.0, written from `docs/format.md` alone.

    python3 spec/decode.py IN.odtl OUT.npy

writes the grid as float64, row-major, NaN for voids, each value as the raster's type
holds it (what `odetlap decompress` writes). Python 3 with numpy only.

Every part of format 1.0 is decoded: the container, the void mask, the tile directory,
the lattice and its solve, the detail layer (the run coder from its starting states,
the inverse CDF 9/7 wavelet), the correction layers (every context model, predicted
offsets), the curvature limit and the sample types; the georeferencing and the metadata
are checked for their framing only (they do not change the grid).
"""

from __future__ import annotations

import sys
import zlib

import numpy as np

MAGIC = b"\x89ODTL\r\n\x1a"
FORMAT = (1, 0)
SECTION_TAGS = {1: "GEOZ", 2: "MASK", 3: "TDIR", 4: "TDAT", 5: "CURV", 6: "META"}
SAMPLE_TYPES = {1: "int16", 2: "uint16", 3: "int32", 4: "float32", 5: "float64"}
BOUNDS = {
    "int16": (-32768.0, 32767.0),
    "uint16": (0.0, 65535.0),
    "int32": (-2147483648.0, 2147483647.0),
    "float32": (-float(np.finfo(np.float32).max), float(np.finfo(np.float32).max)),
    "float64": (-np.inf, np.inf),
}
M64 = (1 << 64) - 1
# The run coder's starting states (docs/format.md, *Starting states*), a constant of the
# format: the table beside the Rust codec, checked by its SHA-256.
PRIORS_PATH = __import__("os").path.join(
    __import__("os").path.dirname(__import__("os").path.abspath(__file__)),
    "..", "crates", "odetlap", "src", "codec", "detail_priors.bin",
)


class Corrupt(Exception):
    """The data is not a format-1.0 file this decoder reads."""


# --- Conventions ----------------------------------------------------------------------


class Reader:
    def __init__(self, data: bytes, what: str):
        self.data, self.pos, self.what = data, 0, what

    def remaining(self) -> int:
        return len(self.data) - self.pos

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise Corrupt(f"{self.what}: truncated")
        b = self.data[self.pos : self.pos + n]
        self.pos += n
        return b

    def u8(self) -> int:
        return self.take(1)[0]

    def f64(self) -> float:
        return float(np.frombuffer(self.take(8), "<f8")[0])

    def leb128(self) -> int:
        v, shift = 0, 0
        for _ in range(10):
            b = self.u8()
            v |= (b & 0x7F) << shift
            if b & 0x80 == 0:
                return v
            shift += 7
        raise Corrupt(f"{self.what}: LEB128 too long")

    def number(self) -> float:
        """A number (`number 7`)."""
        u = self.leb128()
        if u == 1:
            return self.f64()
        if u % 2 == 0 and u // 2 < 2**53:
            return float(unzigzag(u // 2))
        if u % 4 == 3:
            t = u >> 2
            m, k = unzigzag(t >> 4), t & 15
            if k == 0 or abs(m) >= 2**52:
                raise Corrupt(f"{self.what}: number malformed")
            return float(m) / float(10**k)
        if u % 4 == 1:
            p = unzigzag((u >> 2) - 1)
            q = self.leb128()
            if abs(p) >= 2**52 or not 2 <= q <= 2**24:
                raise Corrupt(f"{self.what}: number malformed")
            return float(p) / float(q)
        raise Corrupt(f"{self.what}: number malformed")

    def step(self) -> float:
        """A step code: m·2^e, or 0 and an f64."""
        u = self.leb128()
        if u == 0:
            return self.f64()
        m, e = u % 4096, unzigzag(u >> 12)
        if m == 0 or not -1074 <= e <= 1023:
            raise Corrupt(f"{self.what}: step malformed")
        v = m * 2.0**e if e >= -1022 else float(m) * 2.0**-1022 * 2.0 ** (e + 1022)
        if not (np.isfinite(v) and v >= np.finfo(np.float64).tiny):
            raise Corrupt(f"{self.what}: step malformed")
        return v


def unzigzag(z: int) -> int:
    return (z >> 1) ^ -(z & 1)


# --- Binary range coding --------------------------------------------------------------


class RangeDecoder:
    """The decoder of docs/format.md, *Binary range coding*."""

    def __init__(self, data: bytes, what: str):
        if len(data) % 4:
            raise Corrupt(f"{what}: not a whole number of words")
        self.words = list(np.frombuffer(data, "<u4").astype(object))
        self.next_word = 2
        self.what = what
        w = self.words
        self.point = ((int(w[0]) if w else 0) << 32) | (int(w[1]) if len(w) > 1 else 0)
        self.lower, self.range = 0, M64

    def bit(self, p1: int) -> bool:
        p1 = min(max(p1, 16), 65536 - 16)
        scale = self.range >> 16
        offset = (self.point - self.lower) & M64
        if offset >= scale << 16:
            raise Corrupt(f"{self.what}: invalid entropy-coded data")
        split = scale * (65536 - p1)
        bit = offset >= split
        if bit:
            self.lower = (self.lower + split) & M64
            self.range = scale * p1
        else:
            self.range = split
        if self.range < 1 << 32:
            self.lower = (self.lower << 32) & M64
            self.range <<= 32
            word = int(self.words[self.next_word]) if self.next_word < len(self.words) else 0
            self.next_word += 1
            self.point = ((self.point << 32) & M64) | word
        return bit


class BitModel:
    __slots__ = ("p", "seen")

    def __init__(self, p: int = 32768, seen: int = 0):
        self.p, self.seen = min(max(p, 16), 65536 - 16), seen

    def update(self, bit: bool) -> None:
        d = min(self.seen + 2, 128)
        self.seen = min(self.seen + 1, 65535)
        self.p = self.p + (65536 - self.p) // d if bit else self.p - self.p // d
        self.p = min(max(self.p, 16), 65536 - 16)


class _Lazy(list):
    """A list of binary models made as they are first asked for (most integer models
    never see a long prefix)."""

    def __init__(self, make):
        super().__init__()
        self.make = make

    def __getitem__(self, k):
        while len(self) <= k:
            self.append(self.make())
        return list.__getitem__(self, k)


class IntModel:
    """An integer model: zero, sign, 41 prefix and 41·4 suffix binary models."""

    __slots__ = ("zero", "sign", "prefix", "suffix")

    def __init__(self):
        self.zero, self.sign = BitModel(), BitModel()
        self.prefix = _Lazy(BitModel)
        self.suffix = _Lazy(lambda: [BitModel() for _ in range(4)])


def decode_bit(dec: RangeDecoder, model: BitModel) -> bool:
    b = dec.bit(model.p)
    model.update(b)
    return b


def decode_int(dec: RangeDecoder, m: IntModel) -> int:
    if decode_bit(dec, m.zero):
        return 0
    negative = decode_bit(dec, m.sign)
    k = 0
    while k < 40 and decode_bit(dec, m.prefix[k]):
        k += 1
    value, ctx = 1, 1
    for _ in range(k):
        if ctx < 4:
            b = decode_bit(dec, m.suffix[k][ctx])
            ctx = ctx * 2 + b
        else:
            b = dec.bit(32768)
        value = value * 2 + b
    magnitude = value  # |v| - 1 = value - 1, so |v| = value
    return -magnitude if negative else magnitude


def bucket(t: int, upper: list[int]) -> int:
    for i, u in enumerate(upper):
        if t <= u:
            return i
    return len(upper)


# --- The void mask --------------------------------------------------------------------


def decode_mask(data: bytes, rows: int, cols: int) -> np.ndarray:
    dec = RangeDecoder(data, "void mask")
    voids = [0] * 1024
    seen = [0] * 1024
    mask = np.zeros((rows, cols), dtype=bool)
    m = mask.tolist()
    for r in range(rows):
        a1 = m[r - 1] if r >= 1 else None
        a2 = m[r - 2] if r >= 2 else None
        row = m[r]
        for c in range(cols):
            def at(line, j):
                return 1 if line is not None and 0 <= j < cols and line[j] else 0

            west = at(row, c - 1) | at(row, c - 2) << 1
            north = 0
            for k in range(5):  # bit k: column c + 2 - k of the row above
                north |= at(a1, c + 2 - k) << k
            north2 = 0
            for k in range(3):  # bit k: column c + 1 - k of the row two above
                north2 |= at(a2, c + 1 - k) << k
            ctx = west | north << 2 | north2 << 7
            p1 = ((2 * voids[ctx] + 1) << 16) // (2 * seen[ctx] + 2)
            v = dec.bit(p1)
            row[c] = v
            voids[ctx] += int(v)
            seen[ctx] += 1
            if seen[ctx] >= 1 << 16:
                voids[ctx] //= 2
                seen[ctx] //= 2
    return np.array(m, dtype=bool)


# --- The lattice ----------------------------------------------------------------------


def predict(values: list[int], mc: int, i: int, j: int) -> int:
    v = lambda a, b: values[a * mc + b]  # noqa: E731
    if i == 0 and j == 0:
        return 0
    if i == 0:
        return v(0, j - 1)
    if j == 0:
        return v(i - 1, 0)
    if j + 1 == mc:
        return v(i, j - 1) + v(i - 1, j) - v(i - 1, j - 1)
    x = 2 * v(i, j - 1) + v(i - 1, j) - v(i - 1, j - 1) + v(i - 1, j + 1)
    return (x + 1) // 3


def decode_lattice(payload: bytes, rows: int, cols: int, step_code: bool):
    r = Reader(payload, "lattice")
    sr, sc = r.leb128(), r.leb128()
    for s in (sr, sc):
        if s % 2 == 0 or s > 255:
            raise Corrupt(f"lattice spacing {s}")
    step = r.step() if step_code else r.f64()
    if not (np.isfinite(step) and step > 0):
        raise Corrupt(f"lattice value step {step}")
    mr, mc = -(-rows // sr), -(-cols // sc)
    dec = RangeDecoder(r.take(r.remaining()), "lattice stream")
    models = [IntModel() for _ in range(8)]
    values = [0] * (mr * mc)
    residual = [0] * (mr * mc)
    for i in range(mr):
        for j in range(mc):
            w = residual[i * mc + j - 1] if j > 0 else 0
            n = residual[(i - 1) * mc + j] if i > 0 else 0
            ne = residual[(i - 1) * mc + j + 1] if i > 0 and j + 1 < mc else 0
            nw = residual[(i - 1) * mc + j - 1] if i > 0 and j > 0 else 0
            ctx = bucket(2 * (w + n) + ne + nw, [0, 2, 5, 9, 15, 25, 45])
            d = decode_int(dec, models[ctx])
            v = predict(values, mc, i, j) + d
            if abs(v) > 2**31 - 1:
                raise Corrupt("lattice: a node value is out of range")
            values[i * mc + j] = v
            residual[i * mc + j] = abs(d)
    return (mr, mc, sr, sc), step, np.array(values, dtype=np.int64).reshape(mr, mc)


def signed_fold(k: int, m: int) -> tuple[int, float]:
    k %= 4 * m
    k, sign = (k, 1.0) if k < 2 * m else (k - 2 * m, -1.0)
    if k < m:
        return k, sign
    if k == m:
        return 0, 0.0
    return 2 * m - k, -sign


def cosines(n: int) -> np.ndarray:
    """C[x, k] = cos(πk(x + ½)/n)."""
    x = np.arange(n)[:, None] + 0.5
    k = np.arange(n)[None, :]
    return np.cos(np.pi * k * x / n)


def lattice_surface(shape, step: float, values: np.ndarray, r: float, rows: int, cols: int):
    """The exact least-squares solution of the ODETLAP system on the lattice's grid, one
    point a node (docs/format.md, *Decoding a lattice*), the overhang cut off."""
    mr, mc, sr, sc = shape
    nr, nc = mr * sr, mc * sc
    h = values.astype(np.float64) * step
    c = float(np.cumsum(h.ravel())[-1]) / h.size
    r2 = r * r
    mu_r = 2.0 - 2.0 * np.cos(np.pi * np.arange(nr) / nr)
    mu_c = 2.0 - 2.0 * np.cos(np.pi * np.arange(nc) / nc)
    norm_r = np.where(np.arange(nr) == 0, float(nr), nr / 2.0)
    norm_c = np.where(np.arange(nc) == 0, float(nc), nc / 2.0)
    lam = mu_r[:, None] + mu_c[None, :]
    with np.errstate(divide="ignore"):
        t = 1.0 / (norm_r[:, None] * norm_c[None, :] * lam * lam)
    t[0, 0] = 0.0
    fr = [signed_fold(k, mr) for k in range(nr)]
    fc = [signed_fold(k, mc) for k in range(nc)]
    qk = np.array([q for q, _ in fr])
    ak = np.array([a for _, a in fr])
    pl = np.array([p for p, _ in fc])
    bl = np.array([b for _, b in fc])
    # f1: Σ t over the grid frequencies folding onto each lattice frequency.
    f1 = np.zeros((mr, mc))
    live = (ak[:, None] != 0) & (bl[None, :] != 0)
    np.add.at(f1, (np.broadcast_to(qk[:, None], (nr, nc))[live],
                   np.broadcast_to(pl[None, :], (nr, nc))[live]), t[live])
    psi = np.where(np.arange(mr) == 0, float(mr), mr / 2.0)[:, None] * np.where(
        np.arange(mc) == 0, float(mc), mc / 2.0
    )[None, :]
    kappa = 1.0 + f1 * psi / r2
    factor = 1.0 / (kappa * r2)
    factor[0, 0] = 0.0
    # The lattice DCT-II of h - c, scaled.
    lr, lc = cosines(mr), cosines(mc)
    wc = (lr.T @ (h - c) @ lc) * factor
    # The grid coefficients, then the grid's cosine sum (every term, k = 0 included).
    coef = t * (ak[:, None] * bl[None, :]) * wc[qk[:, None], pl[None, :]]
    z = cosines(nr) @ coef @ cosines(nc).T + c
    return z[:rows, :cols]


# --- Mixing ---------------------------------------------------------------------------

SQUASH_T = [1, 2, 4, 6, 10, 17, 27, 45, 74, 120, 194, 311, 488, 747, 1102, 1546, 2048, 2550,
            2994, 3349, 3608, 3785, 3902, 3976, 4022, 4051, 4069, 4079, 4086, 4090, 4092,
            4094, 4095]


def squash(d: int) -> int:
    if d >= 2047:
        return 4095
    if d <= -2047:
        return 1
    w = d & 127
    i = (d >> 7) + 16
    return (SQUASH_T[i] * (128 - w) + SQUASH_T[i + 1] * w + 64) >> 7


def _stretch_table() -> list[int]:
    t = [2047] * 4096
    pi = 0
    for d in range(-2047, 2048):
        v = squash(d)
        while pi <= v:
            t[pi] = d
            pi += 1
    return t


STRETCH = _stretch_table()


class Mixer:
    def __init__(self, n: int):
        self.w = [[19660] * n for _ in range(6)]

    def bit(self, dec: RangeDecoder, sset: int, inputs: list[BitModel]) -> bool:
        weights = self.w[sset]
        st = [STRETCH[min(m.p >> 4, 4095)] for m in inputs]
        dot = sum(s_ * w for s_, w in zip(st, weights))
        p12 = squash(max(-2047, min(2047, dot >> 16)))
        bit = dec.bit(p12 << 4)
        err = (int(bit) << 12) - p12
        for i, m in enumerate(inputs):
            weights[i] = max(-(1 << 22), min(1 << 22, weights[i] + ((st[i] * err * 10) >> 16)))
            m.update(bit)
        return bit


def decode_int_mixed(dec, mixer: Mixer, models: list[IntModel], sign: BitModel | None = None) -> int:
    """An integer whose zero, sign, prefix and top suffix decisions are mixed from
    `models` (the sign from its own model `sign` when given)."""
    if mixer.bit(dec, 0, [m.zero for m in models]):
        return 0
    if sign is not None:
        negative = decode_bit(dec, sign)
    else:
        negative = mixer.bit(dec, 1, [m.sign for m in models])
    k = 0
    while k < 40 and mixer.bit(dec, 2 + min(k, 2), [m.prefix[k] for m in models]):
        k += 1
    value, ctx = 1, 1
    for _ in range(k):
        if ctx < 4:
            b = mixer.bit(dec, 5, [m.suffix[k][ctx] for m in models])
            ctx = ctx * 2 + b
        else:
            b = dec.bit(32768)
        value = value * 2 + b
    return -value if negative else value


def decode_flag_mixed(dec, mixer: Mixer, models: list[IntModel]) -> bool:
    return mixer.bit(dec, 0, [m.zero for m in models])


# --- The correction layer -------------------------------------------------------------


def steepness(lattice, step: float) -> list[int]:
    (mr, mc, sr, sc), lstep, values = lattice
    v = values.astype(np.float64)
    out = [0] * (mr * mc)
    for i in range(mr):
        for j in range(mc):
            j0, j1 = max(j - 1, 0), min(j + 1, mc - 1)
            i0, i1 = max(i - 1, 0), min(i + 1, mr - 1)
            gx = (v[i, j1] - v[i, j0]) / float((j1 - j0) * sc) if j1 > j0 else 0.0
            gy = (v[i1, j] - v[i0, j]) / float((i1 - i0) * sr) if i1 > i0 else 0.0
            g = float(np.sqrt(gx * gx + gy * gy)) * lstep / step
            out[i * mc + j] = 0 if g < 0.4 else (1 if g < 1.2 else 2)
    return out


def c2(v: int) -> int:
    return max(-2, min(2, v)) + 2


def c1(v: int) -> int:
    return max(-1, min(1, v)) + 1


BUSY = [0, 1, 2, 3, 4, 4, 5, 5, 5, 6, 6, 6, 6]


def predict_offset(p, taps, o: list[float], cols: int, i: int) -> float:
    r, c = divmod(i, cols)
    if r == 0:
        return 0.0 if c == 0 else o[i - 1]
    n = o[i - cols]
    if c == 0:
        return n
    w, nw = o[i - 1], o[i - cols - 1]
    ne = o[i - cols + 1] if c + 1 < cols else n
    if p == 6 and r >= 2 and c >= 2 and c + 2 < cols:
        x = [w, n, nw, ne, o[i - 2], o[i - 2 * cols], o[i - cols - 2], o[i - 2 * cols + 1],
             o[i - cols + 2]]
        acc = 0.0
        for xv, cv in zip(x, taps):
            acc = acc + cv * xv
        return acc
    if p in (4, 6):
        return ((2.0 * w + n) - nw + ne) / 3.0
    # 5: the median edge detector.
    if nw >= max(w, n):
        return min(w, n)
    if nw <= min(w, n):
        return max(w, n)
    return (w + n) - nw


def decode_correction(payload: bytes, rows: int, cols: int, void: np.ndarray, lattice,
                      step_code: bool) -> np.ndarray:
    """What a correction layer adds to each cell of its tile (0 on voids)."""
    r = Reader(payload, "correction layer")
    step = r.step() if step_code else r.f64()
    if not (np.isfinite(step) and step > 0):
        raise Corrupt(f"correction step {step}")
    model = r.u8()
    if model > 6:
        raise Corrupt(f"correction model {model}")
    taps = None
    if model == 6:
        taps = [float(int.from_bytes(r.take(2), "little", signed=True)) / 4096.0 for _ in range(9)]
    dec = RangeDecoder(r.take(r.remaining()), "correction stream")
    (mr, mc, sr, sc), _, _ = lattice
    steep = steepness(lattice, step)
    vd = void.ravel().tolist()
    if model <= 1:
        n_ctx = 675 if model == 0 else 3375
        models = [IntModel() for _ in range(n_ctx)]
        k = [0] * (rows * cols)
        for i in range(rows * cols):
            if vd[i]:
                continue
            rr, cc = divmod(i, cols)
            st = steep[min(rr // sr, mr - 1) * mc + min(cc // sc, mc - 1)]
            at = lambda a, b, m: max(-m, min(m, k[a * cols + b])) + m  # noqa: E731
            w = at(rr, cc - 1, 2) if cc > 0 else 2
            if rr > 0:
                n = at(rr - 1, cc, 2)
                nw = at(rr - 1, cc - 1, 1) if cc > 0 else 1
                ne = at(rr - 1, cc + 1, 1) if cc + 1 < cols else 1
            else:
                n, nw, ne = 2, 1, 1
            ctx = (((st * 5 + w) * 5 + n) * 3 + nw) * 3 + ne
            if model == 1:
                far = 0
                if cc > 1:
                    far += k[i - 2]
                if rr > 1:
                    far += k[i - 2 * cols]
                if rr > 0 and cc + 2 < cols:
                    far += k[i - cols + 2]
                if rr > 0 and cc > 1:
                    far += k[i - cols - 2]
                ctx = ctx * 5 + c2(far)
            v = decode_int(dec, models[ctx])
            if abs(v) > 1 << 40:
                raise Corrupt("a correction is out of range")
            k[i] = v
        return (step * np.array(k, dtype=np.float64)).reshape(rows, cols)
    # Models 2 to 6: three mixed models; 3 to 6 with block flags; 4 to 6 predicted.
    blocks = model >= 3
    predicted = model >= 4
    width = cols + 4
    plane = [0] * ((rows + 2) * width)
    start = lambda rr: (rr + 2) * width + 2  # noqa: E731
    near_m = [IntModel() for _ in range(3375)]
    far_m = [IntModel() for _ in range(375)]
    busy_m = [IntModel() for _ in range(105)]
    mixer = Mixer(3)
    bcols = -(-cols // 32)
    flags = [False] * (-(-rows // 32) * bcols)
    flag_models = [BitModel() for _ in range(4)]
    offsets = [0.0] * (rows * cols) if predicted else None
    for rr in range(rows):
        if blocks and rr % 32 == 0:
            br = rr // 32
            for bc in range(bcols):
                fw = bc > 0 and flags[br * bcols + bc - 1]
                fn = br > 0 and flags[(br - 1) * bcols + bc]
                flags[br * bcols + bc] = decode_bit(dec, flag_models[int(fw) + 2 * int(fn)])
        if predicted:
            act = [0] * cols
            if rr > 0:
                above = offsets[(rr - 1) * cols : rr * cols]
                for cc in range(cols):
                    n = above[cc]
                    nw = above[cc - 1] if cc > 0 else n
                    ne = above[cc + 1] if cc + 1 < cols else n
                    a = abs(n - nw) + abs(n - ne)
                    act[cc] = 0 if a < 3.0 * step else (1 if a < 10.0 * step else 2)
            st_of = lambda cc: act[cc]  # noqa: E731
        else:
            srow = min(rr // sr, mr - 1) * mc
            st_of = lambda cc: steep[srow + min(cc // sc, mc - 1)]  # noqa: E731
        if blocks:
            runs = [(bc * 32, min((bc + 1) * 32, cols)) for bc in range(bcols)
                    if flags[(rr // 32) * bcols + bc]]
        else:
            runs = [(0, cols)]
        s0 = start(rr)
        for c0, c1_ in runs:
            for cc in range(c0, c1_):
                if vd[rr * cols + cc]:
                    continue
                at = s0 + cc
                row1 = at - width
                row2 = at - 2 * width
                nww, nw, n, ne, nee = (plane[row1 - 2], plane[row1 - 1], plane[row1],
                                       plane[row1 + 1], plane[row1 + 2])
                n2 = plane[row2]
                st = st_of(cc)
                busy = sum(int(plane[row2 + d] != 0) + int(plane[row1 + d] != 0)
                           for d in range(-2, 3))
                ww, w = plane[at - 2], plane[at - 1]
                cw = c2(w)
                near = st * 225 + c2(n) * 9 + c1(nw) * 3 + c1(ne) + cw * 45
                farc = c2(ww + n2 + nee + nww)
                full = near * 5 + farc
                far2 = farc * 75 + cw * 15 + c2(n) * 3 + st
                busy += int(w != 0) + int(ww != 0)
                sign = c2(w + nw + n + ne)
                bctx = (BUSY[busy] * 5 + sign) * 3 + st
                v = decode_int_mixed(dec, mixer, [near_m[full], far_m[far2], busy_m[bctx]])
                if abs(v) > 1 << 40:
                    raise Corrupt("a correction is out of range")
                plane[at] = v
        if predicted:
            for cc in range(cols):
                i = rr * cols + cc
                if not vd[i]:
                    offsets[i] = predict_offset(model, taps, offsets, cols, i) + step * float(
                        plane[s0 + cc]
                    )
    if predicted:
        return np.array(offsets).reshape(rows, cols)
    k = np.array([plane[start(rr) : start(rr) + cols] for rr in range(rows)], dtype=np.float64)
    return step * k


# --- The detail layer -----------------------------------------------------------------

LOW = [1.4021081679297438, 2.0303718560818007, 2.901162556278577, 4.1152851751758455,
       5.8245108637728915, 8.238759934572657, 11.651954647921327, 16.47856064706485]
HIGH = [0.7212613825080759, 0.9834713041227894, 1.4419624041394556, 2.0737604196716712,
        2.9473248765339313, 4.173589458929619, 5.904302327552492, 8.350639020782586]
ALPHA, BETA = -1.586134342059924, -0.052980118572961
GAMMA, DELTA, K97 = 0.882911075530934, 0.443506852043971, 1.230174104914001
CLASS_UPPER = [0, 2, 4, 7, 11, 19, 39]
LOCAL_UPPER = [0, 1, 2, 3, 4, 6, 8, 11, 15, 20, 28, 40, 60]
TREE_UPPER = [0, 1, 2, 4, 7, 12, 20]
RUN = 16
PRIORS_SHA256 = "6dd3c87122bfccce9de1600697f5d60833021fc704765cea621962c0bc5f531e"


def sides(n: int, levels: int) -> list[int]:
    v = [n]
    for _ in range(levels):
        v.append(-(-v[-1] // 2))
    return v


def level_count(rows: int, cols: int) -> int:
    n, level = min(rows, cols), 0
    while level < 8 and -(-n // 2) >= 8:
        n = -(-n // 2)
        level += 1
    return level


def bands(rows: int, cols: int, levels: int):
    """(level, ll, orient, r0, c0, h, w, norm) in coding order."""
    rs, cs = sides(rows, levels), sides(cols, levels)
    L = levels
    out = [(L, True, 0, 0, 0, rs[L], cs[L], 1.0 if L == 0 else LOW[L - 1] * LOW[L - 1])]
    for lv in range(levels, 0, -1):
        lo, hi = LOW[lv - 1], HIGH[lv - 1]
        hr, hc = rs[lv - 1] - rs[lv], cs[lv - 1] - cs[lv]
        out.append((lv, False, 0, 0, cs[lv], rs[lv], hc, lo * hi))
        out.append((lv, False, 1, rs[lv], 0, hr, cs[lv], hi * lo))
        out.append((lv, False, 2, rs[lv], cs[lv], hr, hc, hi * hi))
    return out


def load_priors(path: str):
    """The starting states of the run coder's binary models, docs/format.md."""
    import hashlib

    table = open(path, "rb").read()
    if hashlib.sha256(table).hexdigest() != PRIORS_SHA256:
        raise Corrupt(f"{path}: not the format's table of starting states")
    return [(table[i] | table[i + 1] << 8, table[i + 2]) for i in range(0, len(table), 3)]


def int_model_bits(m: IntModel) -> list:
    """An integer model's binary models in the table's order."""
    out = [m.zero, m.sign] + [m.prefix[k] for k in range(4)]
    for k in range(4):
        out += m.suffix[k]
    return out


class WalkModels:
    def __init__(self, priors):
        self.ll = [IntModel() for _ in range(8)]
        self.local = [IntModel() for _ in range(14 * 6)]
        self.tree = [IntModel() for _ in range(8 * 3 * 6)]
        self.near = [IntModel() for _ in range(8 * 6)]
        self.nn = [IntModel() for _ in range(2 * 6)]
        self.around = [IntModel() for _ in range(3 * 6)]
        self.prev = [IntModel() for _ in range(3 * 6)]
        self.signs = [BitModel() for _ in range(27)]
        self.mixer, self.flag_mixer = Mixer(3), Mixer(3)
        bits = []
        for group in (self.ll, self.local, self.tree, self.near, self.nn, self.around,
                      self.prev):
            for m in group:
                bits += int_model_bits(m)
        bits += self.signs
        if len(bits) != len(priors):
            raise Corrupt("the table of starting states does not fit the models")
        for b, (p, seen) in zip(bits, priors):
            if seen > 0:
                b.p, b.seen = min(max(p, 16), 65536 - 16), seen


def median3(a: int, b: int, c: int) -> int:
    return min(max(a, b), max(min(a, b), c))


def walk_detail(dec: RangeDecoder, rows: int, cols: int, levels: int, m: WalkModels):
    q = [0] * (rows * cols)
    allb = bands(rows, cols, levels)
    A = lambda k: abs(q[k])  # noqa: E731

    def nonzero(a, b):
        return any(q[a:b])

    for bi, (lv, ll, orient, r0, c0, bh, bw, _) in enumerate(allb):
        if ll:
            for i in range(bh):
                for j in range(bw):
                    r, c = r0 + i, c0 + j
                    w = q[r * cols + c - 1] if j > 0 else None
                    n = q[(r - 1) * cols + c] if i > 0 else None
                    nw = q[(r - 1) * cols + c - 1] if i > 0 and j > 0 else None
                    ne = q[(r - 1) * cols + c + 1] if i > 0 and j + 1 < bw else None
                    pw = w if w is not None else (n if n is not None else 0)
                    pn = n if n is not None else (w if w is not None else 0)
                    pnw = nw if nw is not None else (n if n is not None else (w if w is not None else 0))
                    pred = median3(pw, pn, pw + pn - pnw)
                    g = abs(pw - pnw) + abs(pn - pnw) + (abs(pn - ne) if ne is not None else 0)
                    v = pred + decode_int(dec, m.ll[bucket(g, CLASS_UPPER)])
                    if abs(v) > 1 << 40:
                        raise Corrupt("detail layer: coefficient out of range")
                    q[r * cols + c] = v
            continue
        parent = allb[bi - 3] if lv < levels else None
        siblings = allb[bi - orient : bi]
        bc = (3 if orient == 2 else 0) + min(lv - 1, 2)
        for i in range(bh):
            prev = 0
            row0 = (r0 + i) * cols + c0
            j = 0
            while j < bw:
                k = row0 + j
                if j % RUN == 0 and j + RUN <= bw:
                    west = (j > 0 and q[k - 1] != 0) or (j > 1 and q[k - 2] != 0)
                    above = False
                    if i > 0:
                        u = k - cols
                        lo_ = u - 1 if j > 0 else u
                        hi_ = min(u + RUN + 1, u - j + bw)
                        above = nonzero(lo_, hi_)
                    sib = False
                    for (_, _, _, sr0, sc0, sh, sw_, _) in siblings:
                        if i < sh:
                            s0 = (sr0 + i) * cols + sc0 + j
                            s1 = (sr0 + i) * cols + sc0 + min(j + RUN, sw_)
                            if s0 < s1 and nonzero(s0, s1):
                                sib = True
                    if not (west or above or sib):
                        psum, around = 0, 0
                        if parent is not None:
                            (_, _, _, pr0, pc0, ph, pw_, _) = parent
                            pi = min(i // 2, ph - 1)
                            pc0_, pc1_ = min(j // 2, pw_ - 1), min((j + RUN - 1) // 2, pw_ - 1)
                            prow = lambda rr: (pr0 + rr) * cols + pc0  # noqa: E731
                            here = prow(pi)
                            psum = sum(A(here + x) for x in range(pc0_, pc1_ + 1))
                            if pi > 0:
                                around += sum(A(prow(pi - 1) + x) for x in range(pc0_, pc1_ + 1))
                            if pi + 1 < ph:
                                around += sum(A(prow(pi + 1) + x) for x in range(pc0_, pc1_ + 1))
                            if pc0_ > 0:
                                around += A(here + pc0_ - 1)
                            if pc1_ + 1 < pw_:
                                around += A(here + pc1_ + 1)
                        if psum == 0:
                            nn = i > 1 and nonzero(k - 2 * cols, k - 2 * cols + RUN)
                            models = [m.nn[bc * 2 + int(nn)], m.around[bc * 3 + min(around, 2)],
                                      m.prev[bc * 3 + prev]]
                            flag = decode_flag_mixed(dec, m.flag_mixer, models)
                            prev = 1 + int(flag)
                            if not flag:
                                j += RUN
                                continue
                sign = lambda kk: (q[kk] > 0) - (q[kk] < 0) + 1  # noqa: E731
                if j == 0:
                    w, ww, sw = 0, 0, 1
                elif j == 1:
                    w, ww, sw = A(k - 1), 0, sign(k - 1)
                else:
                    w, ww, sw = A(k - 1), A(k - 2), sign(k - 1)
                if i > 0:
                    u = k - cols
                    n = A(u)
                    nw = A(u - 1) if j > 0 else 0
                    ne = A(u + 1) if j + 1 < bw else 0
                    nn = A(u - cols) if i > 1 else 0
                    sn = sign(u)
                else:
                    n, nw, ne, nn, sn = 0, 0, 0, 0, 1
                p, around = 0, 0
                if parent is not None:
                    (_, _, _, pr0, pc0, ph, pw_, _) = parent
                    pi, pj = min(i // 2, ph - 1), min(j // 2, pw_ - 1)
                    kp = (pr0 + pi) * cols + pc0 + pj
                    p = A(kp)
                    if pi > 0:
                        around += A(kp - cols)
                    if pi + 1 < ph:
                        around += A(kp + cols)
                    if pj > 0:
                        around += A(kp - 1)
                    if pj + 1 < pw_:
                        around += A(kp + 1)
                sibsum = sum(A((sr0 + i) * cols + sc0 + j)
                             for (_, _, _, sr0, sc0, sh, sw_, _) in siblings if i < sh and j < sw_)
                local = bc * 14 + bucket(2 * (w + n) + nw + ne + ww + nn, LOCAL_UPPER)
                tree = (bc * 3 + min(sibsum, 2)) * 8 + bucket(2 * p + around, TREE_UPPER)
                near = bc * 8 + bucket(2 * (w + n) + nw + ne + 2 * p, CLASS_UPPER)
                v = decode_int_mixed(dec, m.mixer, [m.local[local], m.tree[tree], m.near[near]],
                                     sign=m.signs[orient * 9 + sw * 3 + sn])
                if abs(v) > 1 << 40:
                    raise Corrupt("detail layer: coefficient out of range")
                q[k] = v
                j += 1
    return q


def lift(x: np.ndarray, first: int, c: float) -> None:
    """One lifting step along axis 0 over the samples of parity `first`, mirrored ends."""
    n = x.shape[0]
    i = first
    if i == 0:
        x[0] += c * (x[1] + x[1])
        i = 2
    idx = np.arange(i, n - 1, 2)
    if idx.size:
        x[idx] += c * (x[idx - 1] + x[idx + 1])
        i = int(idx[-1]) + 2
    if i < n:
        x[i] += c * (x[i - 1] + x[i - 1])


def inverse_lines(x: np.ndarray) -> np.ndarray:
    """The inverse 1-D transform of every column of x (axis 0)."""
    n = x.shape[0]
    if n < 2:
        return x
    low = -(-n // 2)
    t = np.empty_like(x)
    t[0::2] = x[:low] * K97
    t[1::2] = x[low:] / K97
    lift(t, 0, -DELTA)
    lift(t, 1, -GAMMA)
    lift(t, 0, -BETA)
    lift(t, 1, -ALPHA)
    return t


def decode_detail(payload: bytes, rows: int, cols: int, priors) -> np.ndarray:
    r = Reader(payload, "detail layer")
    delta = r.step()
    v = r.leb128()
    levels, theta = v % 16, v // 16
    if levels > 8 or levels > level_count(rows, cols) or theta > 32:
        raise Corrupt(f"detail layer: {levels} levels, offset {theta}/64")
    dec = RangeDecoder(r.take(r.remaining()), "detail layer")
    q = walk_detail(dec, rows, cols, levels, WalkModels(priors))
    x = np.array(q, dtype=np.float64).reshape(rows, cols)
    off = theta / 64.0
    for (_, ll, _, r0, c0, bh, bw, norm) in bands(rows, cols, levels):
        step = delta / norm
        b = x[r0 : r0 + bh, c0 : c0 + bw]
        nz = b != 0.0
        if ll:
            b[nz] = b[nz] * step
        else:
            b[nz] = np.sign(b[nz]) * (np.abs(b[nz]) - off) * step
    rs, cs = sides(rows, levels), sides(cols, levels)
    for lv in range(levels - 1, -1, -1):
        h, w = rs[lv], cs[lv]
        block = x[:h, :w]
        block = inverse_lines(block)           # the columns
        block = inverse_lines(block.T).T       # then the rows
        x[:h, :w] = block
    if not np.all(np.isfinite(x)):
        raise Corrupt("detail layer: values past the range of f64")
    return x


# --- Sample types and the curvature limit ---------------------------------------------


def represent(z: np.ndarray, sample: str) -> np.ndarray:
    lo, hi = BOUNDS[sample]
    if sample == "float64":
        return z
    nan = np.isnan(z)
    if sample == "float32":
        out = np.clip(z, lo, hi).astype(np.float32).astype(np.float64)
    else:
        # Half away from zero (the fraction z - trunc(z) is exact), then clamped.
        whole = np.trunc(z)
        frac = z - whole
        out = np.clip(whole + np.where(np.abs(frac) >= 0.5, np.sign(frac), 0.0), lo, hi)
    out[nan] = np.nan
    return out


def represent1(v: float, sample: str) -> float:
    return float(represent(np.array([v]), sample)[0])


def next_value(v: float, down: bool, sample: str) -> float:
    if sample == "float64":
        return float(np.nextafter(v, -np.inf if down else np.inf))
    if sample == "float32":
        return float(np.nextafter(np.float32(v), np.float32(-np.inf if down else np.inf)))
    return v - 1.0 if down else v + 1.0


def limit_curvature(z: np.ndarray, sample: str, limit: float) -> np.ndarray:
    """docs/format.md, *CURV*: row-major sweeps, each cell off the border moved within
    `limit` of its neighbours' mean where the type holds such a value."""
    z = represent(z, sample)
    rows, cols = z.shape
    if rows < 3 or cols < 3:
        return z
    v = z.ravel().tolist()
    for _ in range(100):
        moved = False
        for r in range(1, rows - 1):
            for i in range(r * cols + 1, (r + 1) * cols - 1):
                x = v[i]
                mean = (((v[i - cols] + v[i + cols]) + v[i - 1]) + v[i + 1]) / 4.0
                if mean != mean or x != x:  # a void in or beside the cell
                    continue
                if abs(mean - x) <= limit:
                    continue

                def end(y, inwards_down):
                    w = represent1(y, sample)
                    for _ in range(4):
                        if abs(mean - w) <= limit:
                            return w
                        w = next_value(w, inwards_down, sample)
                    return None

                lo, hi = end(mean - limit, False), end(mean + limit, True)
                if lo is None or hi is None or lo > hi:
                    continue
                w = represent1(min(max(x, lo), hi), sample)
                if w != x and abs(mean - w) <= limit:
                    v[i] = w
                    moved = True
        if not moved:
            break
    return np.array(v).reshape(rows, cols)


# --- The container ---------------------------------------------------------------------


def read_header(data: bytes):
    if data[:8] != MAGIC:
        raise Corrupt("not an odetlap file (bad magic bytes)")
    r = Reader(data[8:], "header")
    major, minor = r.u8(), r.u8()
    if major != FORMAT[0] or minor > FORMAT[1]:
        raise Corrupt(f"unsupported format version {major}.{minor} (this decoder reads 1.0)")
    required = r.leb128()
    if required:
        raise Corrupt(f"the file needs format features {required:#x}")
    length = r.leb128()
    if len(data) != length:
        raise Corrupt(f"the header gives {length} bytes, the file has {len(data)}")
    if zlib.crc32(data[:-4]) != int.from_bytes(data[-4:], "little"):
        raise Corrupt("checksum mismatch")
    body = Reader(data[8 + r.pos : -4], "header")
    rows, cols = body.leb128(), body.leb128()
    sample = SAMPLE_TYPES.get(body.u8())
    method, flags, layers = body.u8(), body.u8(), body.u8()
    if sample is None or method != 1 or flags & ~1 or layers & ~15 or rows < 2 or cols < 2:
        raise Corrupt("header fields out of range")
    r_weight = body.number()
    nodata = body.number() if flags & 1 else None
    sections = {}
    for _ in range(body.leb128()):
        sid, n = body.u8(), body.leb128()
        payload = body.take(n)
        if sid in sections:
            raise Corrupt(f"section id {sid} twice")
        if sid in SECTION_TAGS:
            sections[sid] = payload
        elif sid < 128:
            raise Corrupt(f"unknown section id {sid}")
    if body.remaining():
        raise Corrupt("bytes after the last section")
    return dict(rows=rows, cols=cols, sample=sample, r=r_weight, nodata=nodata,
                layers=layers, sections=sections)


def tiles(dir_bytes: bytes, rows: int, cols: int):
    """The tile directory: (rect, kind, payload length) per tile, row-major."""
    r = Reader(dir_bytes, "TDIR")
    layout = r.u8()
    if layout == 0:
        spans_r, spans_c = [(0, rows)], [(0, cols)]
    elif layout == 1:
        size = r.leb128()
        if not 16 <= size <= max(rows, cols, 16):
            raise Corrupt(f"tile size {size}")
        tr, tc = -(-rows // size), -(-cols // size)
        spans_r = [(i * rows // tr, (i + 1) * rows // tr) for i in range(tr)]
        spans_c = [(j * cols // tc, (j + 1) * cols // tc) for j in range(tc)]
    else:
        raise Corrupt(f"tile layout kind {layout}")
    count = r.leb128()
    if count != len(spans_r) * len(spans_c):
        raise Corrupt(f"{count} tiles where the layout has {len(spans_r) * len(spans_c)}")
    out = []
    for sr_ in spans_r:
        for sc_ in spans_c:
            kind, n = r.u8(), r.leb128()
            out.append(((sr_[0], sr_[1], sc_[0], sc_[1]), kind, n))
    if r.remaining():
        raise Corrupt("TDIR: bytes after the last tile")
    return out


def decode(data: bytes) -> np.ndarray:
    h = read_header(data)
    rows, cols, sample, sec = h["rows"], h["cols"], h["sample"], h["sections"]
    mask = decode_mask(sec[2], rows, cols) if 2 in sec else np.zeros((rows, cols), bool)
    limit = None
    if 5 in sec:
        cr = Reader(sec[5], "CURV")
        limit = cr.step()
        if cr.remaining():
            raise Corrupt("CURV: bytes after the limit")
    if 3 not in sec or 4 not in sec:
        raise Corrupt("no TDIR or TDAT section")
    out = np.full((rows, cols), np.nan)
    priors = None
    data_r = Reader(sec[4], "TDAT")
    for (r0, r1, c0, c1), kind, n in tiles(sec[3], rows, cols):
        payload = data_r.take(n)
        void = mask[r0:r1, c0:c1]
        if kind == 0:
            if n or not void.all():
                raise Corrupt("a tile of voids holds valid cells or bytes")
            continue
        tr, tc = r1 - r0, c1 - c0
        layer = None
        if kind == 1:
            nodes = payload
        elif kind == 2:
            p = Reader(payload, "tile payload")
            nodes = p.take(p.leb128())
            layer = p.take(p.remaining())
        elif kind == 3:
            p = Reader(payload, "tile payload")
            nodes = p.take(p.leb128())
            detail = p.take(p.leb128())
            layer = p.take(p.remaining()) or None
        else:
            raise Corrupt(f"tile payload kind {kind}")
        short = kind == 3
        lattice = decode_lattice(nodes, tr, tc, step_code=short)
        z = lattice_surface(*lattice, h["r"], tr, tc)
        if kind == 3:
            if priors is None:
                priors = load_priors(PRIORS_PATH)
            z = z + decode_detail(detail, tr, tc, priors)
        if layer is not None:
            z = z + decode_correction(layer, tr, tc, void, lattice, step_code=short)
        z = represent(z, sample)
        z[void] = np.nan
        if limit is not None:
            z = limit_curvature(z, sample, limit)
        out[r0:r1, c0:c1] = z
    if data_r.remaining():
        raise Corrupt("TDAT: bytes after the last payload")
    out[mask] = np.nan
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print("usage: python3 spec/decode.py IN.odtl OUT.npy", file=sys.stderr)
        return 2
    try:
        grid = decode(open(argv[1], "rb").read())
    except (Corrupt, NotImplementedError, OSError) as e:
        print(f"decode.py: {argv[1]}: {e}", file=sys.stderr)
        return 2
    np.save(argv[2], grid)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
