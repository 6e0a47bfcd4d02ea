"""The words of a G-code program, line by line: the one tokenizer of ``smooth``/``check`` (waypoints from
feed moves, :mod:`toolpath.io.gcodein`) and ``time`` (every move, :mod:`toolpath.motion.program`).

The rules both readers share, as LinuxCNC's interpreter (rs274) holds them: ``( … )`` and ``;``
comments (an unbalanced parenthesis refused), block delete ``/``, N numbers; a ``%`` line opens the
program and the next ``%`` ends it, and a program opened by ``%`` must end with the other ``%`` or with
M2/M30 ("file ended with no percent sign"); parameters and expressions, O words and M98/M99 (subroutines
and control flow), stray text, a word twice on one line (but G and M), numbers beyond a double, two
words of one modal group on one line (G20/G21, G90/G91) are refused with the line. What a word *does*
is the readers' business.

Speed: a machine-written program is mostly lines of moves alone (``X1.5 Y2 Z-1``, the motion modal, or
``N120 G1 X1.5 Y2 F600``). :func:`program_lines` finds those in a block of about 1 MB of lines at once,
from the classes of its bytes (numpy), and hands each stretch of them to the reader as one :class:`Run`
of numbers (parsed by numpy), so that a reader can move along a stretch at once; every other line is
read one by one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from toolpath.errors import InputError

__all__ = ["MAX_LINE", "Run", "Words", "program_lines", "read_words", "strip_comments"]

#: Longest line LinuxCNC's interpreter reads ("Command too long" beyond, checked with rs274).
MAX_LINE = 252
_WORD = re.compile(r"([A-Za-z])\s*([-+]?(?:\d+\.?\d*|\.\d+))")
_COMMENT = re.compile(r"\([^)]*\)")
_O_WORD = re.compile(r"(?:[Nn]\s*\d+\s*)?[Oo]")
_INF = float("inf")
# Lines of moves alone are found by the classes of their bytes: a letter N G X Y Z F (either case), a
# space or tab, a sign, a digit, a dot; END is the line's end.
_OTHER, _LETTER, _SPACE, _SIGN, _DIGIT, _DOT, _END = range(7)
_CLASS = np.zeros(256, np.int8)
_CLASS[list(b"NGXYZFngxyzf")] = _LETTER
_CLASS[list(b" \t")] = _SPACE
_CLASS[list(b"+-")] = _SIGN
_CLASS[list(b"0123456789")] = _DIGIT
_CLASS[ord(".")] = _DOT
_CLASS[ord("\n")] = _END
_LETTERS = "NGXYZF"                                 # the words of such a line, in this order
_AXIS = np.zeros(256, np.int8)
for _k, _c in enumerate(_LETTERS):
    _AXIS[[ord(_c), ord(_c.lower())]] = _k
_BLANK = np.arange(256, dtype=np.uint8)            # letters, tabs and line ends made spaces for parsing
_BLANK[list(b"NGXYZFngxyzf\t\n")] = ord(" ")
# Which byte may follow which in such a line: "  X1.5 y-2z+.25 ": a token is a letter, spaces, a sign, a
# number, spaces (the number's digits and dot together are counted below, per token).
_NEXT = np.zeros((7, 7), bool)
_NEXT[_END, [_LETTER, _SPACE, _END]] = True
_NEXT[_LETTER, [_SPACE, _SIGN, _DIGIT, _DOT]] = True
_NEXT[_SPACE, [_SPACE, _LETTER, _SIGN, _DIGIT, _DOT, _END]] = True
_NEXT[_SIGN, [_DIGIT, _DOT]] = True
_NEXT[_DIGIT, [_DIGIT, _DOT, _SPACE, _LETTER, _END]] = True
_NEXT[_DOT, [_DIGIT, _DOT, _SPACE, _LETTER, _END]] = True
_POW10 = 10.0 ** np.arange(23)                      # exact doubles
#: Longest line taken as moves alone (shorter than MAX_LINE; its numbers far from a double's range).
_PLAIN_LINE = 200
_BLOCK = 1 << 20
# Words of one modal group that may not share a line (rs274: "two G codes used from same modal group").
_GROUPS = (((20, 21), "G20/G21 or G90/G91"), ((90, 91), "G20/G21 or G90/G91"))


@dataclass(slots=True)
class Words:
    """One general line: its G numbers (rounded to 0.1, in order), M numbers, other words by letter."""

    line: int
    gs: list
    ms: list
    seen: dict


@dataclass
class Run:
    """Consecutive lines of moves alone: ``lines`` (n,) their numbers, ``xyz`` (n, 3) their X Y Z words,
    ``g`` (n,) their G0/G1 (0 or 1), ``f`` (n,) their F: NaN where a line has none (N is dropped)."""

    lines: np.ndarray
    xyz: np.ndarray
    g: np.ndarray
    f: np.ndarray

    @staticmethod
    def modal(values: np.ndarray, before) -> np.ndarray:
        """The value in force at each line: its own, else the last one before (``before``: the one in
        force at the start, None for none: NaN)."""
        last = np.where(values == values, np.arange(len(values)), -1)
        np.maximum.accumulate(last, out=last)
        return np.where(last >= 0, values[np.maximum(last, 0)], np.nan if before is None else before)

    def positions(self, pos, scale: float = 1.0) -> np.ndarray:
        """(n, 3) the absolute position after each line (G90), from ``pos`` before the first: each word
        times ``scale``, a missing word keeps the axis where it was (modal), as line by line."""
        xyz = self.xyz if scale == 1.0 else self.xyz * scale
        have = ~np.isnan(xyz)
        last = np.where(have, np.arange(len(xyz))[:, None], -1)
        np.maximum.accumulate(last, axis=0, out=last)
        return np.where(last >= 0, xyz[np.maximum(last, 0), np.arange(3)], np.asarray(pos, dtype=float))

    def words(self):
        """The same lines as :class:`Words`, for a reader that follows them one by one."""
        for ln, row, g, f in zip(self.lines.tolist(), self.xyz.tolist(), self.g.tolist(), self.f.tolist()):
            seen = {a: v for a, v in zip("XYZ", row) if v == v}
            if f == f:
                seen["F"] = f
            yield Words(ln, [g] if g == g else [], [], seen)


def strip_comments(raw: str, source: str, lineno: int) -> str:
    """The code of one line: ``( … )`` comments and a ``;`` comment to the end removed, a leading ``/``
    (block delete) dropped. A ``;`` inside parentheses is comment text (RS274NGC and Grbl both read it
    so); an unbalanced parenthesis is refused."""
    semi = raw.find(";")
    paren = raw.find("(")
    if 0 <= paren < semi:
        text = _COMMENT.sub(" ", raw).split(";", 1)[0]
    else:
        text = raw if semi < 0 else raw[:semi]
    if "(" in text:
        text = _COMMENT.sub(" ", text)
    if "(" in text or ")" in text:
        raise InputError("unbalanced parenthesis (comments are '( … )' on one line)", source, lineno)
    text = text.strip()
    if text.startswith("/"):
        text = text[1:].strip()
    return text


def read_words(text: str, source: str, lineno: int) -> list[tuple[str, float]]:
    """The (letter, value) words of one line's code; parameters, expressions and stray text refused."""
    if "#" in text or "[" in text or "=" in text:
        raise InputError("parameters and expressions (#, [ ]) are not read; expand them first", source, lineno)
    found = _WORD.findall(text)
    if not _WORD.sub("", text).strip():        # the common case: nothing but words
        words = [(letter.upper(), float(value)) for letter, value in found]
        if len(text) > 308 and any(abs(v) == _INF for _, v in words):   # 309 digits make a double inf
            _refuse_infinite(words, source, lineno)
        return words
    words, pos = [], 0
    for m in _WORD.finditer(text):
        gap = text[pos:m.start()].strip()
        if gap:
            raise InputError(f"cannot read {gap[:30]!r} (expected words like X1.5)", source, lineno)
        words.append((m.group(1).upper(), float(m.group(2))))
        pos = m.end()
    rest = text[pos:].strip()
    if rest:
        raise InputError(f"cannot read {rest[:30]!r} (expected words like X1.5)", source, lineno)
    if len(text) > 308 and any(abs(v) == _INF for _, v in words):
        _refuse_infinite(words, source, lineno)
    return words


