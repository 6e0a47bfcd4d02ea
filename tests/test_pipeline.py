"""pipeline.certify_and_sample: certifying and sampling side by side gives what doing them one after the
other gives, whatever the certifier does to the path."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from tests.conftest import random_walk
from toolpath import pipeline
from toolpath.path import Path
from toolpath.sampling import sample_path
from toolpath.errors import NotCertifiedError, UsageError
from toolpath.waypoints import Waypoints


def prepared(P, closed=False, alpha=0.5):
    P = np.asarray(P, dtype=float)
    return pipeline.prepare(Waypoints(P, np.arange(1, len(P) + 1), source="test"), alpha, closed)


def spiral(n=400):
    """No corner at or below 60°, no overlapping regions: certified as given."""
    t = np.linspace(0, 6 * np.pi, n)
    return np.column_stack([(1 + 0.2 * t) * np.cos(t), (1 + 0.2 * t) * np.sin(t), 0.05 * t])


def one_after_the_other(prep, corners, overlaps, **modes):
    cert = pipeline.certify_path(prep, corners, overlaps)
    return cert, sample_path(cert.path, **modes)


CASES = {
    # (points, closed, corners, overlaps, sampled while certifying and used)
    "spiral, default repairs (nothing to repair)": (spiral(), False, "split", "refine", True),
    "closed circle, default repairs": (np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 90)[:-1]),
                                                        np.sin(np.linspace(0, 2 * np.pi, 90)[:-1])]),
                                       True, "split", "refine", True),
    "walk, rules ignored": (random_walk(3000, 3, 100.0, seed=5), False, "ignore", "ignore", True),
    "walk, corners split (not sampled early)": (random_walk(800, 3, 100.0, seed=6), False, "split", "refine",
                                                False),
    "walk, corners ignored, overlaps refined (early samples dropped)": (random_walk(800, 3, 100.0, seed=6),
                                                                        False, "ignore", "refine", False),
}
MODES = [{"step": 0.37}, {"count": 1001}, {"tolerance": 1e-3}]


@pytest.mark.parametrize("mode", MODES, ids=lambda m: next(iter(m)))
@pytest.mark.parametrize("name", CASES)
def test_side_by_side_equals_one_after_the_other(name, mode):
    P, closed, corners, overlaps, early = CASES[name]
    prep = prepared(P, closed)
    cert, samples = pipeline.certify_and_sample(prep, corners, overlaps, **mode)
    ref_cert, ref = one_after_the_other(prep, corners, overlaps, **mode)
    got = samples()
    assert samples.used_early is early
    assert cert.rounds == ref_cert.rounds and cert.corners_split == ref_cert.corners_split
    assert np.array_equal(cert.path.points, ref_cert.path.points)
    assert np.array_equal(got.points, ref.points) and np.array_equal(got.bounds, ref.bounds)
    assert got.length == ref.length and got.last_steps == ref.last_steps and np.isfinite(got.points).all()


def test_refinement_changes_the_path_so_early_samples_would_be_wrong():
    """The case above where the early samples are dropped really has another path to sample."""
    P, closed, corners, overlaps, _ = CASES["walk, corners ignored, overlaps refined (early samples dropped)"]
    prep = prepared(P, closed)
    cert, samples = pipeline.certify_and_sample(prep, corners, overlaps, step=0.37)
    assert cert.rounds > 0 and len(cert.path.points) > len(P)
    as_given = sample_path(Path(prep.waypoints.points, 0.5, False), step=0.37)
    got = samples()
    assert len(as_given.points) != len(got.points) or not np.array_equal(as_given.points, got.points)


def test_a_certification_error_waits_for_the_sampling_thread():
    P = random_walk(800, 3, 100.0, seed=6)
    before = threading.active_count()
    with pytest.raises(NotCertifiedError):
        pipeline.certify_and_sample(prepared(P), "ignore", "error", step=0.37)
    assert threading.active_count() == before


def test_a_sampling_error_comes_when_the_samples_are_asked_for():
    """The certificate is returned first (the CLI reports it), then the samples' error is raised."""
    cert, samples = pipeline.certify_and_sample(prepared(spiral()), "ignore", "ignore", count=1)
    assert cert.certified and samples.used_early
    with pytest.raises(UsageError, match="count"):
        samples()


def test_long_paths_are_sampled_after_certification(monkeypatch):
    """Above EARLY_SAMPLING_MAX waypoints both passes' memory is not held at once."""
    monkeypatch.setattr(pipeline, "EARLY_SAMPLING_MAX", len(spiral()) - 1)
    cert, samples = pipeline.certify_and_sample(prepared(spiral()), "ignore", "ignore", step=0.37)
    ref = one_after_the_other(prepared(spiral()), "ignore", "ignore", step=0.37)[1]
    assert not samples.used_early and np.array_equal(samples().points, ref.points)
