"""Shortest round-trip text of float64 values as Python's ``repr`` writes them (Ryu), and CSV rows.

The digits are those of the Ryu algorithm (Ulf Adams, "Ryu: fast float-to-string conversion",
PLDI 2018): the shortest decimal that reads back as the same double, and of those the closest,
ties to even, which is what ``repr`` (David Gay's shortest mode) gives.  The layout is
``repr``'s: positional when the decimal point falls in ``-4 < decpt <= 16`` (``0.0001``,
``1234.5``, ``1e+16`` beyond), else one digit, the rest after a dot, and an exponent of at least
two digits with its sign (``1e-05``, ``2.5e+300``); integral values end in ``.0``; ``nan``,
``inf``, ``-inf``, ``-0.0``.

Every step is 64-bit unsigned integer arithmetic (the 64 x 128-bit products of the method are
split into 32-bit halves), so the result does not depend on the compiler.  The tables
``POW5_INV`` (342 x 2) and ``POW5`` (326 x 2) hold ``floor(2**(bitlen(5**i) - 1 + 125) / 5**i) + 1``
and ``5**i`` scaled to 125 bits, low and high 64-bit words, computed here with Python integers.
:func:`write_reprs` (texts) and :func:`write_rows` (whole CSV rows of float, integer and text
columns) are saved as machine code by ``ntheo warmup`` (:mod:`.native`) for the CSV writer;
they are tested against ``repr`` on random bit patterns and on the edge cases, and against the
writer's pyarrow path byte for byte.
"""

from __future__ import annotations

import numpy as np

from .jit import njit

__all__ = ["POW5", "POW5_INV", "MAX_CHARS", "d2d", "write_int", "write_repr", "write_reprs", "write_rows"]

#: Longest text of one value (``-1.2345678901234567e-308``).
MAX_CHARS = 24

_M64 = (1 << 64) - 1


def _tables() -> tuple[np.ndarray, np.ndarray]:
    """``(POW5_INV (342, 2), POW5 (326, 2))`` as uint64 (low, high) words (module docstring)."""
    inv = np.empty((342, 2), np.uint64)
    pos = np.empty((326, 2), np.uint64)
    for i in range(326):
        p = 5**i
        j = p.bit_length() - 125
        v = p >> j if j >= 0 else p << -j
        pos[i, 0], pos[i, 1] = v & _M64, v >> 64
    for i in range(342):
        p = 5**i
        v = (1 << (p.bit_length() - 1 + 125)) // p + 1
        inv[i, 0], inv[i, 1] = v & _M64, v >> 64
    return inv, pos


POW5_INV, POW5 = _tables()

_U = np.uint64
_LO32 = np.uint64(0xFFFFFFFF)


@njit
def _mul_shift(m: int, lo: int, hi: int, j: int) -> int:
    """``(m * (hi * 2**64 + lo)) >> j`` for ``64 < j < 128``, all uint64 (m < 2**55)."""
    s32 = _U(32)
    m_lo, m_hi = m & _LO32, m >> s32
    # m * hi: a 128-bit product (low1, high1)
    a, b = hi & _LO32, hi >> s32
    b00, b01, b10, b11 = m_lo * a, m_lo * b, m_hi * a, m_hi * b
    mid1 = b10 + (b00 >> s32)
    mid2 = b01 + (mid1 & _LO32)
    high1 = b11 + (mid1 >> s32) + (mid2 >> s32)
    low1 = (mid2 << s32) | (b00 & _LO32)
    # m * lo: its high word only
    a, b = lo & _LO32, lo >> s32
    b00, b01, b10, b11 = m_lo * a, m_lo * b, m_hi * a, m_hi * b
    mid1 = b10 + (b00 >> s32)
    mid2 = b01 + (mid1 & _LO32)
    high0 = b11 + (mid1 >> s32) + (mid2 >> s32)
    total = high0 + low1
    if total < high0:
        high1 += _U(1)
    d = _U(j - 64)
    return (high1 << (_U(64) - d)) | (total >> d)


@njit
def _pow5_factor(v: int) -> int:
    """How many times 5 divides ``v`` (> 0)."""
    n = 0
    while v % _U(5) == _U(0):
        v //= _U(5)
        n += 1
    return n