def _refuse_infinite(words, source: str, lineno: int) -> None:
    """A number of 309 digits or more is infinite as a double: no machine position, feed or time."""
    letter = next(a for a, v in words if abs(v) == _INF)
    raise InputError(f"the {letter} word's number is beyond the range of a double (±1.8e308)", source, lineno)


def _line_words(text: str, source: str, lineno: int) -> Words:
    """A general line's words, with the refusals both readers share."""
    if ("O" in text or "o" in text) and _O_WORD.match(text):
        raise InputError("O-word subroutines and control flow are not read; expand the program first",
                         source, lineno)
    gs: list[float] = []
    ms: list[float] = []
    seen: dict[str, float] = {}
    for letter, value in read_words(text, source, lineno):
        if letter == "G":
            gs.append(round(value, 1))
        elif letter == "M":
            if value in (98, 99):
                raise InputError(f"subroutine calls and returns (M{value:g}) are not read; expand the "
                                 "program first", source, lineno)
            ms.append(value)
        elif letter == "O":
            raise InputError("O-word subroutines and control flow are not read; expand the program first",
                             source, lineno)
        elif letter in seen:
            raise InputError(f"the word {letter} appears twice on one line", source, lineno)
        else:
            seen[letter] = value
    if len(gs) > 1:
        for group, names in _GROUPS:
            if len({g for g in gs if g in group}) > 1:
                raise InputError(f"contradictory modal words on one line ({names})", source, lineno)
    return Words(lineno, gs, ms, seen)


