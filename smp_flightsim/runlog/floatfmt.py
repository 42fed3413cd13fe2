"""Compiled float formatting for the run log: Python's `repr` of a float, about ten times faster.

`repr` is the shortest decimal that reads back as the same double (the closest such decimal
when there are several); CPython finds it with David Gay's dtoa, which costs about 0.5 us per
double and was a third of a logged `fly`. Ryu (Ulf Adams, PLDI 2018) finds the same digits with
a few 64 x 128-bit products; the digits are then laid out as CPython does (positional for
decimal exponents -4 .. 15, else d.ddde+XX; ".0" on integers; "nan", "inf", "-inf").
The tables of 5^i and 2^k / 5^i are computed exactly here from Python integers.
"""

from __future__ import annotations

import numpy as np

from smp_flightsim.jit import kernel

_POW5_INV_BITCOUNT = 125
_POW5_BITCOUNT = 125
_MASK64 = (1 << 64) - 1


def _tables() -> tuple[np.ndarray, np.ndarray]:
    """Ryu's double tables as (n, 2) uint64 [low, high] words: 2^k / 5^i + 1 and 5^i, 125 bits each."""
    inv = np.empty((342, 2), dtype=np.uint64)
    for i in range(342):
        p = 5**i
        v = (1 << (p.bit_length() - 1 + _POW5_INV_BITCOUNT)) // p + 1
        inv[i] = (v & _MASK64, v >> 64)
    split = np.empty((326, 2), dtype=np.uint64)
    for i in range(326):
        p = 5**i
        shift = p.bit_length() - _POW5_BITCOUNT
        v = p >> shift if shift >= 0 else p << -shift
        split[i] = (v & _MASK64, v >> 64)
    return inv, split


_POW5_INV_SPLIT, _POW5_SPLIT = _tables()
_DIGIT_PAIRS = np.frombuffer("".join(f"{i:02d}" for i in range(100)).encode("ascii"), dtype=np.uint8).copy()  # "00" .. "99"
_POW10 = np.array([10**i for i in range(20)], dtype=np.uint64)


@kernel
def _umul128(a: np.uint64, b: np.uint64) -> tuple[np.uint64, np.uint64]:
    """The 128-bit product a b as (low, high) 64-bit words."""
    m32 = np.uint64(0xFFFFFFFF)
    s32 = np.uint64(32)
    a_lo, a_hi = a & m32, a >> s32
    b_lo, b_hi = b & m32, b >> s32
    b00 = a_lo * b_lo
    mid1 = a_hi * b_lo + (b00 >> s32)
    mid2 = a_lo * b_hi + (mid1 & m32)
    hi = a_hi * b_hi + (mid1 >> s32) + (mid2 >> s32)
    lo = (mid2 << s32) | (b00 & m32)
    return lo, hi


@kernel
def _mul_shift(m: np.uint64, lo: np.uint64, hi: np.uint64, j: int) -> np.uint64:
    """(m * [hi:lo]) >> j for 64 < j < 128."""
    b0_lo, b0_hi = _umul128(m, lo)
    b2_lo, b2_hi = _umul128(m, hi)
    s_lo = b0_hi + b2_lo
    s_hi = b2_hi + np.uint64(1 if s_lo < b0_hi else 0)
    d = np.uint64(j - 64)
    return (s_hi << (np.uint64(64) - d)) | (s_lo >> d)


@kernel
def _pow5_factor(v: np.uint64) -> int:
    n = 0
    while v % np.uint64(5) == np.uint64(0):
        v //= np.uint64(5)
        n += 1
    return n


@kernel
def _pow5_bits(e: int) -> int:
    return ((e * 1217359) >> 19) + 1


