#!/usr/bin/env python3
"""Mutation testing of toolpath's soundness-critical code (issue 21): a small AST mutator, stdlib only.

Each mutant changes one thing in one of the functions listed in :data:`TARGETS` — a comparison (``<`` ↔
``<=``, ``==`` ↔ ``!=``, …), an arithmetic or bitwise operator, a term or factor dropped, a number
(``c → c + 1``, ``c → 2c``), ``and`` ↔ ``or``, ``np.maximum`` ↔ ``np.minimum``, ``any`` ↔ ``all``,
``"left"`` ↔ ``"right"``, a branch forced or removed, a statement deleted. It is written into a *copy* of
the package in a temporary directory (the working tree is never touched), and that file's fast tests
are run against the copy (``PYTHONPATH=<copy>``, ``pytest -x -q``, a timeout per mutant). A mutant is
*killed* when the tests fail (or time out), *survives* when they pass.

Survivors are printed with their id; a survivor that cannot change any result (an equivalent mutant)
belongs in ``tools/mutation_equivalent.txt`` as ``ID  reason``, and then counts as neither.

Usage (from the repository root; needs only the project's test extra)::

    python tools/mutation.py --list                       # the mutants, no tests run
    python tools/mutation.py --file bounds.py             # one file's functions
    python tools/mutation.py --file rules.py --function corner_violations
    python tools/mutation.py                              # everything (about an hour on one core)

The compiled extensions built in the tree (``toolpath/*.so``) are copied with the package; the arc-length
targets run with ``TOOLPATH_NO_KERNEL=1``, so that the numpy form of the inverse (the one mutated) is
the one the tests exercise. The C kernels themselves are not mutated.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EQUIVALENT = Path(__file__).resolve().parent / "mutation_equivalent.txt"

# The certifier's fast tests, shared by its modules (rules, pairs, passes, certify).
_CERTIFY_TESTS = ["tests/test_mutation_guards.py",
                  "tests/test_oracles.py::test_segments_two_apart_that_cross_are_not_certified",
                  "tests/test_oracles.py::test_corner_rule_at_59_9_and_exactly_pi_over_3_and_60_1_degrees",
                  "tests/test_oracles.py::test_exact_sixty_degree_corner_with_integer_coordinates_is_a_violation",
                  "tests/test_certify.py::test_hairpin_reported_exactly_at_its_corner",
                  "tests/test_certify.py::test_spiral_overlaps_without_corner_violation_and_refines",
                  "tests/test_certify.py::test_figure_eight_reported_and_refused",
                  "tests/test_certify.py::test_closed_path_split_at_single_corner",
                  "tests/test_certify.py::test_split_corner_hull_test_is_exact_on_known_cases",
                  "tests/test_certify.py::test_refined_random_paths_keep_waypoints_and_do_not_cross",
                  "tests/test_certify.py::test_single_precision_boxes_still_contain",
                  "tests/test_oracles.py::test_certified_paths_really_do_not_cross",
                  "tests/test_certify.py::test_hull_separation_agrees_with_a_linear_program"]

# Per file: the functions mutated (``name`` or ``Class.name``) and the fast tests that must kill them,
# most discriminating first (pytest stops at the first failure).
TARGETS = {
    "rules.py": dict(
        functions=["vertex_angles", "corner_violations", "local_violations", "hulls_meet_only_at_joint",
                   "_interior_normal", "_spanning", "_check_normal", "_power_scaled"],
        tests=["tests/test_mutation_kill_certify2.py::test_a_right_angle_between_tiny_axis_aligned_edges_in_an_ordinary_frame",
               "tests/test_mutation_kill_rules.py"] + _CERTIFY_TESTS, env={}),
    "pairs.py": dict(
        functions=["region_boxes", "sweep_pairs", "boxes_meet", "regions_overlap", "_overlap", "_outward32"],
        tests=["tests/test_mutation_kill_pairs.py"] + _CERTIFY_TESTS, env={}),
    "passes.py": dict(
        functions=["Layout.__init__", "Layout.inner", "Layout.non_adjacent", "Geometry.ends"],
        tests=["tests/test_mutation_kill_passes.py"] + _CERTIFY_TESTS + ["tests/test_memory_scale.py"], env={}),
    "certify.py": dict(
        functions=["Certificate.certified", "_changed_after", "_opened", "_near_crossing", "certify", "_certify"],
        tests=["tests/test_mutation_kill_certify2.py", "tests/test_mutation_kill_certify.py",
               "tests/test_certify.py::test_hairpin_reported_exactly_at_its_corner",
               "tests/test_certify.py::test_spiral_overlaps_without_corner_violation_and_refines",
               "tests/test_certify.py::test_figure_eight_reported_and_refused",
               "tests/test_certify.py::test_closed_path_split_at_single_corner",
               "tests/test_certify.py::test_refined_random_paths_keep_waypoints_and_do_not_cross",
               "tests/test_certify.py::test_every_certified_random_path_is_free_of_crossings",
               "tests/test_certify.py::test_alpha_below_half_never_certified_and_other_alpha_checked",
               "tests/test_mutation_guards.py",
               "tests/test_oracles.py::test_segments_two_apart_that_cross_are_not_certified"], env={}),
    "bounds.py": dict(
        functions=["frame", "segment_extents", "hull_bounds", "deviation_bounds", "bounding_regions",
                   "loose_line_constant", "cap_constant", "segment_distances", "_point_segment", "_as3",
                   "_hypot", "region_extents"],
        tests=["tests/test_mutation_kill_bounds2.py",
               "tests/test_mutation_guards.py", "tests/test_oracles.py::test_segment_distance_known_values",
               "tests/test_oracles.py::test_segment_distances_equal_an_exact_case_analysis",
               "tests/test_oracles.py::test_every_region_contains_the_dense_curve_of_its_segment",
               "tests/test_oracles.py::test_segment_distances_against_dense_sampling_and_in_both_orders",
               "tests/test_bounds.py::test_constants_of_section_4",
               "tests/test_bounds.py::test_eq8_bounds_the_end_cap",
               "tests/test_bounds.py::test_deviation_bound_is_sound_and_close",
               "tests/test_split_certify.py::test_deviation_bounds_of_a_path_window_by_window",
               "tests/test_mutation_kill_bounds.py", "tests/test_hostile_geometry2.py",
               "tests/test_hostile_certify.py::test_tiny_segments_inside_an_ordinary_frame"],
        env={}),
    "distance.py": dict(
        functions=["point_segment_sq", "segment_segment_sq", "segment_triangle_sq"],
        tests=["tests/test_mutation_kill_clearance.py", "tests/test_mutation_guards_clearance.py"],
        env={}),
    "obstacles.py": dict(
        functions=["Obstacles.candidates", "Obstacles.segment_distance"],
        tests=["tests/test_mutation_kill_obstacles2.py",
               "tests/test_hostile_certify.py::test_clearance_and_inside_are_sound_at_every_scale",
               "tests/test_mutation_kill_clearance.py", "tests/test_mutation_guards_clearance.py"],
        env={}),
    "clearance.py": dict(
        functions=["_bisect", "_control_distance", "check_clearance", "certify_with_clearance"],
        tests=["tests/test_mutation_kill_clearance.py", "tests/test_mutation_kill_clearance_report.py",
               "tests/test_mutation_guards_clearance.py"],
        env={}),
    "arcwindow.py": dict(
        functions=["_Window._inverse_tables", "_Window.locate", "_Window._locate_block", "_Window._newton"],
        tests=[f"tests/test_mutation_kill_arclength.py::{t}" for t in (
            "test_newton_converges_from_any_start_in_the_panel",
            "test_inverse_where_the_speed_nearly_vanishes",
            "test_inverse_at_any_scale_to_1e_12_of_the_length",
            "test_inverse_guess_is_close_and_newton_finishes_in_one_full_step_for_most",
            "test_locate_returns_the_segment_whose_arc_length_interval_holds_s",
            "test_inverse_of_more_samples_than_one_block",
            "test_step_bounds_and_every_pieces_last_step_against_quadrature",
            "test_arc_lengths_outside_the_curve_are_clipped_to_its_ends")],
        env={"TOOLPATH_NO_KERNEL": "1"}),
    "arclength.py": dict(
        functions=["ArcLength.locate", "ArcLength.multiples"],
        tests=["tests/test_mutation_kill_arclength.py"] + [f"tests/test_mutation_guards_arclength.py::{t}" for t in (
            "test_count_over_split_paths_against_quadrature", "test_step_over_split_paths_against_quadrature",
            "test_locate_and_points_at_arc_length_against_quadrature")],
        env={"TOOLPATH_NO_KERNEL": "1"}),
    "sampling.py": dict(
        functions=["sample_count", "sample_path"],
        tests=["tests/test_mutation_kill_arclength.py"] + [f"tests/test_mutation_guards_arclength.py::{t}" for t in (
            "test_count_over_split_paths_against_quadrature", "test_step_over_split_paths_against_quadrature",
            "test_locate_and_points_at_arc_length_against_quadrature")],
        env={"TOOLPATH_NO_KERNEL": "1"}),
    "chords.py": dict(
        functions=["tolerance_polyline", "_chord_bounds", "_chord_deviation_bounds", "_chord_bounds_block"],
        tests=["tests/test_mutation_kill_placement.py"],
        env={"TOOLPATH_NO_KERNEL": "1"}),
    "placement.py": dict(
        functions=["part_bounds", "_bounds", "_dot", "windowed_polyline"],
        tests=["tests/test_mutation_kill_placement.py"],
        env={}),
}

SWAP_COMPARE = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
                ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is, ast.In: ast.NotIn, ast.NotIn: ast.In}
SWAP_BINOP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult, ast.Pow: ast.Mult,
              ast.FloorDiv: ast.Mult, ast.BitAnd: ast.BitOr, ast.BitOr: ast.BitAnd}
SWAP_NAME = {"maximum": "minimum", "minimum": "maximum", "max": "min", "min": "max", "any": "all",
             "all": "any", "floor": "ceil", "ceil": "floor"}
SWAP_STRING = {"left": "right", "right": "left"}


@dataclass
class Mutant:
    file: str
    function: str
    index: int              # position among the function's mutation sites (this run's numbering)
    ident: str              # stable id: file:function:hash of (what, original text, occurrence)
    line: int
    what: str               # "original -> mutated"


def _text(node) -> str:
    s = ast.unparse(node).replace("\n", " ")
    return s if len(s) <= 70 else s[:67] + "..."


class _Sites:
    """Mutation sites of one function, in a fixed order; each is (node, description, apply())."""

    def __init__(self, func: ast.AST):
        self.sites = []
        self._parents = {}
        for parent in ast.walk(func):
            for child in ast.iter_child_nodes(parent):
                self._parents[child] = parent
        for stmt in func.body:
            self._visit(stmt)

    def _add(self, node, what, apply):
        self.sites.append((node, what, apply))

    def _replace(self, old, new):
        """Put ``new`` where ``old`` is in its parent (any field, list or single)."""
        parent = self._parents[old]
        for name, value in ast.iter_fields(parent):
            if value is old:
                setattr(parent, name, new)
                return
            if isinstance(value, list):
                for k, v in enumerate(value):
                    if v is old:
                        value[k] = new
                        return
        raise RuntimeError("node not found in its parent")

    def _visit(self, node):
        if isinstance(node, (ast.Expr)) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return                                              # a docstring
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign, ast.Expr)):
            self._add(node, f"delete `{_text(node)}`", lambda n=node: self._replace(n, ast.Pass()))
        if isinstance(node, ast.If):
            t = node.test
            self._add(t, f"`if {_text(t)}` -> `if True`", lambda n=t: self._replace(n, ast.Constant(True)))
            self._add(t, f"`if {_text(t)}` -> `if False`", lambda n=t: self._replace(n, ast.Constant(False)))
        if isinstance(node, ast.Compare):
            for k, op in enumerate(node.ops):
                if type(op) in SWAP_COMPARE:
                    new = SWAP_COMPARE[type(op)]

                    def apply(n=node, k=k, new=new):
                        n.ops[k] = new()
                    self._add(node, f"`{_text(node)}`: {type(op).__name__} -> {new.__name__}", apply)
        elif isinstance(node, ast.BinOp):
            op = type(node.op)
            if op in SWAP_BINOP:
                new = SWAP_BINOP[op]

                def apply(n=node, new=new):
                    n.op = new()
                self._add(node, f"`{_text(node)}`: {op.__name__} -> {new.__name__}", apply)
            if op in (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.BitAnd, ast.BitOr):
                self._add(node, f"`{_text(node)}` -> `{_text(node.left)}`",
                          lambda n=node: self._replace(n, n.left))
            if op in (ast.Add, ast.Mult, ast.BitAnd, ast.BitOr):
                self._add(node, f"`{_text(node)}` -> `{_text(node.right)}`",
                          lambda n=node: self._replace(n, n.right))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not, ast.Invert)):
            self._add(node, f"`{_text(node)}` -> `{_text(node.operand)}`",
                      lambda n=node: self._replace(n, n.operand))
        elif isinstance(node, ast.BoolOp):
            new = ast.Or if isinstance(node.op, ast.And) else ast.And

            def apply(n=node, new=new):
                n.op = new()
            self._add(node, f"`{_text(node)}`: {type(node.op).__name__} -> {new.__name__}", apply)
        elif isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                self._add(node, f"`{v}` -> `{not v}`", lambda n=node: setattr(n, "value", not n.value))
            elif isinstance(v, (int, float)) and not self._in_slice_step(node):
                # An integer (an index, a count) moves by one; a float (a tolerance, a factor) doubles.
                new = v + 1 if isinstance(v, int) or v == 0 else v * 2
                self._add(node, f"`{v!r}` -> `{new!r}`", lambda n=node, new=new: setattr(n, "value", new))
            elif isinstance(v, str) and v in SWAP_STRING:
                self._add(node, f"`{v!r}` -> `{SWAP_STRING[v]!r}`",
                          lambda n=node: setattr(n, "value", SWAP_STRING[n.value]))
        elif isinstance(node, ast.Attribute) and node.attr in SWAP_NAME and \
                isinstance(self._parents.get(node), ast.Call):
            self._add(node, f"`{_text(node)}` -> `.{SWAP_NAME[node.attr]}`",
                      lambda n=node: setattr(n, "attr", SWAP_NAME[n.attr]))
        elif isinstance(node, ast.Name) and node.id in ("max", "min", "any", "all") and \
                isinstance(self._parents.get(node), ast.Call) and self._parents[node].func is node:
            self._add(node, f"`{node.id}` -> `{SWAP_NAME[node.id]}`",
                      lambda n=node: setattr(n, "id", SWAP_NAME[n.id]))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                node.func.attr in ("maximum", "minimum") and len(node.args) == 2 and not node.keywords:
            for k in (0, 1):
                self._add(node, f"`{_text(node)}` -> `{_text(node.args[k])}`",
                          lambda n=node, k=k: self._replace(n, n.args[k]))
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.expr_context, ast.operator, ast.cmpop, ast.boolop, ast.unaryop)):
                continue
            self._visit(child)

    def _in_slice_step(self, node):
        parent = self._parents.get(node)
        return isinstance(parent, ast.Slice) and parent.step is node


def _find(tree: ast.Module, qualname: str):
    parts = qualname.split(".")
    body = tree.body
    node = None
    for p in parts:
        node = next((n for n in body if isinstance(n, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
                     and n.name == p), None)
        if node is None:
            raise SystemExit(f"tools/mutation.py: no function {qualname} in the file (update TARGETS)")
        body = node.body
    return node


_SOURCES: dict = {}


def _source(file: str) -> str:
    """The file as it was when first read: a run mutates one snapshot, whatever happens to the tree."""
    if file not in _SOURCES:
        _SOURCES[file] = (ROOT / "toolpath" / file).read_text()
    return _SOURCES[file]


def mutants_of(file: str, functions) -> list[Mutant]:
    src = _source(file)
    tree = ast.parse(src)
    out = []
    for q in functions:
        func = _find(tree, q)
        seen = {}
        for k, (node, what, _) in enumerate(_Sites(func).sites):
            key = (what, seen.get(what, 0))
            seen[what] = key[1] + 1
            h = hashlib.sha1(f"{q}|{what}|{key[1]}".encode()).hexdigest()[:8]
            out.append(Mutant(file, q, k, f"{file}:{q}:{h}", getattr(node, "lineno", func.lineno), what))
    return out


def mutated_source(m: Mutant) -> str:
    """The file's source with mutant ``m`` applied: only the function's lines are replaced (by the
    unparsed, mutated function, indented as it was); the rest of the file stays byte for byte."""
    src = _source(m.file)
    tree = ast.parse(src)
    func = _find(tree, m.function)
    sites = _Sites(func).sites
    _, what, apply = sites[m.index]
    assert what == m.what
    apply()
    ast.fix_missing_locations(func)
    lines = src.splitlines(keepends=True)
    pad = " " * func.col_offset
    body = "".join(pad + line + "\n" for line in ast.unparse(func).splitlines())
    return "".join(lines[:func.lineno - 1]) + body + "".join(lines[func.end_lineno:])


def _copy_tree(dest: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis", "build")
    shutil.copytree(ROOT / "toolpath", dest / "toolpath", ignore=ignore)
    shutil.copytree(ROOT / "tests", dest / "tests", ignore=ignore)
    shutil.copytree(ROOT / "samples", dest / "samples", ignore=ignore)
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / f, dest / f)


_PYTEST_ARGS = ["-x", "-q", "-p", "no:cacheprovider", "-m", "not slow", "-W", "ignore"]


def _pytest(copy: Path, tests, env_extra, timeout):
    """One pytest run in a fresh process (the unmutated baseline)."""
    env = dict(os.environ, PYTHONPATH=str(copy), PYTHONDONTWRITEBYTECODE="1", **env_extra)
    env.pop("TOOLPATH_DEBUG", None)
    cmd = [sys.executable, "-m", "pytest", *_PYTEST_ARGS, *tests]
    try:
        r = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", ""
    return ("passed" if r.returncode == 0 else "failed"), r.stdout[-3000:] + r.stderr[-2000:]


class _Worker:
    """A python process in the copy that runs pytest in-process for one mutant after another: numpy,
    scipy and pytest are imported once, toolpath and the tests afresh for every mutant (their modules
    are dropped from ``sys.modules``). On a timeout the process is killed and a new one started."""

    CODE = (
        "import sys, io, contextlib, pytest\n"
        "for line in sys.stdin:\n"
        "    tests = line.split()\n"
        "    for name in [m for m in sys.modules if m == 'toolpath' or m.startswith(('toolpath.', 'tests'))]:\n"
        "        if not str(getattr(sys.modules[name], '__file__', '') or '').endswith('.so'):\n"
        "            del sys.modules[name]\n"
        "    buf = io.StringIO()\n"
        "    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):\n"
        "        try:\n"
        "            code = int(pytest.main(%r + tests))\n"
        "        except BaseException:\n"
        "            code = 99\n"
        "    sys.__stdout__.write(f'{code}\\n'); sys.__stdout__.flush()\n" % _PYTEST_ARGS)

    def __init__(self, copy: Path, env_extra: dict):
        self.copy, self.env_extra, self.proc, self.runs = copy, env_extra, None, 0

    def _start(self):
        env = dict(os.environ, PYTHONPATH=str(self.copy), PYTHONDONTWRITEBYTECODE="1", **self.env_extra)
        env.pop("TOOLPATH_DEBUG", None)
        self.proc = subprocess.Popen([sys.executable, "-c", self.CODE], cwd=self.copy, env=env, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        self.runs = 0

    def stop(self):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None

    def run(self, tests, timeout) -> str:
        if self.proc is None or self.runs >= 40:          # a fresh process now and then: no build-up
            self.stop()
            self._start()
        self.runs += 1
        self.proc.stdin.write(" ".join(tests) + "\n")
        self.proc.stdin.flush()
        out = {}
        reader = threading.Thread(target=lambda: out.setdefault("line", self.proc.stdout.readline()))
        reader.start()
        reader.join(timeout)
        if reader.is_alive():
            self.stop()
            reader.join()
            return "timeout"
        if not out.get("line"):                           # the process died: the mutant crashed it
            self.stop()
            return "failed"
        return "passed" if out["line"].strip() == "0" else "failed"


def _read_equivalent() -> dict:
    out = {}
    if EQUIVALENT.exists():
        for line in EQUIVALENT.read_text().splitlines():
            line = line.strip()
            if line and not line.startswith("#"):
                ident, _, reason = line.partition(" ")
                out[ident] = reason.strip()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--file", action="append", choices=sorted(TARGETS), help="only this file (repeatable)")
    ap.add_argument("--function", action="append", help="only this function (name or Class.name; repeatable)")
    ap.add_argument("--id", action="append", help="only the mutant with this id (repeatable)")
    ap.add_argument("--list", action="store_true", help="list the mutants, run nothing")
    ap.add_argument("--jobs", type=int, default=1, help="mutants run at once (default 1)")
    ap.add_argument("--timeout", type=float, default=None,
                    help="seconds per mutant (default: 4x the unmutated run + 10)")
    ap.add_argument("--verbose", action="store_true", help="print every mutant's outcome")
    ap.add_argument("--tests", action="append",
                    help="run these tests instead of the file's TARGETS tests (repeatable; pytest node ids)")
    args = ap.parse_args(argv)
    if args.tests:
        for f in args.file or list(TARGETS):
            TARGETS[f] = dict(TARGETS[f], tests=list(args.tests))
    files = args.file or list(TARGETS)
    equivalent = _read_equivalent()
    todo = []
    for f in files:
        funcs = [q for q in TARGETS[f]["functions"] if not args.function or q in args.function
                 or q.split(".")[-1] in args.function]
        todo += mutants_of(f, funcs)
    if args.id:
        todo = [m for m in todo if m.ident in args.id]
        files = sorted({m.file for m in todo}, key=list(TARGETS).index)
    if args.list:
        for m in todo:
            mark = "  (equivalent)" if m.ident in equivalent else ""
            print(f"{m.ident}  {m.file}:{m.line}  {m.what}{mark}")
        print(f"{len(todo)} mutants")
        return 0
    t_start = time.monotonic()
    work = Path(tempfile.mkdtemp(prefix="toolpath-mutation-"))
    results = {}
    try:
        copies = []
        for j in range(max(1, args.jobs)):
            _copy_tree(work / f"copy{j}")
            copies.append(work / f"copy{j}")
        probe = subprocess.run([sys.executable, "-c", "import toolpath; print(toolpath.__file__)"],
                               env=dict(os.environ, PYTHONPATH=str(copies[0])), capture_output=True, text=True,
                               cwd=copies[0])
        if not probe.stdout.strip().startswith(str(copies[0])):
            print(f"the copy is not what python imports ({probe.stdout.strip()}): stop", file=sys.stderr)
            return 1
        timeouts = {}
        for f in files:
            t0 = time.monotonic()
            status, out = _pytest(copies[0], TARGETS[f]["tests"], TARGETS[f]["env"], 900)
            base = time.monotonic() - t0
            if status != "passed":
                print(f"{f}: the unmutated tests do not pass:\n{out}", file=sys.stderr)
                return 1
            timeouts[f] = args.timeout or 4 * base + 10
            print(f"{f}: tests pass unmutated in {base:.1f} s; per-mutant timeout {timeouts[f]:.0f} s",
                  flush=True)
        free = [(c, {}) for c in copies]                    # a copy and its workers (one per file)

        def run(m: Mutant):
            copy, workers = free.pop()
            target = copy / "toolpath" / m.file
            original = _source(m.file)
            try:
                target.write_text(mutated_source(m))
                if m.file not in workers:
                    for w in workers.values():
                        w.stop()
                    workers.clear()
                    workers[m.file] = _Worker(copy, TARGETS[m.file]["env"])
                t0 = time.monotonic()
                status = workers[m.file].run(TARGETS[m.file]["tests"], timeouts[m.file])
                return m, status, time.monotonic() - t0
            finally:
                target.write_text(original)
                free.append((copy, workers))

        with ThreadPoolExecutor(max_workers=len(copies)) as pool:
            for k, (m, status, dt) in enumerate(pool.map(run, todo), 1):
                results[m.ident] = status
                if k % 25 == 0 or k == len(todo):
                    alive = sum(1 for i, x in results.items() if x == "passed" and i not in equivalent)
                    print(f"... {k}/{len(todo)} mutants run, {alive} surviving, "
                          f"{time.monotonic() - t_start:.0f} s", file=sys.stderr, flush=True)
                if status == "passed" and m.ident not in equivalent:
                    print(f"SURVIVED {m.ident}  {m.file}:{m.line}  {m.what}", flush=True)
                elif args.verbose:
                    tag = "equivalent" if m.ident in equivalent else status
                    print(f"{tag:10s} {m.ident}  {m.file}:{m.line}  {m.what}  ({dt:.1f} s)", flush=True)
        for _, workers in free:
            for w in workers.values():
                w.stop()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    n = len(todo)
    killed = sum(s != "passed" for s in results.values())
    timed_out = sum(s == "timeout" for s in results.values())
    equiv = sum(1 for m in todo if m.ident in equivalent and results.get(m.ident) == "passed")
    survived = n - killed - equiv
    score = killed / max(n - equiv, 1)
    stale = [i for i in equivalent if i in results and results[i] != "passed"]
    print(f"\n{n} mutants: {killed} killed ({timed_out} by timeout), {equiv} equivalent (listed in "
          f"{EQUIVALENT.name}), {survived} survived; mutation score {score:.1%} "
          f"in {time.monotonic() - t_start:.0f} s")
    for i in stale:
        print(f"note: {i} is listed as equivalent but was killed: remove it from {EQUIVALENT.name}")
    if equiv:
        print("equivalent mutants (not counted):")
        for m in todo:
            if m.ident in equivalent and results.get(m.ident) == "passed":
                print(f"  {m.ident}  {m.file}:{m.line}  {m.what}: {equivalent[m.ident]}")
    return 0 if survived == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
