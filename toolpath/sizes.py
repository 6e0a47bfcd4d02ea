"""Sizes refused before they are allocated: how many points a sampling may write (:data:`MAX_SAMPLES`, or
fewer where the memory available is less), and the sentence refusing a request beyond that.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_SAMPLES", "polygon_length", "sample_limit", "size_problem", "size_refusal"]

#: The most points one sampling may write. A --step of 1e-9 or a --count of 10¹² would otherwise end in
#: "out of memory" (or the kernel's OOM killer) after minutes; refusing it first, with the number, is a
#: usage error the user can act on.
MAX_SAMPLES = 10 ** 9
#: Bytes a sample costs at least while it is sampled and written (its coordinates and one copy):
#: a request whose samples need more than the memory available is refused too.
_BYTES_PER_COORD = 16


def _memory_available() -> float:
    """Bytes of memory available: MemAvailable of /proc/meminfo, or less where the process's address
    space is limited (``ulimit -v``); inf where neither is known."""
    avail = float("inf")
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            avail = next((float(line.split()[1]) * 1024.0 for line in f if line.startswith("MemAvailable:")),
                         avail)
        import resource
        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/statm", encoding="ascii") as f:
                used = float(f.read().split()[0]) * resource.getpagesize()
            avail = min(avail, max(soft - used, 0.0))
    except (OSError, ValueError, IndexError, ImportError):
        pass
    return avail


def sample_limit(dim: int, bytes_per_sample: float | None = None) -> int:
    """The most samples of ``dim`` coordinates a sampling may produce: :data:`MAX_SAMPLES`, or fewer where
    their memory (``bytes_per_sample``, default ``16·dim``) is more than the machine has available."""
    per = _BYTES_PER_COORD * dim if bytes_per_sample is None else bytes_per_sample
    return int(min(MAX_SAMPLES, _memory_available() // per))


def size_problem(n: float, dim: int, what: str, bytes_per_sample: float | None = None,
                 at_least: bool = False) -> str | None:
    """A sentence refusing ``n`` samples (``what`` names the request) when they exceed
    :func:`sample_limit`, else None."""
    limit = sample_limit(dim, bytes_per_sample)
    if not n > limit:                                  # (n may be inf or nan: both refused)
        return None
    howmany = f"{n:.3g}" if n >= 1e15 or not np.isfinite(n) else f"{int(n):,}"
    why = (f"more than the {MAX_SAMPLES:,} a run may write" if limit == MAX_SAMPLES else
           f"more than the {limit:,} that fit in the memory available")
    return f"{what} would write {'at least ' if at_least else ''}{howmany} points, {why}"


def _check_size(n: float, dim: int, what: str, **options) -> None:
    problem = size_problem(n, dim, what, **options)
    if problem:
        raise ValueError(problem)


def polygon_length(points: np.ndarray, closed: bool = False, chunk: int = 1 << 16) -> float:
    """Length of the polygon through ``points`` (wrapping when ``closed``), in chunks (no temporary of the
    size of a long path). The curve through the points is at least this long (its segment i runs from
    point i to point i + 1), so it bounds the samples of a step from below."""
    P = np.asarray(points, dtype=float)
    total = 0.0
    for a in range(0, max(len(P) - 1, 0), chunk):
        d = np.diff(P[a:a + chunk + 1], axis=0)
        total += float(np.sqrt(np.einsum("ij,ij->i", d, d)).sum())
    if closed and len(P) > 1:
        total += float(np.linalg.norm(P[0] - P[-1]))
    return total


def size_refusal(points: np.ndarray, closed: bool = False, step: float | None = None,
                 count: int | None = None) -> str | None:
    """Why a ``--step``/``--count`` sampling of the path through ``points`` cannot be written, judged
    from the waypoints alone (before any curve is built), or None: a count is known at once, and a step
    writes at least (polygon length)/step points, the curve being no shorter than its polygon."""
    dim = np.shape(points)[1] if np.ndim(points) == 2 else 3
    if count is not None:
        return size_problem(float(count), dim, f"a count of {count}")
    if step is not None and step > 0:
        with np.errstate(over="ignore"):
            n = polygon_length(points, closed) / step
        return size_problem(n, dim, f"a step of {step:g}", at_least=True)
    return None
