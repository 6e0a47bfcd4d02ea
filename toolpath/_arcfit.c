/* The greedy G2/G3 + G1 fit of toolpath.gcode.arcfit, one pass over the dense samples in C.

   The numpy form (toolpath/gcode/arcfit.py: line_ok, arc_ok, longest, fit_reference) is the
   reference: this file does the same operations in the same order, so it takes the same decisions and
   emits the same moves, bit for bit (tests/test_arcs_fast.py checks it on random paths). The proof of
   the tolerance is the one told there: every candidate move is checked *as printed* (rounded ends, the
   I J a controller reads) against the polygon of samples, within the fit tolerance.

   Per emitted move the work is one doubling-then-bisection search per kind (about 2 log2(span) tests
   of O(span) each); a rejected candidate stops at its first sample out of tolerance, which does not
   change any decision: every quantity compared is a rounded sum of non-negative terms, and rounding is
   monotone.
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

#include "_strictfp.h"    /* no FMA contraction: the exact products and sums of numpy */

#define TP_ARCFIT_ABI 1
#define LINE 1
#define CW 2
#define CCW 3

static const double PI = 3.141592653589793;       /* numpy.pi */
static const double TWO_PI = 6.283185307179586;   /* 2 * numpy.pi */

int64_t tp_arcfit_abi(void) { return TP_ARCFIT_ABI; }

typedef struct {
    const double *D, *Dq;             /* (n, 3) samples and their printed values */
    double tol, rmin, rmax, unit, radius_tol;
} Fit;

/* numpy's (and Python's) float remainder: the result has the sign of b. */
static double py_mod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* arcfit.line_ok: the printed line Dq[i] → Dq[j] within tol of the samples D[i..j] and they of it. */
static int line_ok(const Fit *f, int64_t i, int64_t j)
{
    const double *D = f->D, *S = f->Dq + 3 * i, *E = f->Dq + 3 * j;
    double tt = f->tol * f->tol;
    double v0 = E[0] - S[0], v1 = E[1] - S[1], v2 = E[2] - S[2];
    double vv = v0 * v0 + v1 * v1 + v2 * v2;
    const double *A = D + 3 * i, *B = D + 3 * j;
    double e0 = A[0] - S[0], e1 = A[1] - S[1], e2 = A[2] - S[2];
    double f0 = B[0] - E[0], f1 = B[1] - E[1], f2 = B[2] - E[2];
    if (!(e0 * e0 + e1 * e1 + e2 * e2 <= tt) || !(f0 * f0 + f1 * f1 + f2 * f2 <= tt)) return 0;
    for (int64_t k = i; k <= j; k++) {
        const double *P = D + 3 * k;
        double p0 = P[0] - S[0], p1 = P[1] - S[1], p2 = P[2] - S[2];
        double s = 0.0;
        if (vv > 0) {
            s = (p0 * v0 + p1 * v1 + p2 * v2) / vv;
            s = s < 0.0 ? 0.0 : s;
            s = s > 1.0 ? 1.0 : s;
        }
        double r0 = p0 - s * v0, r1 = p1 - s * v1, r2 = p2 - s * v2;
        if (!(r0 * r0 + r1 * r1 + r2 * r2 <= tt)) return 0;
    }
    return 1;
}

/* motion.printed_centres for one arc: the I J counts (ij), returns |r_start − r_end| and sets r_start,
   both in program units. */