@njit
def d2d(mantissa: int, exponent: int) -> tuple[int, int]:  # noqa: C901
    # complex by design: Ryu's case split (the sign of e2, trailing zeros) is one algorithm
    """The shortest decimal ``(digits, e10)`` of the finite nonzero double of IEEE fields (uint64).

    ``digits * 10**e10`` reads back as the double; the fewest digits, the closest to it.
    """
    if exponent == _U(0):
        e2 = 1 - 1023 - 52 - 2
        m2 = mantissa
    else:
        e2 = np.int64(exponent) - 1023 - 52 - 2
        m2 = (_U(1) << _U(52)) | mantissa
    accept = (m2 & _U(1)) == _U(0)
    mv = _U(4) * m2
    mm_shift = _U(1) if (mantissa != _U(0) or exponent <= _U(1)) else _U(0)
    vm_tz = False
    vr_tz = False
    if e2 >= 0:
        q = ((e2 * 78913) >> 18) - (1 if e2 > 3 else 0)
        e10 = q
        k = 125 + (((q * 1217359) >> 19) + 1) - 1
        i = -e2 + q + k
        lo, hi = POW5_INV[q, 0], POW5_INV[q, 1]
        vr = _mul_shift(mv, lo, hi, i)
        vp = _mul_shift(mv + _U(2), lo, hi, i)
        vm = _mul_shift(mv - _U(1) - mm_shift, lo, hi, i)
        if q <= 21:
            if mv % _U(5) == _U(0):
                vr_tz = _pow5_factor(mv) >= q
            elif accept:
                vm_tz = _pow5_factor(mv - _U(1) - mm_shift) >= q
            elif _pow5_factor(mv + _U(2)) >= q:
                vp -= _U(1)
    else:
        q = ((-e2 * 732923) >> 20) - (1 if -e2 > 1 else 0)
        e10 = q + e2
        i = -e2 - q
        k = (((i * 1217359) >> 19) + 1) - 125
        j = q - k
        lo, hi = POW5[i, 0], POW5[i, 1]
        vr = _mul_shift(mv, lo, hi, j)
        vp = _mul_shift(mv + _U(2), lo, hi, j)
        vm = _mul_shift(mv - _U(1) - mm_shift, lo, hi, j)
        if q <= 1:
            vr_tz = True
            if accept:
                vm_tz = mm_shift == _U(1)
            else:
                vp -= _U(1)
        elif q < 63:
            vr_tz = (mv & ((_U(1) << _U(q)) - _U(1))) == _U(0)
    removed = 0
    last = _U(0)
    ten = _U(10)
    if vm_tz or vr_tz:  # the rare general case
        while vp // ten > vm // ten:
            vm_tz = vm_tz and vm % ten == _U(0)
            vr_tz = vr_tz and last == _U(0)
            last = vr % ten
            vr, vp, vm = vr // ten, vp // ten, vm // ten
            removed += 1
        if vm_tz:
            while vm % ten == _U(0):
                vr_tz = vr_tz and last == _U(0)
                last = vr % ten
                vr, vp, vm = vr // ten, vp // ten, vm // ten
                removed += 1
        if vr_tz and last == _U(5) and vr % _U(2) == _U(0):
            last = _U(4)  # exactly ...50..0: round to even
        up = (vr == vm and (not accept or not vm_tz)) or last >= _U(5)
    else:
        up = False
        hundred = _U(100)
        if vp // hundred > vm // hundred:
            up = vr % hundred >= _U(50)
            vr, vp, vm = vr // hundred, vp // hundred, vm // hundred
            removed += 2
        while vp // ten > vm // ten:
            up = vr % ten >= _U(5)
            vr, vp, vm = vr // ten, vp // ten, vm // ten
            removed += 1
        up = up or vr == vm
    return vr + (_U(1) if up else _U(0)), e10 + removed


@njit
def _put(out: np.ndarray, pos: int, a: int, b: int, c: int, d: int) -> int:
    """Write the characters ``a b c d`` (codes; 0: none) at ``out[pos:]``; the position after them."""
    for ch in (a, b, c, d):
        if ch:
            out[pos] = ch
            pos += 1
    return pos


