"""The one G-code tokenizer (toolpath.io.gcodewords) behind both readers: the rules they share hold
through ``read_gcode`` (smooth/check) and ``read_program`` (time) alike, and the block-at-once reading of
lines of axis words alone is exactly the line-by-line reading."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tests.conftest import run_cli
from toolpath.errors import InputError
from toolpath.io import gcodewords
from toolpath.io.gcodein import read_gcode
from toolpath.io.gcodewords import program_lines, read_words, strip_comments
from toolpath.motion.program import read_program

READERS = [pytest.param(read_gcode, id="smooth"), pytest.param(read_program, id="time")]
HEAD = "G21 G90 G17\nG0 X0 Y0\nG1 X10 Y0 F100\n"          # lines 1-3; the case is line 4


# --- shared refusals, same line, same words, from both readers ---------------------------------------
SHARED = [
    ("G1 X11 (open comment", "unbalanced parenthesis"),
    ("G1 X11 Y0 X12", "the word X appears twice on one line"),
    ("#1 = 2", "parameters and expressions"),
    ("G1 X[1+2]", "parameters and expressions"),
    ("O100 sub", "O-word subroutines"),
    ("N20 O100 call", "O-word subroutines"),
    ("M98 P100", "subroutine calls and returns (M98)"),
    ("M99", "subroutine calls and returns (M99)"),
    ("G20 G21 X1", "contradictory modal words on one line (G20/G21 or G90/G91)"),
    ("G90 G91 X1", "contradictory modal words on one line (G20/G21 or G90/G91)"),
    ("G1 X12 @3", "cannot read '@3'"),
    ("X12 Y1.2.3", "cannot read '.3'"),
    ("X 1 2", "cannot read '2'"),
    ("Y1 X-", "cannot read 'X-'"),
]


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize("body, says", SHARED, ids=[s[0] for s in SHARED])
def test_shared_refusals_name_the_line(reader, body, says):
    with pytest.raises(InputError) as err:
        reader(HEAD + body + "\nG1 X20\nM2\n", "bad.nc")
    assert err.value.line == 4 and says in err.value.message, str(err.value)
    assert str(err.value).startswith("bad.nc:4:")


@pytest.mark.parametrize("reader", READERS)
def test_an_unclosed_percent_is_refused_by_both(reader):
    with pytest.raises(InputError) as err:
        reader("%\n" + HEAD + "G1 Y10\n", "open.nc")
    assert "no closing '%' or M2/M30" in err.value.message and err.value.source == "open.nc"
    assert err.value.line is None
    # closed by M2, M30 or the second "%", it is read; after the closing "%" nothing is.
    for end in ("M2\n", "M30\n", "%\nG1 X99 Y99\n"):
        reader("%\n" + HEAD + "G1 Y10\n" + end, "open.nc")


def test_the_closing_percent_ends_both_at_the_same_move():
    prog = "%\n" + HEAD + "G1 Y10\n%\nG1 X50\n"
    assert read_gcode(prog).points[-1].tolist() == [10, 10]
    assert read_program(prog).end[-1].tolist() == [10, 10, 0]


@pytest.mark.parametrize("command, args", [("time", ["--machine", "grbl"]), ("check", [])])
def test_unclosed_percent_from_the_command_line_is_exit_3(tmp_path, command, args):
    path = tmp_path / "open.nc"
    path.write_text("%\n" + HEAD + "G1 Y10\nG1 X0\n")
    proc = run_cli(command, path, *args)
    assert proc.returncode == 3, proc.stderr
    assert f"{path}:" in proc.stderr and "no closing '%'" in proc.stderr and "Traceback" not in proc.stderr
    path.write_text("%\n" + HEAD + "G1 Y10\nG1 X0\n%\n")
    assert run_cli(command, path, *args).returncode == 0


# --- what both read alike -----------------------------------------------------------------------------
ALIKE = """%
(a header; with a semicolon inside)
n10 g21 g90
N20 G0 x0 y0 ; to the start
/N30 G1 X5 F100
N40 G1 X10 Y0 (a comment) Z0
\tx10\ty10
   X  0 Y 10.000
  Y+.5  Z-0.