@kernel
def shortest(bits: np.uint64) -> tuple[np.uint64, int]:
    """Ryu: (digits, e10) with x = digits 10^e10 for the positive finite double x of IEEE bit
    pattern `bits`, digits the shortest that reads back as x (the closest if several)."""
    ieee_m = bits & np.uint64((1 << 52) - 1)
    ieee_e = int((bits >> np.uint64(52)) & np.uint64(0x7FF))
    if ieee_e == 0:
        e2 = 1 - 1023 - 52 - 2
        m2 = ieee_m
    else:
        e2 = ieee_e - 1023 - 52 - 2
        m2 = (np.uint64(1) << np.uint64(52)) | ieee_m
    accept_bounds = (m2 & np.uint64(1)) == np.uint64(0)
    mv = np.uint64(4) * m2
    mm_shift = np.uint64(1 if (ieee_m != np.uint64(0) or ieee_e <= 1) else 0)
    vm_trailing = False
    vr_trailing = False
    if e2 >= 0:
        q = ((e2 * 78913) >> 18) - (1 if e2 > 3 else 0)
        e10 = q
        k = _POW5_INV_BITCOUNT + _pow5_bits(q) - 1
        i = -e2 + q + k
        lo, hi = _POW5_INV_SPLIT[q, 0], _POW5_INV_SPLIT[q, 1]
        vr = _mul_shift(mv, lo, hi, i)
        vp = _mul_shift(mv + np.uint64(2), lo, hi, i)
        vm = _mul_shift(mv - np.uint64(1) - mm_shift, lo, hi, i)
        if q <= 21:
            if mv % np.uint64(5) == np.uint64(0):
                vr_trailing = _pow5_factor(mv) >= q
            elif accept_bounds:
                vm_trailing = _pow5_factor(mv - np.uint64(1) - mm_shift) >= q
            elif _pow5_factor(mv + np.uint64(2)) >= q:
                vp -= np.uint64(1)
    else:
        q = ((-e2 * 732923) >> 20) - (1 if -e2 > 1 else 0)
        e10 = q + e2
        i = -e2 - q
        k = _pow5_bits(i) - _POW5_BITCOUNT
        j = q - k
        lo, hi = _POW5_SPLIT[i, 0], _POW5_SPLIT[i, 1]
        vr = _mul_shift(mv, lo, hi, j)
        vp = _mul_shift(mv + np.uint64(2), lo, hi, j)
        vm = _mul_shift(mv - np.uint64(1) - mm_shift, lo, hi, j)
        if q <= 1:
            vr_trailing = True
            if accept_bounds:
                vm_trailing = mm_shift == np.uint64(1)
            else:
                vp -= np.uint64(1)
        elif q < 63:
            vr_trailing = (mv & ((np.uint64(1) << np.uint64(q)) - np.uint64(1))) == np.uint64(0)
    ten = np.uint64(10)
    removed = 0
    last = np.uint64(0)
    if vm_trailing or vr_trailing:
        while vp // ten > vm // ten:
            vm_trailing = vm_trailing and vm % ten == np.uint64(0)
            vr_trailing = vr_trailing and last == np.uint64(0)
            last = vr % ten
            vr //= ten
            vp //= ten
            vm //= ten
            removed += 1
        if vm_trailing:
            while vm % ten == np.uint64(0):
                vr_trailing = vr_trailing and last == np.uint64(0)
                last = vr % ten
                vr //= ten
                vp //= ten
                vm //= ten
                removed += 1
        if vr_trailing and last == np.uint64(5) and vr % np.uint64(2) == np.uint64(0):
            last = np.uint64(4)  # round to even
        up = (vr == vm and (not accept_bounds or not vm_trailing)) or last >= np.uint64(5)
    else:
        up = False
        while vp // ten > vm // ten:
            up = vr % ten >= np.uint64(5)
            vr //= ten
            vp //= ten
            vm //= ten
            removed += 1
        up = vr == vm or up
    return vr + np.uint64(1 if up else 0), e10 + removed


@kernel
def _put_uint(out: np.ndarray, pos: int, v: np.uint64, n: int) -> None:
    """The n decimal digits of v at out[pos:pos + n] (zero-padded), two at a time."""
    i = pos + n
    hundred = np.uint64(100)
    while i - pos >= 2:
        r = 2 * int(v % hundred)
        v //= hundred
        i -= 2
        out[i] = _DIGIT_PAIRS[r]
        out[i + 1] = _DIGIT_PAIRS[r + 1]
    if i > pos:
        out[pos] = 48 + int(v % np.uint64(10))


