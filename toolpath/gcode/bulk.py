"""Bulk text: G-code lines for many moves at once, built as one byte matrix.

Each word becomes a fixed-width block of ASCII bytes per move (letter, sign, digits, point, a space);
padding and absent words are byte 0, and removing every 0 byte in one mask operation leaves the text.
Digits come from integer counts of ``10^-decimals`` (see :mod:`toolpath.gcode.numfmt`), so there is never
an exponent, a NaN or a ``-0``: a count of 0 has no sign.
"""

from __future__ import annotations

import numpy as np

__all__ = ["join_blocks", "number_block", "text_block", "varying_block", "word_block"]

_POINT, _MINUS, _SPACE = ord("."), ord("-"), ord(" ")


# The four ASCII digits of every number 0 … 9999: one table look-up replaces four divisions. (Built by
# columns: from 10⁴ formatted strings it cost 10–40 ms of every command's start.)
_I4 = np.arange(10000)
_LUT4 = (np.column_stack([_I4 // 1000, _I4 // 100 % 10, _I4 // 10 % 10, _I4 % 10])
         + ord("0")).astype(np.uint8)
del _I4


def number_block(counts: np.ndarray, decimals: int, letter: str = "", show=None) -> np.ndarray:
    """(n, W) uint8: [letter] ``counts`` with ``decimals`` fixed decimals [space], 0-padded.

    With ``letter`` the block is a word followed by a space; rows where ``show`` is False are all 0.
    """
    q = np.asarray(counts, dtype=np.int64)
    a = np.abs(q)
    top = int(a.max()) if a.size else 0
    digits = max(len(str(top)), decimals + 1)
    whole = digits - decimals
    groups = -(-digits // 4)
    if top < 2 ** 31:
        a = a.astype(np.int32)           # 32-bit division is about twice as fast
    chars = np.empty((len(q), 4 * groups), np.uint8)
    for g in range(groups):              # a fixed handful of column operations, not a loop over moves
        chars[:, 4 * (groups - 1 - g):4 * (groups - g)] = _LUT4[a % 10000]
        a = a // 10000
    chars = chars[:, 4 * groups - digits:]
    if whole > 1:                        # leading zeros of the whole part vanish (keep the last)
        lead = chars[:, : whole - 1] == 48
        np.logical_and.accumulate(lead, axis=1, out=lead)
        chars[:, : whole - 1][lead] = 0
    pre = 1 if letter else 0
    width = pre + 1 + digits + (1 if decimals else 0) + pre
    block = np.empty((len(q), width), np.uint8)
    if letter:
        block[:, 0] = ord(letter)
        block[:, -1] = _SPACE
    block[:, pre] = np.where(q < 0, _MINUS, 0)
    block[:, pre + 1:pre + 1 + whole] = chars[:, :whole]
    if decimals:
        block[:, pre + 1 + whole] = _POINT
        block[:, pre + 2 + whole:pre + 2 + whole + decimals] = chars[:, whole:]
    if show is not None:
        block[~np.asarray(show, bool)] = 0
    return block


def word_block(letter: str, counts: np.ndarray, decimals: int, show: np.ndarray) -> np.ndarray:
    """``letter`` + number + space where ``show``, all 0 bytes elsewhere."""
    return number_block(counts, decimals, letter, show)


def text_block(choices: list[str], index: np.ndarray) -> np.ndarray:
    """(n, W) uint8: ``choices[index[i]]`` for each row, 0-padded."""
    width = max(1, max(len(c) for c in choices))
    table = np.zeros((len(choices), width), np.uint8)
    for k, c in enumerate(choices):
        table[k, : len(c)] = np.frombuffer(c.encode("ascii"), np.uint8)
    return table[np.asarray(index, np.intp)]


def join_blocks(blocks: list[np.ndarray]) -> str:
    """Rows of the concatenated blocks, 0 bytes removed, one line each ('\\n' ends every row)."""
    M = np.concatenate(blocks + [np.full((len(blocks[0]), 1), ord("\n"), np.uint8)], axis=1)
    # bytes.translate deletes the padding in one C pass (much faster than a boolean mask on the matrix).
    return M.tobytes().translate(None, b"\0").replace(b" \n", b"\n").decode("ascii")


def varying_block(letter: str, values: np.ndarray, decimals: np.ndarray, show: np.ndarray) -> np.ndarray:
    """Like :func:`word_block`, each row with its own number of ``decimals`` (one block per distinct
    count, a handful at most, placed by rows into one 0-padded matrix)."""
    values = np.asarray(values, dtype=float)
    decimals = np.asarray(decimals, dtype=np.int64)
    show = np.asarray(show, bool)
    parts = []
    for d in np.unique(decimals[show]) if show.any() else []:
        rows = np.flatnonzero(show & (decimals == d))
        parts.append((rows, number_block(np.rint(values[rows] * 10.0 ** int(d)).astype(np.int64),
                                         int(d), letter)))
    width = max([b.shape[1] for _, b in parts], default=1)
    out = np.zeros((len(values), width), np.uint8)
    for rows, b in parts:
        out[rows, : b.shape[1]] = b
    return out