def _blocks(text):
    """Blocks of whole lines ending in ``\\n`` (but perhaps the last), line ends made ``\\n``, from a
    whole program or from an iterator of blocks (``TextStream.blocks``)."""
    if isinstance(text, str):
        text = text.replace("\r\n", "\n").replace("\r", "\n")
        start = 0
        while start < len(text):
            cut = text.find("\n", start + _BLOCK)
            end = len(text) if cut < 0 else cut + 1
            yield text[start:end]
            start = end
        return
    carry = ""
    for block in text:
        block = carry + block
        cut = block.rfind("\n") + 1
        carry = block[cut:]
        if cut:
            yield block[:cut]
    if carry:
        yield carry


def _move_lines(block: str, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which of the ``n`` lines of ``block`` are moves alone (N, G0 or G1, X, Y, Z, F words in this
    order, each at most once, an axis word among them, as :func:`read_words` reads them), which are
    blank (spaces and tabs), and their (n, 6) N G X Y Z F words (NaN where absent): found on the block's
    bytes at once (numpy), the numbers exactly as ``float`` reads them."""
    b = np.frombuffer(block.encode("utf-8", "surrogatepass"), np.uint8)
    cls = np.take(_CLASS, b)
    end = cls == _END
    line_of = np.cumsum(end, dtype=np.int32) - end              # a line end belongs to its line
    bad = np.zeros(n + 1, bool)
    prev = np.empty_like(cls)
    prev[0:1], prev[1:] = _END, cls[:-1]
    wrong = ~np.take(_NEXT.ravel(), prev * np.int8(7) + cls)     # also every byte of another class
    bad[line_of[wrong]] = True
    if len(cls) and not _NEXT[cls[-1], _END]:                 # the last line, without its line end
        bad[line_of[-1]] = True
    ends = np.flatnonzero(end)
    length = np.diff(np.concatenate([[-1], ends, [len(b)]]))[:n + 1] - 1
    bad[: len(length)] |= length > _PLAIN_LINE
    if bad[:n].all():                                          # no line of moves alone, none blank
        return np.zeros(n, bool), np.zeros(n, bool), np.full((n, len(_LETTERS)), np.nan)
    letter = cls == _LETTER
    seen = np.cumsum(letter, dtype=np.int32)                   # letters up to each byte
    first = np.concatenate([[0], seen[ends]]).astype(np.int32)[line_of]    # letters before its line
    inside = seen > first                                      # after a letter of its line
    bad[line_of[~inside & (cls >= _SIGN) & (cls <= _DOT)]] = True   # a number before any letter
    # Each token (a letter and what follows it on its line): one sign at most, one dot at most, a digit,
    # its digits and dot in one piece.
    token = seen - 1
    k = int(seen[-1]) if len(seen) else 0
    number = (cls == _DIGIT) | (cls == _DOT)
    starts = number.copy()
    starts[1:] &= ~number[:-1]
    digit = (cls == _DIGIT) & inside
    dot = (cls == _DOT) & inside
    sign = (cls == _SIGN) & inside
    count = lambda mask: np.bincount(token[mask], minlength=k)  # noqa: E731
    digits = count(digit)
    ok = (count(sign) <= 1) & (count(dot) <= 1) & (digits >= 1) & (count(starts & inside) == 1)
    spots = np.flatnonzero(letter)
    lines_of_letters = line_of[spots]
    axis = np.take(_AXIS, b[spots])
    bad[lines_of_letters[~ok]] = True
    same = lines_of_letters[1:] == lines_of_letters[:-1]
    bad[lines_of_letters[1:][same & (axis[1:] <= axis[:-1])]] = True        # in order, once each
    bad = bad[:n]
    words = np.full((n, len(_LETTERS)), np.nan)
    good = ~bad[lines_of_letters] if n else np.zeros(0, bool)
    if good.any():
        if (digits[good] <= 15).all():
            values = _decimal_values(b, token, digit, dot, sign, digits, k)[good]
        else:                                                  # numbers of more digits: numpy's strtod
            values = np.fromstring(np.take(_BLANK, b[~bad[np.minimum(line_of, n - 1)]]).tobytes(), sep=" ")
            if len(values) != int(good.sum()):                 # cannot happen: all read line by line
                return np.zeros(n, bool), np.zeros(n, bool), words
        words[lines_of_letters[good], axis[good]] = values
    g = words[:, 1]
    other_g = (g == g) & (g != 0) & (g != 1)                   # G2, G4, ...: read line by line
    moves = ~np.isnan(words[:, 2:5]).all(axis=1)
    return ~bad & ~other_g & moves, ~bad & np.isnan(words).all(axis=1), words


def _decimal_values(b, token, digit, dot, sign, digits, k: int) -> np.ndarray:
    """The value of each token's number of at most 15 digits, correctly rounded: its digits make an
    integer below 10^15 exactly (a double holds integers to 2^53), divided by a power of ten up to 10^15
    (exact too), one rounding (Clinger's fast path), as ``float`` reads the text."""
    tok = token[digit]
    before = np.cumsum(digits) - digits                        # digits of the tokens before
    rank = np.arange(len(tok)) - before[tok]                   # 0 for a number's first digit
    power = digits[tok] - 1 - rank
    mantissa = np.bincount(tok, weights=(b[digit] - 48) * _POW10[np.minimum(power, 22)], minlength=k)
    whole = np.full(k, -1)                                     # digits before the dot (-1: no dot)
    whole[token[dot]] = np.cumsum(digit)[dot] - before[token[dot]]
    fraction = np.where(whole >= 0, digits - whole, 0)
    value = mantissa / _POW10[np.clip(fraction, 0, 22)]
    negative = np.zeros(k, bool)
    negative[token[sign & (b == ord("-"))]] = True
    return np.where(negative, -value, value)


def program_lines(text, source: str, max_line: int | None = None):
    """The lines of a program in order: :class:`Words` for each line of code, :class:`Run` for each
    stretch of lines of moves alone (blank lines and comments skipped; see the module docstring).

    ``text`` is the whole program or an iterator of blocks of whole lines; ``max_line`` refuses longer
    lines (LinuxCNC's :data:`MAX_LINE`). Ends at the closing ``%``; a program opened by ``%`` that
    ends without it is refused here, unless the reader stopped first (at its M2/M30)."""
    base = 0                         # lines before this block
    percent = False
    for block in _blocks(text):
        lines = block.split("\n")
        if block.endswith("\n"):
            lines.pop()              # the empty "line" after the last newline
        n = len(lines)
        plain, blank, values = _move_lines(block, n)
        general = np.flatnonzero(~(plain | blank)).tolist()
        start = 0
        for i in general + [n]:
            if i > start:
                rows = start + np.flatnonzero(plain[start:i])
                if len(rows):
                    yield Run(base + rows + 1, values[rows, 2:5], values[rows, 1], values[rows, 5])
            start = i + 1
            if i == n:
                break
            raw, lineno = lines[i], base + i + 1
            if max_line is not None and len(raw) > max_line:
                raise InputError(f"line longer than {max_line} characters (LinuxCNC: command too long)",
                                 source, lineno)
            code = strip_comments(raw, source, lineno)
            if not code:
                continue
            if code == "%":
                if percent:
                    return           # the closing "%": what follows is not run
                percent = True
                continue
            yield _line_words(code, source, lineno)
        base += n
    if percent:
        raise InputError("the program opens with '%' but has no closing '%' or M2/M30 (LinuxCNC: file ended "
                         "with no percent sign)", source)