@kernel
def _n_digits(v: np.uint64) -> int:
    n = 1
    while n < 20 and v >= _POW10[n]:
        n += 1
    return n


@kernel
def _put3(out: np.ndarray, pos: int, a: int, b: int, c: int) -> int:
    out[pos], out[pos + 1], out[pos + 2] = a, b, c
    return pos + 3


@kernel
def put_repr(out: np.ndarray, pos: int, x: float, bits: np.uint64) -> int:
    """Write repr(x) as ASCII at out[pos:] (uint8), bits being x's IEEE bit pattern; the position after it."""
    if x != x:
        return _put3(out, pos, 110, 97, 110)  # nan
    if bits >> np.uint64(63):
        out[pos] = 45  # '-'
        pos += 1
        x = -x
    if x == np.inf:
        return _put3(out, pos, 105, 110, 102)  # inf
    if x == 0.0:
        return _put3(out, pos, 48, 46, 48)  # 0.0
    digits, e10 = shortest(bits & np.uint64(0x7FFFFFFFFFFFFFFF))
    n = _n_digits(digits)
    decpt = n + e10  # x = 0.d1d2...dn 10^decpt
    if -4 < decpt <= 16:
        if decpt <= 0:
            out[pos] = 48
            out[pos + 1] = 46
            pos += 2
            for _ in range(-decpt):
                out[pos] = 48
                pos += 1
            _put_uint(out, pos, digits, n)
            return pos + n
        if decpt >= n:
            _put_uint(out, pos, digits, n)
            pos += n
            for _ in range(decpt - n):
                out[pos] = 48
                pos += 1
            out[pos] = 46
            out[pos + 1] = 48
            return pos + 2
        _put_uint(out, pos, digits // _POW10[n - decpt], decpt)
        pos += decpt
        out[pos] = 46
        _put_uint(out, pos + 1, digits % _POW10[n - decpt], n - decpt)
        return pos + 1 + n - decpt
    _put_uint(out, pos, digits, n)
    if n > 1:  # d.ddd: move the first digit in front of a point
        for i in range(n, 1, -1):
            out[pos + i] = out[pos + i - 1]
        out[pos + 1] = 46
        pos += n + 1
    else:
        pos += 1
    e = decpt - 1
    out[pos] = 101  # 'e'
    out[pos + 1] = 45 if e < 0 else 43
    pos += 2
    e = abs(e)
    ne = max(2, _n_digits(np.uint64(e)))
    _put_uint(out, pos, np.uint64(e), ne)
    return pos + ne


@kernel
def _put_int(out: np.ndarray, pos: int, v: int) -> int:
    if v < 0:
        out[pos] = 45
        pos += 1
        v = -v
    n = _n_digits(np.uint64(v))
    _put_uint(out, pos, np.uint64(v), n)
    return pos + n


@kernel
def csv_rows(rows: np.ndarray, int_column: int, blank_nan: np.ndarray) -> np.ndarray:
    """CSV text (ASCII bytes) of rows (n, m), each cell as `repr`, column int_column as an
    integer (truncated), NaN as an empty cell in the columns where blank_nan (m,) is set; one
    line per row, each ending in a newline."""
    n, m = rows.shape
    bits = rows.view(np.uint64)
    out = np.empty(n * (25 * m + 1), dtype=np.uint8)  # a repr has at most 24 characters
    pos = 0
    for r in range(n):
        for c in range(m):
            if c > 0:
                out[pos] = 44  # ','
                pos += 1
            x = rows[r, c]
            if c == int_column:
                pos = _put_int(out, pos, int(x))
            elif not (blank_nan[c] and x != x):
                pos = put_repr(out, pos, x, bits[r, c])
        out[pos] = 10
        pos += 1
    return out[:pos]
