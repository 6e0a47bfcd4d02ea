"""Independent geometry for the certification tests: de Casteljau sampling and polyline intersections.

Nothing here uses toolpath's evaluation or bounds code, so the tests compare against a second computation.
"""

from __future__ import annotations

import numpy as np


def bezier_points(B: np.ndarray, per_segment: int = 64) -> np.ndarray:
    """Sample cubic Bézier segments ``B`` (m, 4, d) by de Casteljau; shape (m, per_segment + 1, d)."""
    t = np.linspace(0.0, 1.0, per_segment + 1)[None, :, None]
    b0, b1, b2, b3 = (B[:, k][:, None, :] for k in range(4))
    a01, a12, a23 = b0 + t * (b1 - b0), b1 + t * (b2 - b1), b2 + t * (b3 - b2)
    c0, c1 = a01 + t * (a12 - a01), a12 + t * (a23 - a12)
    return c0 + t * (c1 - c0)


def dense_polyline(pieces_bezier, per_segment: int = 64) -> tuple[np.ndarray, bool]:
    """One polyline through all pieces (each (m, 4, d)), consecutive pieces joined at their shared point."""
    parts = []
    for B in pieces_bezier:
        S = bezier_points(np.asarray(B, dtype=float), per_segment)
        pts = np.concatenate([S[:, :-1].reshape(-1, S.shape[2]), S[-1:, -1]])
        parts.append(pts if not parts else pts[1:])
    return np.concatenate(parts)


def _orient(a, b, c):
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def polyline_self_intersects(pts: np.ndarray, closed: bool = False) -> bool:
    """2D: do two non-consecutive edges of the polyline intersect or touch?

    Candidates: edges whose midpoints are within the longest edge length (any two touching edges are),
    found with a k-d tree; then the exact orientation test on each candidate pair.
    """
    from scipy.spatial import cKDTree
    pts = np.asarray(pts, dtype=float)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    a, b = pts[:-1], pts[1:]
    n = len(a)
    lmax = float(np.sqrt(((b - a) ** 2).sum(axis=1)).max())
    pairs = cKDTree(0.5 * (a + b)).query_pairs(lmax * (1 + 1e-9), output_type="ndarray")
    if len(pairs) == 0:
        return False
    ii, jj = np.sort(pairs, axis=1).T
    keep = jj > ii + 1
    if closed:
        keep &= ~((ii == 0) & (jj == n - 1))
    ii, jj = ii[keep], jj[keep]
    scale = float(np.abs(pts).max()) + 1.0
    eps = 1e-12 * scale * scale
    p, q, r, t = a[ii], b[ii], a[jj], b[jj]
    d1, d2 = _orient(p, q, r), _orient(p, q, t)
    d3, d4 = _orient(r, t, p), _orient(r, t, q)
    lo1, hi1 = np.minimum(p, q), np.maximum(p, q)
    lo2, hi2 = np.minimum(r, t), np.maximum(r, t)
    box = (lo1 <= hi2).all(axis=1) & (lo2 <= hi1).all(axis=1)
    return bool((box & (d1 * d2 <= eps) & (d3 * d4 <= eps)).any())


def tally_certified_crossings(cases, per_segment: int = 48) -> tuple[int, int, int]:
    """(certified, uncertified, uncertified that really cross) over ``cases``, each ``(label, certified,
    bezier)``: the certifier's verdict and the planar Bézier segments of the curve it judged. A certified
    case whose dense polyline crosses itself fails here, naming its label."""
    certified = uncertified = uncertified_crossing = 0
    for label, is_certified, B in cases:
        crossing = polyline_self_intersects(dense_polyline([B], per_segment))
        if is_certified:
            certified += 1
            assert not crossing, f"{label}: certified but the dense curve crosses itself"
        else:
            uncertified += 1
            uncertified_crossing += crossing
    return certified, uncertified, uncertified_crossing