static double printed_centre(const double *S, const double *E, double cx, double cy, double unit,
                             double *ij, double *r_start)
{
    double M0 = 0.5 * (S[0] + E[0]), M1 = 0.5 * (S[1] + E[1]);
    double n0 = -(E[1] - S[1]), n1 = E[0] - S[0];
    double norm = sqrt(n0 * n0 + n1 * n1);
    double div = norm > 0 ? norm : 1.0;
    n0 = n0 / div;
    n1 = n1 / div;
    double proj = (cx - M0) * n0 + (cy - M1) * n1;
    double lo0 = floor((M0 + proj * n0 - S[0]) / unit), lo1 = floor((M1 + proj * n1 - S[1]) / unit);
    double Si0 = S[0] / unit, Si1 = S[1] / unit, Ei0 = E[0] / unit, Ei1 = E[1] / unit;
    static const double off[4][2] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
    double best = 0, best_rs = 0;
    for (int k = 0; k < 4; k++) {
        double c0 = lo0 + off[k][0], c1 = lo1 + off[k][1];
        double rs = sqrt(c0 * c0 + c1 * c1);
        double d0 = Si0 + c0 - Ei0, d1 = Si1 + c1 - Ei1;
        double mismatch = fabs(rs - sqrt(d0 * d0 + d1 * d1));
        if (k == 0 || mismatch < best) {         /* argmin: the first of equal ones */
            best = mismatch;
            best_rs = rs;
            ij[0] = c0;
            ij[1] = c1;
        }
    }
    *r_start = best_rs * unit;
    return best * unit;
}

/* arcfit.arc_ok: the arc through D[i], D[(i+j)/2], D[j] (XY), as printed within tol of the samples.
   On success the exact centre and the direction are stored. */
static int arc_ok(const Fit *f, int64_t i, int64_t j, double *centre, int *ccw_out)
{
    const double *D = f->D;
    int64_t m = (i + j) / 2;
    const double *a = D + 3 * i, *b = D + 3 * m, *c = D + 3 * j;
    double ab0 = b[0] - a[0], ab1 = b[1] - a[1], ac0 = c[0] - a[0], ac1 = c[1] - a[1];
    double cross = ab0 * ac1 - ab1 * ac0;
    if (cross == 0) return 0;
    double ab2 = ab0 * ab0 + ab1 * ab1, ac2 = ac0 * ac0 + ac1 * ac1;
    double cx = a[0] + (ac1 * ab2 - ab1 * ac2) / (2 * cross);
    double cy = a[1] + (ab0 * ac2 - ac0 * ab2) / (2 * cross);
    double r = hypot(a[0] - cx, a[1] - cy);
    if (!(f->rmin <= r && r <= f->rmax)) return 0;
    int ccw = cross > 0;
    double tol = f->tol;
    for (int64_t k = i; k <= j; k++)              /* the quick radial test on the exact circle */
        if (!(fabs(hypot(D[3 * k] - cx, D[3 * k + 1] - cy) - r) <= tol)) return 0;
    const double *S = f->Dq + 3 * i, *E = f->Dq + 3 * j;
    if (S[0] == E[0] && S[1] == E[1]) return 0;
    double ij[2], rs;
    double mismatch = printed_centre(S, E, cx, cy, f->unit, ij, &rs);
    if (mismatch > f->radius_tol || rs < 0.5 * f->rmin) return 0;
    double C0 = S[0] + ij[0] * f->unit, C1 = S[1] + ij[1] * f->unit;
    double r0 = hypot(S[0] - C0, S[1] - C1), r1 = hypot(E[0] - C0, E[1] - C1);
    double a0 = atan2(S[1] - C1, S[0] - C0), a1 = atan2(E[1] - C1, E[0] - C0);
    double sign = ccw ? 1.0 : -1.0;
    double sweep = py_mod((a1 - a0) * sign, TWO_PI);
    if (!(0 < sweep && sweep <= PI)) return 0;
    double dr = fabs(r1 - r0), step = sign * sweep, z0 = S[2], dz = E[2] - S[2], rr = r1 - r0;
    double prev = 0.0, maxdiff = -INFINITY, pair2 = 0.0;
    for (int64_t k = i; k <= j; k++) {
        const double *P = D + 3 * k;
        double lam;
        if (k == i) lam = 0.0;
        else if (k == j) lam = 1.0;
        else lam = (py_mod((atan2(P[1] - C1, P[0] - C0) - a0) * sign + PI, TWO_PI) - PI) / sweep;
        if (lam < 0 || lam > 1) return 0;
        if (k > i) {
            double diff = lam - prev;
            if (diff < 0) return 0;
            if (diff > maxdiff) maxdiff = diff;
        }
        prev = lam;
        double ang = a0 + step * lam, rad = r0 + rr * lam;
        double d0 = P[0] - (C0 + rad * cos(ang)), d1 = P[1] - (C1 + rad * sin(ang));
        double d2 = P[2] - (z0 + dz * lam);
        double q = d0 * d0 + d1 * d1 + d2 * d2;
        if (q > pair2) {
            pair2 = q;
            if (!(sqrt(pair2) + dr <= tol)) return 0;   /* the sag below only adds */
        }
    }
    double pair = sqrt(pair2);
    double dphi = sweep * maxdiff;
    double sag = dphi * dphi / 8.0 * hypot(r1 > r0 ? r1 : r0, 2.0 * rr / sweep);
    if (!(pair + sag + dr <= tol)) return 0;
    centre[0] = cx;
    centre[1] = cy;
    *ccw_out = ccw;
    return 1;
}