@njit
def write_repr(b: int, out: np.ndarray, pos: int, digits: np.ndarray) -> int:  # noqa: C901
    # complex by design: repr's layouts (fixed, exponent, the special values) in one function
    """Write the ``repr`` text of the double of bit pattern ``b`` (uint64) at ``out[pos:]``; the end.

    At most :data:`MAX_CHARS` bytes; ``digits``: uint8 scratch of 20.
    """
    negative = (b >> _U(63)) != _U(0)
    mantissa = b & ((_U(1) << _U(52)) - _U(1))
    exponent = (b >> _U(52)) & _U(0x7FF)
    if exponent == _U(0x7FF):
        if mantissa != _U(0):
            return _put(out, pos, 110, 97, 110, 0)  # nan
        if negative:
            return _put(out, pos, 45, 105, 110, 102)  # -inf
        return _put(out, pos, 105, 110, 102, 0)  # inf
    if negative:
        out[pos] = 45  # '-'
        pos += 1
    if exponent == _U(0) and mantissa == _U(0):
        return _put(out, pos, 48, 46, 48, 0)  # 0.0
    v, e10 = d2d(mantissa, exponent)
    nd = 0
    while v > _U(0) or nd == 0:
        digits[nd] = 48 + np.uint8(v % _U(10))
        v //= _U(10)
        nd += 1
    # digits[nd - 1] is the first digit; the value is 0.d1d2..dn * 10**decpt
    decpt = e10 + nd
    if -4 < decpt <= 16:
        if decpt <= 0:
            out[pos] = 48
            out[pos + 1] = 46
            pos += 2
            for _ in range(-decpt):
                out[pos] = 48
                pos += 1
            for t in range(nd - 1, -1, -1):
                out[pos] = digits[t]
                pos += 1
            return pos
        for t in range(nd):
            if t == decpt:
                out[pos] = 46
                pos += 1
            out[pos] = digits[nd - 1 - t]
            pos += 1
        for _ in range(decpt - nd):
            out[pos] = 48
            pos += 1
        if decpt >= nd:
            out[pos] = 46
            out[pos + 1] = 48
            pos += 2
        return pos
    out[pos] = digits[nd - 1]
    pos += 1
    if nd > 1:
        out[pos] = 46
        pos += 1
        for t in range(nd - 2, -1, -1):
            out[pos] = digits[t]
            pos += 1
    x = decpt - 1
    out[pos] = 101  # 'e'
    out[pos + 1] = 45 if x < 0 else 43
    pos += 2
    x = -x if x < 0 else x
    if x >= 100:
        out[pos] = 48 + x // 100
        pos += 1
    out[pos] = 48 + (x // 10) % 10
    out[pos + 1] = 48 + x % 10
    return pos + 2


@njit
def write_reprs(bits: np.ndarray, out: np.ndarray, offsets: np.ndarray) -> int:
    """The ``repr`` text of each double of ``bits`` (its uint64 bit patterns, (n,)), one after another.

    ``out``: uint8, at least ``n * MAX_CHARS``; ``offsets`` (n + 1,) int32 receives where each
    text starts (``offsets[n]``: the end).  Returns the bytes written.
    """
    digits = np.empty(20, np.uint8)
    pos = 0
    offsets[0] = 0
    for n in range(bits.shape[0]):
        pos = write_repr(bits[n], out, pos, digits)
        offsets[n + 1] = pos
    return pos


@njit
def write_int(v: int, out: np.ndarray, pos: int, digits: np.ndarray) -> int:
    """Write ``str(v)`` of an int64 at ``out[pos:]`` (at most 20 bytes); the end."""
    if v < 0:
        out[pos] = 45
        pos += 1
        u = _U(0) - _U(v)  # two's complement: right for the most negative int64 too
    else:
        u = _U(v)
    nd = 0
    while u > _U(0) or nd == 0:
        digits[nd] = 48 + np.uint8(u % _U(10))
        u //= _U(10)
        nd += 1
    for t in range(nd - 1, -1, -1):
        out[pos] = digits[t]
        pos += 1
    return pos


@njit
def write_rows(
    kinds: np.ndarray,
    index: np.ndarray,
    floats: np.ndarray,
    ints: np.ndarray,
    codes: np.ndarray,
    texts: np.ndarray,
    starts: np.ndarray,
    out: np.ndarray,
    row_max: int,
    lo: int,
    hi: int,
) -> int:
    """CSV rows ``lo..hi-1`` (fields joined by ``,``, rows ended by LF) into ``out``; the bytes written.

    Column ``c`` is a float (``kinds[c] == 0``: row ``index[c]`` of ``floats`` (nf, N), uint64
    bit patterns, written as ``repr``), an integer (1: of ``ints`` (ni, N) int64, as ``str``) or
    a text (2: the code ``codes[index[c], r]`` into ``texts``, uint8, text ``k`` at
    ``starts[k]:starts[k + 1]``).
    Returns -1, with ``out`` partly written, when a row might not fit (``row_max`` bytes free).
    """
    digits = np.empty(20, np.uint8)
    pos = 0
    cap = out.shape[0]
    last = kinds.shape[0] - 1
    for r in range(lo, hi):
        if pos + row_max > cap:
            return -1
        for c in range(last + 1):
            k = kinds[c]
            if k == 0:
                pos = write_repr(floats[index[c], r], out, pos, digits)
            elif k == 1:
                pos = write_int(ints[index[c], r], out, pos, digits)
            else:
                code = codes[index[c], r]
                for t in range(starts[code], starts[code + 1]):
                    out[pos] = texts[t]
                    pos += 1
            out[pos] = 10 if c == last else 44
            pos += 1
    return pos
