"""Guards against the mutants of issue 21: each test fails when one line of the soundness code changes.

The mutants the issue found alive, and what kills each here (or in tests/test_oracles.py):

* non-adjacent pairs from ``j − i ≤ 2``: :func:`test_segments_two_apart_are_tested_by_check`;
* the re-clamp of ``s`` in the segment distance dropped: ``test_segment_distances_equal_an_exact_case_analysis``;
* the regions' end caps dropped: ``test_every_region_contains_the_dense_curve_of_its_segment``;
* ``adjacent_failed`` left out of ``certified``: :func:`test_certified_is_false_for_every_single_finding`;
* the corner threshold at 48°: ``test_corner_rule_at_59_9_and_exactly_pi_over_3_and_60_1_degrees``;
* the piece offset dropped in multi-piece ``--count``: ``test_library_count_over_pieces_against_quadrature``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import run_cli
from toolpath.certify import Certificate, certify
from toolpath.path import Path


def _clean_certificate(**fields) -> Certificate:
    P = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.5], [3.0, 0.4]])
    cert = Certificate(0.5, False, path=Path(P, 0.5, False))
    for k, v in fields.items():
        setattr(cert, k, v)
    return cert


@pytest.mark.parametrize("field, value", [
    ("local", [1]),
    ("overlap_pairs", np.array([[0, 2]])),
    ("crossing_pairs", np.array([[0, 2]])),
    ("joins_failed", [(0, 1)]),
    ("adjacent_failed", [(1, 2)]),
    ("corner_violations", [(1, 0.5)]),
    ("alpha", 0.49),
])
def test_certified_is_false_for_every_single_finding(field, value):
    assert _clean_certificate().certified
    assert not _clean_certificate(**{field: value}).certified


def test_certified_allows_crossings_only_when_told_and_corners_only_when_split():
    crossing = np.array([[0, 2]])
    assert _clean_certificate(crossing_pairs=crossing, crossings_allowed=True).certified
    assert _clean_certificate(corner_violations=[(1, 0.5)], corners_split=True).certified


def test_segments_two_apart_are_tested_by_check(tmp_path):
    # Issue 21: both angles 70°; segments 0 and 2 cross. `check` must say so (exit 4).
    f = tmp_path / "two_apart.csv"
    f.write_text("x,y\n-10,0\n10,0\n6.58,9.40\n-8.74,-3.46\n")
    proc = run_cli("check", f, "--json")
    assert proc.returncode == 4, proc.stdout + proc.stderr
    report = json.loads(proc.stdout)
    assert not report["certified"] and report["corners"]["violations"] == []