X0.000 Y0
M2
%
"""


def test_comments_numbers_block_delete_and_case_read_alike():
    wp = read_gcode(ALIKE, "a.nc")
    m = read_program(ALIKE, "a.nc")
    np.testing.assert_array_equal(wp.points[1:], m.end[m.kind == 1])       # the first: where the cut starts
    np.testing.assert_array_equal(wp.points, [[0, 0, 0], [5, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0],
                                              [0, 0.5, 0], [0, 0, 0]])
    # the cut's start carries the line of its first move, as every waypoint its move's
    assert wp.lines.tolist() == [5] + m.line[m.kind == 1].tolist() == [5, 5, 6, 7, 8, 9, 10]


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"])
def test_line_numbers_follow_the_line_ends(reader, end):
    text = end.join(["G21", "G0 X0 Y0", "", "G1 X1 F100", "X2\fY1", "G1 X3 Y0 E1"]) + end
    with pytest.raises(InputError) as err:
        reader(text, "e.nc")
    assert err.value.line == 6 and "E" in err.value.message


def test_a_form_feed_inside_a_line_is_not_a_line_end():
    """``time`` split lines as str.splitlines does (at \\f, \\v, \\x1c, \\u2028 ...): its line numbers
    were not the file's, nor the other reader's."""
    text = "G21\nG1 X1 F100 (\f)\nX2\u2028Y1\nG1 X3 E1\n"
    for reader in (read_gcode, read_program):
        with pytest.raises(InputError) as err:
            reader(text, "f.nc")
        assert err.value.line == 4


# --- the block-at-once reading is the line-by-line reading --------------------------------------------
TOKENS = ["X", "Y", "Z", "x", "y", "z", " ", "\t", "  ", "-", "+", ".", "1", "25", "0", "007", "3.25",
          "-4.", "+.5", "123456789.123456789", "0.1000000000000000055511151231257827", "9" * 30, "G", "N5",
          "(c)", ";", "E", "\f", "\u0663"]


NUMBERS = ["1", "2.5", ".75", "3.", "12345.6789", "0", "01", "1" * 22, "123456789012345", "9007199254740993",
           "1234567890.12345", "0.000000000000001", ".000000000000009", "0.1", "0.3", "99999999999999.9",
           "449771.4073", "-0", "000000000000000000001.5"]


def random_lines(rng, count: int, numbers=NUMBERS) -> list[str]:
    lines = []
    for _ in range(count):
        if rng.random() < 0.6:             # mostly well-formed moves, N G X Y Z F in order, some left out
            letters = rng.choice(list("NGXYZFngxyzf"), rng.integers(1, 5), replace=False)
            if rng.random() < 0.85:
                letters = sorted(letters, key=lambda c: "NGXYZF".index(c.upper()))
            parts = [f"{a}{rng.choice(['', ' ', chr(9)])}{rng.choice(['', '-', '+'])}"
                     f"{rng.choice(numbers)}"
                     for a in letters]
            lines.append(rng.choice(["", " "]) + rng.choice(["", " ", "  "]).join(parts))
        else:
            lines.append("".join(rng.choice(TOKENS, rng.integers(0, 7))))
    return lines


def reference(line: str):
    """A line's N G X Y Z F words if it is moves alone by the line-by-line reader (those words in this
    order, G0 or G1, an axis word, ASCII, at most 200 characters), 'blank' for spaces alone, else None."""
    if not line.strip(" \t"):
        return "blank"
    if len(line) > 200 or re.search(r"[^NGXYZFngxyzf0-9+\-. \t]", line):
        return None
    try:
        words = read_words(strip_comments(line, "r", 1), "r", 1)
    except InputError:
        return None
    order = ["NGXYZF".index(a) for a, _ in words]
    if order != sorted(set(order)) or not set(order) & {2, 3, 4}:
        return None
    row = [np.nan] * 6
    for a, v in words:
        row["NGXYZF".index(a)] = v
    if row[1] == row[1] and row[1] not in (0, 1):        # G0.04 is G0 too, but read line by line
        return None
    return row


@pytest.mark.parametrize("long", [False, True], ids=["digits<=15", "more-digits"])
@pytest.mark.parametrize("seed", range(4))
def test_move_lines_found_at_once_as_line_by_line(seed, long):
    """Numbers of at most 15 digits are made from their digits, longer ones parsed by numpy: both
    against float()."""
    rng = np.random.default_rng(seed)
    numbers = NUMBERS if long else [v for v in NUMBERS if sum(c.isdigit() for c in v) <= 15]
    lines = random_lines(rng, 3000, numbers) + ["X" + "1" * 195, "X" + "1" * 199, "X1" + " " * 199, "G0.04 X1",
                                       "G1.0 X1", "G-0 Y1", "N1.5 X1", "G1 F1", "N5 F5"]
    block = "\n".join(lines) + "\n"
    plain, blank, words = gcodewords._move_lines(block, len(lines))
    expected = [reference(ln) for ln in lines]
    assert plain.sum() > 600 and (~plain & ~blank).sum() > 500          # both kinds well represented
    assert [isinstance(w, list) for w in expected[-6:]] == [False, True, True, True, False, False]
    for k, (ln, want) in enumerate(zip(lines, expected)):
        assert blank[k] == (want == "blank"), repr(ln)
        assert plain[k] == isinstance(want, list), repr(ln)
        if plain[k]:                                # as float(), bit for bit (N is not kept)
            np.testing.assert_array_equal(words[k, 1:], want[1:], err_msg=repr(ln))


def test_numbers_of_up_to_15_digits_are_read_as_float_reads_them(monkeypatch):
    made = []
    monkeypatch.setattr(gcodewords, "_decimal_values",
                        lambda *a, f=gcodewords._decimal_values: made.append(1) or f(*a))
    rng = np.random.default_rng(7)
    texts = []
    for _ in range(20000):
        digits = "".join(rng.choice(list("0123456789"), rng.integers(1, 16)))
        cut = int(rng.integers(0, len(digits) + 1))
        texts.append(rng.choice(["", "-", "+"]) + (digits[:cut] + "." + digits[cut:] if rng.random() < 0.8
                                                   else digits))
    texts += ["999999999999999", "0.99999999999999", "-.00000000000001", "4.35", "0.1", "-0.0", "9007199254740"]
    lines = [f"X{t}" for t in texts]
    plain, _, words = gcodewords._move_lines("\n".join(lines) + "\n", len(lines))
    assert plain.all() and made                   # made from the digits, not parsed by numpy
    want = np.array([float(t) for t in texts])
    np.testing.assert_array_equal(words[:, 2], want)
    assert (np.signbit(words[:, 2]) == np.signbit(want)).all()


def line_by_line(monkeypatch):
    """Make the tokenizer read every line one by one (no stretch at once)."""
    def none(block, n):
        return np.zeros(n, bool), np.zeros(n, bool), np.full((n, 6), np.nan)
    monkeypatch.setattr(gcodewords, "_move_lines", none)


ONE_CUT = ["G1 F300", "G91", "G90", "G1 Z-1 F50", "G4 P0.5", "", "  ", "(comment)", "G1", "G94", "G1 F120",
           "G01 X1 F200", "N7 G1 X2 Y3"]
CUTS = ONE_CUT + ["G0 Z5", "G0", "N9 G0 X5 Y5"]
MODES = CUTS + ["G20", "G21", "G00 Z1 F0", "X1 F-5", "G1 X3 F0"]


def random_program(rng, moves: int, changes: list[str]) -> str:
    out = ["G21 G90 G17", "G0 X0 Y0 Z5", "G1 F100"]
    for _ in range(moves):
        r = rng.random()
        if r < 0.03:
            out.append(rng.choice(changes))
        else:
            axes = rng.choice(list("XYZ"), rng.integers(1, 4), replace=False)
            out.append(" ".join(f"{a}{rng.uniform(-50, 50):.{rng.integers(0, 6)}f}" for a in sorted(axes)))
    return "\n".join(out + ["M2"]) + "\n"


def outcome(reader, text):
    try:
        return reader(text, "r.nc")
    except InputError as exc:
        return str(exc)


@pytest.mark.parametrize("seed", range(8))
def test_both_readers_read_a_program_at_once_as_line_by_line(seed, monkeypatch):
    rng = np.random.default_rng(100 + seed)
    text = random_program(rng, 4000, [ONE_CUT, CUTS, MODES][seed // 3])
    fast = [outcome(read_gcode, text), outcome(read_program, text)]
    if seed < 6:                          # read to the end: one cut, or several (smooth refuses those)
        assert not isinstance(fast[1], str), fast[1]
        assert not isinstance(fast[0], str) if seed < 3 else "separate cutting runs" in fast[0], fast[0]
    line_by_line(monkeypatch)
    slow = [outcome(read_gcode, text), outcome(read_program, text)]
    for a, b in zip(fast, slow):
        assert type(a) is type(b), (a, b)
        if isinstance(a, str):
            assert a == b
            continue
        fields = ("points", "lines") if hasattr(a, "points") else ("kind", "start", "end", "feed", "line",
                                                                  "blend", "plane", "inverse")
        for f in fields:
            x, y = getattr(a, f), getattr(b, f)
            assert x.dtype == y.dtype and x.shape == y.shape, f
            np.testing.assert_array_equal(x, y, err_msg=f)
            if x.dtype.kind == "f":
                assert (np.signbit(x) == np.signbit(y)).all(), f


def test_a_stretch_from_a_stream_of_blocks_keeps_the_line_numbers():
    """Blocks as TextStream hands them out (whole lines), and one cut inside a line: the same lines."""
    text = "G21 G90\nG1 X0 Y0 F100\n" + "".join(f"X{k} Y{k % 7}\n" for k in range(1, 5000)) + "G1 X1 E1\n"
    def lines(items):
        return [ln for i in items for ln in (i.lines.tolist() if hasattr(i, "lines") else [i.line])]
    whole = list(program_lines(text, "s.nc"))
    cut = [text[:30001], text[30001:60000], text[60000:]]
    assert lines(whole) == lines(program_lines(iter(cut), "s.nc")) == list(range(1, 5002 + 1))
    assert [type(i).__name__ for i in whole] == ["Words", "Run", "Words"]     # G1 X0 Y0 F100 too