static int test(const Fit *f, int arc, int64_t i, int64_t j)
{
    double c[2];
    int ccw;
    return arc ? arc_ok(f, i, j, c, &ccw) : line_ok(f, i, j);
}

/* arcfit.longest: the largest j in [first, last] passing the test, by doubling then bisection. */
static int64_t longest(const Fit *f, int arc, int64_t i, int64_t first, int64_t last)
{
    int64_t good = first, span = 1, bad;
    for (;;) {
        int64_t j = first + span < last ? first + span : last;
        if (j == good) return good;
        if (!test(f, arc, i, j)) {
            bad = j;
            break;
        }
        good = j;
        span *= 2;
    }
    while (bad - good > 1) {
        int64_t mid = (good + bad) / 2;
        if (test(f, arc, i, mid)) good = mid;
        else bad = mid;
    }
    return good;
}

/* The greedy fit of every piece: piece p covers samples starts[p] .. starts[p + 1] − 1 and has its own
   largest radius rmax[p]. Out, per move: kind (LINE, CW, CCW), end (its last sample), centre (2, NaN
   for lines); per piece: moves[p]. Returns the number of moves (at most n − pieces), or −1. */
int64_t tp_arcfit(int64_t n, const double *D, const double *Dq, int64_t pieces, const int64_t *starts,
                  const double *rmax, double tol, double rmin, double unit, double radius_tol,
                  int8_t *kind, int64_t *end, double *centre, int64_t *moves)
{
    Fit f = {D, Dq, tol, rmin, 0.0, unit, radius_tol};
    int64_t k = 0;
    if (pieces < 1 || starts[0] != 0 || starts[pieces] != n) return -1;
    for (int64_t p = 0; p < pieces; p++) {
        int64_t i = starts[p], last = starts[p + 1] - 1, before = k;
        if (last < i) return -1;
        f.rmax = rmax[p];
        while (i < last) {
            int64_t jl = longest(&f, 0, i, i + 1, last), ja = i;
            double c[2];
            int ccw;
            if (jl < last && i + 2 <= last && arc_ok(&f, i, i + 2, c, &ccw)) ja = longest(&f, 1, i, i + 2, last);
            if (ja > jl) {
                arc_ok(&f, i, ja, c, &ccw);
                kind[k] = ccw ? CCW : CW;
                end[k] = ja;
                centre[2 * k] = c[0];
                centre[2 * k + 1] = c[1];
                i = ja;
            } else {
                kind[k] = LINE;
                end[k] = jl;
                centre[2 * k] = centre[2 * k + 1] = NAN;
                i = jl;
            }
            k++;
        }
        moves[p] = k - before;
    }
    return k;
}

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_arcfit",
                                    "C greedy arc fit of toolpath.gcode.arcfit, called through ctypes.", -1,
                                    NULL};

PyMODINIT_FUNC PyInit__arcfit(void)
{
    return PyModule_Create(&module);
}
