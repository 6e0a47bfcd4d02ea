"""What each G-code dialect accepts and expects (the writer consults only this table).

Sources: LinuxCNC's G-code reference (G5 cubic spline, G64 P blending, G4 dwell, G93 inverse time,
M2 end; LinuxCNC has no G9); Grbl v1.1's supported commands (no G5, no G9/G64, lines of at most 80
characters, N at most 9 999 999); Marlin's G-code reference (G5 Bézier with BEZIER_CURVE_SUPPORT,
``;`` comments, G1 not modal, no G93/G94/M2, M3/M5 with SPINDLE_FEATURE or LASER_FEATURE).
Corners between pieces are a zero dwell ``G4 P0`` in every dialect (a dwell drains the motion queue).
"""

from __future__ import annotations

from dataclasses import dataclass

from toolpath.errors import UsageError

__all__ = ["Dialect", "DIALECT_NAMES", "DIALECTS", "get_dialect"]


@dataclass(frozen=True)
class Dialect:
    name: str
    comment: str                  # "paren": ( text ) ; "semicolon": ; text
    splines: bool                 # G5 cubic Bézier in XY (I J from start, P Q from end)
    inverse_time: bool            # G93 / G94
    spindle: bool                 # M3 S… / M5
    blending: bool                # G64 P<tol> path blending tolerance (LinuxCNC)
    exact_stop: bool              # G4 P0 after a move into a corner between pieces (exact stop)
    modal_motion: bool            # a line of axis words alone repeats the last G1
    plane_word: bool              # G17 understood
    feed_mode_word: bool          # G94 understood
    program_end: str | None       # word that ends the program
    max_line: int | None          # longest line the controller buffers
    max_line_number: int | None
    g_words: frozenset            # every G word this dialect accepts that the writer may emit
    m_words: frozenset
    max_digits: int | None = None  # digits of a number the controller reads (Grbl: 8, then drops)

    def comment_line(self, text: str) -> str:
        # Controllers differ on non-ASCII bytes (Grbl rejects them): comments are plain ASCII.
        for a, b in (("§", "sec. "), ("α", "alpha"), ("…", "..."), ("∈", " in "), ("°", " deg"),
                     ("≤", "<="), ("—", "-"), ("–", "-")):
            text = text.replace(a, b)
        text = " ".join(text.encode("ascii", "replace").decode("ascii").split())
        if self.comment == "paren":
            # Nested parentheses end a comment early in RS274NGC; keep the text flat.
            return "(" + text.replace("(", "[").replace(")", "]") + ")"
        return "; " + text


_CORE_G = {"G0", "G1", "G2", "G3", "G4", "G17", "G20", "G21", "G90", "G93", "G94"}

DIALECTS = {
    "linuxcnc": Dialect("linuxcnc", "paren", True, True, True, True, True, True, True, True, "M2",
                        None, None, frozenset(_CORE_G | {"G5", "G64"}),
                        frozenset({"M2", "M3", "M5", "M30"})),
    "grbl": Dialect("grbl", "paren", False, True, True, False, True, True, True, True, "M2",
                    80, 9_999_999, frozenset(_CORE_G), frozenset({"M2", "M3", "M5", "M30"}), 8),
    "marlin": Dialect("marlin", "semicolon", True, False, True, False, True, False, False, False,
                      None, None, None, frozenset({"G0", "G1", "G2", "G3", "G4", "G5", "G20", "G21", "G90"}),
                      frozenset({"M3", "M5", "M400"})),
    "generic": Dialect("generic", "paren", False, True, True, False, True, True, True, True, "M2",
                       None, None, frozenset(_CORE_G), frozenset({"M2", "M3", "M5", "M30"})),
}

DIALECT_NAMES = tuple(DIALECTS)


def get_dialect(name: str) -> Dialect:
    try:
        return DIALECTS[name]
    except KeyError:
        raise UsageError(f"unknown --dialect {name!r}; choose one of {', '.join(DIALECT_NAMES)}") from None
