/* Compiled kernel of toolpath.arclength: adaptive Gauss-Legendre panels of the speed and the bracketed
 * Newton inverse of the arc length (paper §7.2, "computed numerically").
 *
 * The algorithm is the one documented in toolpath/arcseries.py and toolpath/arcwindow.py (its numpy form,
 * the fallback when this file could not be compiled); the tables (nodes, weights, the values -> Chebyshev
 * maps) and the tolerances (noise factor, split clamp, Newton tolerances) come from there through
 * `Consts`, so there is one copy of every constant. Called through ctypes: this file is built as an
 * extension module only so that setuptools compiles it at install time; the module has no methods.
 * tp_sizeof/tp_offsetof give the layout of Consts and Panels as compiled: arckernel.py compares it with
 * its ctypes Structures at load and refuses the library on any difference.
 *
 * Layouts (all C-contiguous doubles):
 *   coef   the power basis c0..c3 of the window's segments (a view of the curve's): coef[q*qstride + i*dim + c]
 *   dc     derivative coefficients C'(t) = d0 + d1 t + d2 t^2, segment-major: dc[(i*3 + q)*dim + c]
 *   pv     the speeds at the NN nodes of every panel (P x NN), kept by tp_panels for the tables
 *   table  per panel, TABW doubles: the F series (NF), then per knot interval F0, 1/w, A0..A3 (6*NK),
 *          the running maximum of F at the knots (NK), and tol, curv (2)
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

/* No FMA contraction (it would break the exact products and sums of tp_step). sqrt without its errno
 * branch, so that the node loops vectorize, comes from -fno-math-errno in setup.py: GCC 12 ignores
 * "no-math-errno" in a pragma. */
#include "_strictfp.h"

/* The hot loops run on vectors; where the CPU has AVX2 they are twice as wide (same operations in the
 * same order, so the same results; no FMA). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define VECTOR_CLONES
#endif

#define NN 41                 /* Gauss-Legendre nodes of a panel: a Chebyshev series of degree 40 */
#define NF 42                 /* terms of F, the integral of that series */
#define NK 7                  /* knot intervals of the inverse guess per panel */
#define STACK 512             /* > max panels per segment + 2 */
#define BLK 16                /* samples advanced in lockstep (independent chains fill the pipeline) */
#define T_F 0
#define T_F0 (NF)
#define T_IW (NF + NK)
#define T_A (NF + 2 * NK)     /* A0..A3: 4*NK */
#define T_MONO (NF + 6 * NK)
#define T_TOL (NF + 7 * NK)
#define T_CURV (T_TOL + 1)
#define TABW (T_CURV + 1)
#define NH (NN / 2)               /* node pairs x, -x (the middle node is 0) */
#define TU 32                     /* columns of the folded table maps (see Consts): 2 blocks of 16 */
_Static_assert(TU >= NF / 2 + NK && NN % 2 == 1 && NF % 2 == 0, "folded table layout");

typedef struct {
    const double *nodes;      /* NN, ascending in [-1, 1] */
    const double *panel_rows; /* NN x 4: values -> c0, c_{N-1}, c_N of the speed series, the Gauss rule */
    /* values (times half) -> the F series and F at the inner knots, folded: with u_n = v_n + v_{NN-1-n}
     * and w_n = v_n - v_{NN-1-n} (n < NH; u_NH = v_NH), even maps u (NH+1 x TU) to F_1, F_3, .., F_41,
     * the even part of F_0, then of F at the NK-1 inner knots, zeros; odd maps w (NH x TU) to F_2, ..,
     * F_40, the odd parts of F_0 and of the knots, zeros. (The nodes are symmetric, and F_k for odd k
     * depends on the even part of v only, for even k >= 2 on the odd part only: half the products of a
     * full map.) */
    const double *table_even, *table_odd;
    const double *kx;         /* NK+1 knots in [-1, 1] */
    double tail;              /* accept a panel when its last coefficients are below tail * c0 + noise */
    double min_width;         /* ... or when it is this narrow */
    int64_t max_depth;        /* ... or this deep */
    int64_t max_panels;       /* panels per segment at most */
    int64_t truncated;        /* terms of F in the first, cheap Newton step */
    double noise;             /* the rounding level of the speed per unit of |d0| + |d1| + |d2| (64 eps) */
    double split_lo, split_hi; /* an unresolved panel is split at its slowest node, kept in [lo, hi] of it */
    double panel_rtol;        /* Newton residual tolerance relative to the panel length (1e-12) */
    double tiny;              /* ... plus this (1e-300), so that it is never 0 */
    double atol_rounding;     /* with atol: atol + this * panel length, the rounding level of F (8 eps) */
    double bracket;           /* a bracket this narrow (relative, in x in [-1, 1]) is final (4 eps) */
} Consts;

/* One window of segments and its panels: the inputs coef..cap and h0, l0, base, the rest written by
 * tp_panels. The arrays are parts of one buffer laid out by arckernel.py (Panels there), so that a call
 * converts one pointer. */
typedef struct {
    const double *coef;       /* see the layouts above */
    int64_t qstride, m, dim;
    const Consts *K;
    int64_t cap;              /* room for this many panels */
    int64_t P;                /* the panel count (only the first cap are stored) */
    double h0, l0;            /* where the prefix sums of the segment lengths start (the path's length
                               * before the window, hi + lo) */
    int64_t base;             /* the path's index of the window's first segment (added to the output) */
    double *dc;               /* m x 3 x dim */
    double *noise;            /* m: the rounding level of the speed, 64 eps (|d0| + |d1| + |d2|) */
    double *seglen;           /* m: segment lengths (the sums of their panels) */
    double *shi, *slo;        /* m+1: their compensated prefix sums from h0 + l0, hi + lo */
    int64_t *pseg;            /* cap: a panel's segment */
    double *pa, *pb, *plen;   /* cap: its interval of t and its length */
    double *phi, *plo;        /* cap+1: compensated prefix sums of the panel lengths */
    double *pv;               /* cap x NN: the speeds at its nodes */
} Panels;

/* Changed with every change of a signature or layout: arckernel.py refuses a library of another. */
int64_t tp_abi(void)
{
    return 7;
}

/* The layout of Consts (which = 0) and Panels (which = 1) as compiled: tp_sizeof the struct's size,
 * tp_field the name of its field k in the order of declaration and tp_offsetof its offset (NULL and -1
 * past the last field, so that the field count is checked too). arckernel.check_layout compares them
 * with its ctypes Structures before the library is used. */
typedef struct {
    const char *name;
    int64_t offset;
} Field;
#define FIELD(S, f) {#f, (int64_t)offsetof(S, f)}
static const Field CONSTS_FIELDS[] = {
    FIELD(Consts, nodes), FIELD(Consts, panel_rows), FIELD(Consts, table_even), FIELD(Consts, table_odd),
    FIELD(Consts, kx), FIELD(Consts, tail), FIELD(Consts, min_width), FIELD(Consts, max_depth),
    FIELD(Consts, max_panels), FIELD(Consts, truncated), FIELD(Consts, noise), FIELD(Consts, split_lo),
    FIELD(Consts, split_hi), FIELD(Consts, panel_rtol), FIELD(Consts, tiny), FIELD(Consts, atol_rounding),
    FIELD(Consts, bracket)};
static const Field PANELS_FIELDS[] = {
    FIELD(Panels, coef), FIELD(Panels, qstride), FIELD(Panels, m), FIELD(Panels, dim), FIELD(Panels, K),
    FIELD(Panels, cap), FIELD(Panels, P), FIELD(Panels, h0), FIELD(Panels, l0), FIELD(Panels, base),
    FIELD(Panels, dc), FIELD(Panels, noise), FIELD(Panels, seglen), FIELD(Panels, shi), FIELD(Panels, slo),
    FIELD(Panels, pseg), FIELD(Panels, pa), FIELD(Panels, pb), FIELD(Panels, plen), FIELD(Panels, phi),
    FIELD(Panels, plo), FIELD(Panels, pv)};

static const Field *field(int64_t which, int64_t k)
{
    int64_t n0 = (int64_t)(sizeof CONSTS_FIELDS / sizeof CONSTS_FIELDS[0]);
    int64_t n1 = (int64_t)(sizeof PANELS_FIELDS / sizeof PANELS_FIELDS[0]);
    if (k < 0)
        return NULL;
    return which == 0 ? (k < n0 ? CONSTS_FIELDS + k : NULL) : which == 1 ? (k < n1 ? PANELS_FIELDS + k : NULL)
                                                                         : NULL;
}

int64_t tp_sizeof(int64_t which)
{
    return which == 0 ? (int64_t)sizeof(Consts) : which == 1 ? (int64_t)sizeof(Panels) : -1;
}

const char *tp_field(int64_t which, int64_t k)
{
    const Field *f = field(which, k);
    return f ? f->name : NULL;
}

int64_t tp_offsetof(int64_t which, int64_t k)
{
    const Field *f = field(which, k);
    return f ? f->offset : -1;
}

/* |C'| at the NN nodes of the panel [a, b] of segment i, re-expanded about the panel midpoint:
 * component k of C' is e0 + x (e1 + x e2) at node x. The node loop is innermost, so it runs on vector
 * registers (inlined, so that it is compiled for the vector width of its caller's clone); in 2D and 3D
 * all components are formed in one pass, one store per node (sums in the same order as the general
 * loop: the same results). */
static inline __attribute__((always_inline)) void
expand(const double *dc, int64_t dim, int64_t i, int64_t k, double c, double h, double *e)
{
    double d0 = dc[(3 * i) * dim + k], d1 = dc[(3 * i + 1) * dim + k], d2 = dc[(3 * i + 2) * dim + k];
    double g = d2 * c;
    e[0] = (g + d1) * c + d0;
    e[1] = (d1 + 2.0 * g) * h;
    e[2] = d2 * (h * h);
}

static inline __attribute__((always_inline)) void
node_speeds(const double *restrict dc, int64_t dim, int64_t i, double a, double b, const double *restrict nodes,
            double *restrict v)
{
    double c = 0.5 * (a + b), h = 0.5 * (b - a), e[3], f[3], g[3] = {0.0, 0.0, 0.0};
    if (dim == 2 || dim == 3) {  /* in 2D the third component stays 0: adding 0 changes nothing */
        expand(dc, dim, i, 0, c, h, e);
        expand(dc, dim, i, 1, c, h, f);
        if (dim == 3)
            expand(dc, dim, i, 2, c, h, g);
        for (int n = 0; n < NN; n++) {
            double x = nodes[n];
            double D0 = e[0] + x * (e[1] + x * e[2]), D1 = f[0] + x * (f[1] + x * f[2]);
            double D2 = g[0] + x * (g[1] + x * g[2]);
            v[n] = sqrt((D0 * D0 + D1 * D1) + D2 * D2);
        }
        return;
    }
    for (int n = 0; n < NN; n++)
        v[n] = 0.0;
    for (int64_t k = 0; k < dim; k++) {
        expand(dc, dim, i, k, c, h, e);
        for (int n = 0; n < NN; n++) {
            double D = e[0] + nodes[n] * (e[1] + nodes[n] * e[2]);
            v[n] += D * D;
        }
    }
    for (int n = 0; n < NN; n++)
        v[n] = sqrt(v[n]);
}

/* Four doubles as one value (GCC and clang vector extensions): a vector register of the clone's width,
 * or two SSE2 registers, without the compiler having to find the vectors (left to itself it unrolled
 * the rows and shuffled across them). */
typedef double v4d __attribute__((vector_size(32)));

/* out[0..4) = v @ M for v (NN) and M (NN x 4): one vector per row, four sets of accumulators (rows
 * n mod 4), so that four chains of additions overlap. */
static inline __attribute__((always_inline)) void rowcomb4(const double *restrict v, const double *restrict M,
                                                           double *restrict out)
{
    v4d a0 = {0}, a1 = {0}, a2 = {0}, a3 = {0}, r0, r1, r2, r3;
    int n = 0;
    for (; n + 3 < NN; n += 4) {
        memcpy(&r0, M + 4 * n, sizeof r0);
        memcpy(&r1, M + 4 * n + 4, sizeof r1);
        memcpy(&r2, M + 4 * n + 8, sizeof r2);
        memcpy(&r3, M + 4 * n + 12, sizeof r3);
        a0 += v[n] * r0;
        a1 += v[n + 1] * r1;
        a2 += v[n + 2] * r2;
        a3 += v[n + 3] * r3;
    }
    for (; n < NN; n++) {
        memcpy(&r0, M + 4 * n, sizeof r0);
        a0 += v[n] * r0;
    }
    a0 = (a0 + a1) + (a2 + a3);
    memcpy(out, &a0, sizeof a0);
}

/* out[0..16) = v @ M[:, c0:c0+16) for v (nrows) and M (nrows x ncol): 16 columns accumulated in four
 * vectors, row after row. */
static inline __attribute__((always_inline)) void
rowcomb16(const double *restrict v, int nrows, const double *restrict M, int ncol, int c0,
          double *restrict out)
{
    v4d a0 = {0}, a1 = {0}, a2 = {0}, a3 = {0}, r0, r1, r2, r3;
#pragma GCC unroll 1
    for (int n = 0; n < nrows; n++) {
        const double *row = M + n * ncol + c0;
        memcpy(&r0, row, sizeof r0);
        memcpy(&r1, row + 4, sizeof r1);
        memcpy(&r2, row + 8, sizeof r2);
        memcpy(&r3, row + 12, sizeof r3);
        a0 += v[n] * r0;
        a1 += v[n] * r1;
        a2 += v[n] * r2;
        a3 += v[n] * r3;
    }
    memcpy(out, &a0, sizeof a0);
    memcpy(out + 4, &a1, sizeof a1);
    memcpy(out + 8, &a2, sizeof a2);
    memcpy(out + 12, &a3, sizeof a3);
}

/* Prefix sums of x[0..n) from h + l as hi + lo (hi[0] = h, lo[0] = l): hi adds in order, lo adds the
 * rounding error of every addition (TwoSum, exact). The same sums as arclength.compensated_cumsum. */
static void compensated_prefix(const double *x, int64_t n, double h, double l, double *hi, double *lo)
{
    hi[0] = h;
    lo[0] = l;
    for (int64_t i = 0; i < n; i++) {
        double s = h + x[i], bp = s - h;
        l += (h - (s - bp)) + (x[i] - bp);
        h = s;
        hi[i + 1] = h;
        lo[i + 1] = l;
    }
}

/* Adaptive panels of the window's m segments: their derivative coefficients and noise levels, the
 * accepted panels (segment, a, b, length, speeds at the nodes) in order of segment and a, every
 * segment's length (the sum of its panels) and the prefix sums of both lengths. Returns the panel count
 * P, at most max_panels * m; only the first cap panels are written, and their prefix sums only when all
 * fit (call again with more room if P exceeds cap). A panel is split at its slowest node, kept within
 * its middle 80%, depth first, left half first. */
VECTOR_CLONES
int64_t tp_panels(Panels *W)
{
    const Consts *K = W->K;
    int64_t m = W->m, dim = W->dim, qs = W->qstride, cap = W->cap, P = 0;
    double *dc = W->dc;
    double vloc[NN], sa[STACK], sb[STACK];
    int64_t sd[STACK];
    const double *c1 = W->coef + qs, *c2 = c1 + qs, *c3 = c2 + qs;
    for (int64_t i = 0; i < m; i++) {                 /* C' = c1 + 2 c2 t + 3 c3 t^2 (Eq. 2) */
        double n0 = 0.0, n1 = 0.0, n2 = 0.0;
        for (int64_t k = 0; k < dim; k++) {
            double d0 = c1[i * dim + k], d1 = 2.0 * c2[i * dim + k], d2 = 3.0 * c3[i * dim + k];
            dc[(3 * i) * dim + k] = d0;
            dc[(3 * i + 1) * dim + k] = d1;
            dc[(3 * i + 2) * dim + k] = d2;
            n0 += d0 * d0;
            n1 += d1 * d1;
            n2 += d2 * d2;
        }
        W->noise[i] = K->noise * ((sqrt(n0) + sqrt(n1)) + sqrt(n2));
    }
    for (int64_t i = 0; i < m; i++) {
        double noise = W->noise[i];
        int64_t top = 0, count = 0;
        double L = 0.0;
        sa[0] = 0.0; sb[0] = 1.0; sd[0] = 0; top = 1;
        while (top) {
            top--;
            double a = sa[top], b = sb[top];
            int64_t depth = sd[top];
            double *v = P < cap ? W->pv + P * NN : vloc;     /* the row of this panel if it is kept */
            node_speeds(dc, dim, i, a, b, K->nodes, v);
            double c[4];
            rowcomb4(v, K->panel_rows, c);
            double t1 = fabs(c[1]), t2 = fabs(c[2]);
            int ok = (t1 > t2 ? t1 : t2) <= K->tail * fabs(c[0]) + noise;
            ok |= (b - a) <= K->min_width;
            ok |= depth >= K->max_depth || count + top + 2 > K->max_panels;
            if (ok) {
                double len = (0.5 * (b - a)) * c[3];
                if (P < cap) {
                    W->pseg[P] = i; W->pa[P] = a; W->pb[P] = b; W->plen[P] = len;
                }
                P++; count++;
                L += len;
            } else {
                int best = 0;
                for (int n = 1; n < NN; n++)
                    if (v[n] < v[best]) best = n;
                double frac = 0.5 * (K->nodes[best] + 1.0);
                frac = frac < K->split_lo ? K->split_lo : (frac > K->split_hi ? K->split_hi : frac);
                double mid = a + (b - a) * frac;
                sa[top] = mid; sb[top] = b; sd[top] = depth + 1; top++;
                sa[top] = a; sb[top] = mid; sd[top] = depth + 1; top++;
            }
        }
        W->seglen[i] = L;
    }
    compensated_prefix(W->seglen, m, W->h0, W->l0, W->shi, W->slo);
    if (P <= cap)
        compensated_prefix(W->plen, P, 0.0, 0.0, W->phi, W->plo);
    W->P = P;
    return P;
}

static inline double speed(const double *dc, int64_t dim, int64_t i, double t)
{
    double s = 0.0;
    for (int64_t k = 0; k < dim; k++) {
        double D = (dc[(3 * i + 2) * dim + k] * t + dc[(3 * i + 1) * dim + k]) * t + dc[(3 * i) * dim + k];
        s += D * D;
    }
    return sqrt(s);
}

/* fmax(fmin(q, 3), 0) as numpy has it (NaN -> 3), inlined. */
static inline double slope(double q)
{
    q = q < 3.0 ? q : 3.0;
    return q > 0.0 ? q : 0.0;
}

/* The inverse's table of a panel of segment seg from the speeds v at its nodes (see the layout above and
 * arclength._Window._inverse_tables; the speeds at the knots are evaluated, not interpolated). */
VECTOR_CLONES
static void build_table(const double *dc, int64_t dim, const double *noise, const Consts *K,
                        int64_t seg, double a, double b, double plen, const double *pv, double *T)
{
    double u[NH + 1], w[NH], ou[TU], ow[TU], kF[NK + 1], kV[NK + 1];
    double half = 0.5 * (b - a);
    for (int n = 0; n < NH; n++) {                    /* dF/dx at the nodes (x in [-1, 1]), folded */
        u[n] = (pv[n] + pv[NN - 1 - n]) * half;
        w[n] = (pv[n] - pv[NN - 1 - n]) * half;
    }
    u[NH] = pv[NH] * half;
    for (int c0 = 0; c0 < TU; c0 += 16) {
        rowcomb16(u, NH + 1, K->table_even, TU, c0, ou + c0);
        rowcomb16(w, NH, K->table_odd, TU, c0, ow + c0);
    }
    for (int j = 0; 2 * j + 1 < NF; j++)
        T[T_F + 2 * j + 1] = ou[j];
    for (int j = 1; 2 * j < NF; j++)
        T[T_F + 2 * j] = ow[j - 1];
    T[T_F] = ou[NF / 2] + ow[NF / 2 - 1];
    kF[0] = 0.0;                                      /* F(-1) = 0 and F(1) = the panel length */
    kF[NK] = plen;
    for (int j = 1; j < NK; j++)
        kF[j] = ou[NF / 2 + j] + ow[NF / 2 - 1 + j];
    for (int j = 0; j <= NK; j++)
        kV[j] = speed(dc, dim, seg, a + half * (K->kx[j] + 1.0)) * half;
    double mono = -INFINITY;
    for (int j = 0; j < NK; j++) {
        /* Monotone cubic Hermite of x(sigma) through F(X_j) with slopes 1/F'(X_j), clipped to
         * [0, 3 * secant] (Fritsch-Carlson); fmin/fmax map a zero speed and 0/0 to 3 (only when w = 0). */
        double w = kF[j + 1] - kF[j], dX = K->kx[j + 1] - K->kx[j];
        double m0 = slope(w / (dX * kV[j])), m1 = slope(w / (dX * kV[j + 1]));
        T[T_F0 + j] = kF[j];
        T[T_IW + j] = w > 0 ? 1.0 / w : 0.0;
        T[T_A + j] = K->kx[j];
        T[T_A + NK + j] = m0 * dX;
        T[T_A + 2 * NK + j] = (3.0 - 2.0 * m0 - m1) * dX;
        T[T_A + 3 * NK + j] = (m0 + m1 - 2.0) * dX;
        mono = kF[j] > mono ? kF[j] : mono;
        T[T_MONO + j] = mono;
    }
    T[T_TOL] = K->panel_rtol * plen + noise[seg] * half + K->tiny;
    /* |F''(x)| <= half^2 * max |C''| on the panel (C'' = d1 + 2 d2 t is linear: its largest length is at
     * an end): bounds the residual 1/2 F'' dx^2 that a Newton step leaves. */
    double qa = 0.0, qb = 0.0;
    for (int64_t k = 0; k < dim; k++) {
        double d1 = dc[(3 * seg + 1) * dim + k], d2 = dc[(3 * seg + 2) * dim + k];
        double ca = d1 + 2.0 * a * d2, cb = d1 + 2.0 * b * d2;
        qa += ca * ca;
        qb += cb * cb;
    }
    T[T_CURV] = sqrt(qa > qb ? qa : qb) * half * half;
}

static inline double clip(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

static inline double clenshaw(const double *c, int64_t terms, double x)
{
    double b1 = 0.0, b2 = 0.0, x2 = 2.0 * x;
    for (int64_t k = terms - 1; k > 0; k--) {
        double t = c[k] + x2 * b1 - b2;
        b2 = b1;
        b1 = t;
    }
    return c[0] + x * b1 - b2;
}

/* Sum_k c_j[k] T_k(x_j) for 8 samples at once: the k loop outside and the 8 chains in registers, so that
 * they overlap in the pipeline (one Clenshaw alone is latency bound). c_k - b2 does not wait for b1. */
static inline void clenshaw8(const double *const *c, int64_t terms, const double *x, double *out)
{
    double b1[8], b2[8], x2[8];
#pragma GCC unroll 8
    for (int j = 0; j < 8; j++) {
        b1[j] = b2[j] = 0.0;
        x2[j] = 2.0 * x[j];
    }
    for (int64_t k = terms - 1; k > 0; k--) {
#pragma GCC unroll 8
        for (int j = 0; j < 8; j++) {
            double t = (c[j][k] - b2[j]) + x2[j] * b1[j];
            b2[j] = b1[j];
            b1[j] = t;
        }
    }
#pragma GCC unroll 8
    for (int j = 0; j < 8; j++)
        out[j] = (c[j][0] - b2[j]) + x[j] * b1[j];
}

/* clenshaw8 over a block of nb <= BLK samples (a short last group repeats its first sample). */
static void clenshaw_block(const double *const *c, int64_t terms, const double *x, double *out, int nb)
{
    for (int g = 0; g < nb; g += 8) {
        if (nb - g >= 8) {
            clenshaw8(c + g, terms, x + g, out + g);
            continue;
        }
        const double *cc[8];
        double xx[8], oo[8];
        for (int j = 0; j < 8; j++) {
            int q = g + j < nb ? g + j : g;
            cc[j] = c[q];
            xx[j] = x[q];
        }
        clenshaw8(cc, terms, xx, oo);
        for (int j = 0; g + j < nb; j++)
            out[g + j] = oo[j];
    }
}

/* The panel holding window-relative arc length s: the last p with phi[p] <= s (0 if none), trying the
 * previous answer and its successor first (samples usually come sorted). */
static int64_t find_panel(const double *phi, int64_t P, double s, int64_t hint)
{
    if (hint >= 0 && hint < P && phi[hint] <= s) {
        if (hint == P - 1 || s < phi[hint + 1])
            return hint;
        if (hint + 1 == P - 1 || s < phi[hint + 2])
            return hint + 1;
    }
    int64_t lo = 0, hi = P;                        /* first index with phi > s, in [lo, hi] */
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (phi[mid] <= s) lo = mid + 1; else hi = mid;
    }
    return lo > 0 ? lo - 1 : 0;
}

/* What locating samples in one window needs: its panels, and a direct-mapped cache of panel tables
 * (samples usually come sorted, so a table is built once; the cache lives on the stack of the call:
 * no fresh memory, which costs more here than building the tables). */
#define CACHE 64
typedef struct {
    const double *dc, *noise;
    int64_t m, dim, base;
    const Consts *K;
    int64_t P;
    const int64_t *pseg;
    const double *pa, *pb, *plen, *phi, *plo, *pv;
    double atol;
    int64_t max_iter, hint, block;
    int64_t slot_panel[CACHE], slot_block[CACHE];
    double tables[CACHE][TABW];
} Window;

static void window_init(Window *W, const Panels *Pn, double atol, int64_t max_iter)
{
    W->dc = Pn->dc; W->m = Pn->m; W->dim = Pn->dim; W->base = Pn->base; W->noise = Pn->noise; W->K = Pn->K;
    W->P = Pn->P;
    W->pseg = Pn->pseg; W->pa = Pn->pa; W->pb = Pn->pb; W->plen = Pn->plen; W->phi = Pn->phi;
    W->plo = Pn->plo; W->pv = Pn->pv; W->atol = atol; W->max_iter = max_iter; W->hint = 0; W->block = 0;
    for (int k = 0; k < CACHE; k++)
        W->slot_panel[k] = W->slot_block[k] = -1;
}

/* Up to nb samples s + s_lo (pairs, from the window start) -> (segment, t); returns how many were
 * done (fewer when two panels of one block would share a cache slot). The residual of F(x) = r on the
 * panel is brought below tol = panel_rtol (1e-12) of the panel length (plus the rounding level of the
 * speed) and, when atol is finite, below atol + atol_rounding (8 eps) * panel length. Newton steps leave the bracket [lo, hi] only
 * to become bisections, and iterations are capped at max_iter, so a vanishing speed (a cusp at
 * alpha != 1/2) can neither hang nor give NaN. */
static int locate_block(Window *W, const double *s, const double *s_lo, int nb, int64_t *out_seg,
                        double *out_t)
{
    const double *dc = W->dc;
    int64_t dim = W->dim;
    int64_t p[BLK];
    double x[BLK], r[BLK], tol[BLK], f[BLK], half[BLK], a[BLK];
    const double *T[BLK], *F[BLK];
    W->block++;
    for (int j = 0; j < nb; j++) {
        double si = s[j];
        int64_t q = W->hint = find_panel(W->phi, W->P, si, W->hint);
        int slot = (int)(q % CACHE);
        if (W->slot_panel[slot] != q) {
            if (W->slot_block[slot] == W->block) {        /* taken by another panel of this block */
                nb = j;
                break;
            }
            build_table(dc, dim, W->noise, W->K, W->pseg[q], W->pa[q], W->pb[q], W->plen[q],
                        W->pv + q * NN, W->tables[slot]);
            W->slot_panel[slot] = q;
        }
        W->slot_block[slot] = W->block;
        const double *Tq = T[j] = W->tables[slot];
        double rr = clip((si - W->phi[q]) + (s_lo[j] - W->plo[q]), 0.0, W->plen[q]);
        int kn = 0;                                    /* the knot interval: last one starting <= r */
        while (kn + 1 < NK && Tq[T_MONO + kn + 1] <= rr)
            kn++;
        double th = clip((rr - Tq[T_F0 + kn]) * Tq[T_IW + kn], 0.0, 1.0);
        const double *A = Tq + T_A + kn;
        double xg = ((A[3 * NK] * th + A[2 * NK]) * th + A[NK]) * th + A[0];
        p[j] = q;
        x[j] = clip(xg, -1.0, 1.0);
        r[j] = rr;
        F[j] = Tq + T_F;
        a[j] = W->pa[q];
        half[j] = 0.5 * (W->pb[q] - W->pa[q]);
        tol[j] = Tq[T_TOL];
        if (isfinite(W->atol))
        {
            double cap = W->atol + W->K->atol_rounding * W->plen[q];
            tol[j] = cap < tol[j] ? cap : tol[j];
        }
    }
    /* One cheap step on the series truncated to half its degree (its root is within ~1e-7 of F's). */
    clenshaw_block(F, W->K->truncated, x, f, nb);
    for (int j = 0; j < nb; j++) {
        double v = speed(dc, dim, W->pseg[p[j]], a[j] + half[j] * (x[j] + 1.0)) * half[j];
        double xn = x[j] - (f[j] - r[j]) / v;
        if (isfinite(xn))
            x[j] = clip(xn, -1.0, 1.0);
    }
    /* Full steps; a step is final without re-check when curv * dx^2 <= tol (the residual it leaves). The
     * first one in lockstep (the speeds of all samples first: their chains overlap), the rest, rare (a
     * few percent of the samples), one sample at a time. */
    clenshaw_block(F, NF, x, f, nb);
    double v[BLK];
    for (int j = 0; j < nb; j++)
        v[j] = speed(dc, dim, W->pseg[p[j]], a[j] + half[j] * (x[j] + 1.0)) * half[j];
    for (int j = 0; j < nb; j++) {
        int64_t i = W->pseg[p[j]];
        double fj = f[j] - r[j], xj = x[j], curv = T[j][T_CURV];
        double lo = -1.0, hi = 1.0, plen = W->plen[p[j]];
        int final = fabs(fj) <= tol[j];
        if (!final && (r[j] <= tol[j] || plen - r[j] <= tol[j])) {   /* F(-1) = 0 or F(1) = plen meets r */
            xj = r[j] <= tol[j] ? -1.0 : 1.0;
            final = 1;
        }
        for (int64_t it = 0; !final && it <= W->max_iter; it++) {
            if (it > 0) {
                fj = clenshaw(F[j], NF, xj) - r[j];
                if (fabs(fj) <= tol[j])
                    break;
            }
            if (fj < 0) lo = xj; else hi = xj;
            double dx = fj / (it > 0 ? speed(dc, dim, i, a[j] + half[j] * (xj + 1.0)) * half[j] : v[j]);
            double raw = xj - dx;
            /* Strictly inside the bracket, or a bisection: a step clipped onto an end (where r is not met,
             * see above) or onto a point already evaluated would go back and forth for ever. */
            double xn = clip(raw, -1.0, 1.0);
            int inside = isfinite(xn) && xn > lo && xn < hi;
            xj = inside ? xn : 0.5 * (lo + hi);
            final = (inside && xn == raw && dx * dx * curv <= tol[j]) || (hi - lo) <= W->K->bracket;
        }
        out_seg[j] = i + W->base;
        out_t[j] = a[j] + half[j] * (xj + 1.0);
    }
    return nb;
}

/* n arc lengths s + s_lo from the window start (panels of tp_panels) -> (segment of the path, t). */
void tp_locate(const Panels *Pn, int64_t n, const double *s, const double *s_lo, double atol,
               int64_t max_iter, int64_t *out_seg, double *out_t)
{
    Window W;
    window_init(&W, Pn, atol, max_iter);
    for (int64_t done = 0; done < n;) {
        int nb = (int)(n - done < BLK ? n - done : BLK);
        done += locate_block(&W, s + done, s_lo + done, nb, out_seg + done, out_t + done);
    }
}

/* a*b = p + e exactly (Dekker's splitting, no FMA needed; contraction is off for this file). */
static inline void two_product(double a, double b, double *p, double *e)
{
    const double split = 134217729.0;
    *p = a * b;
    double ca = split * a, ah = ca - (ca - a), al = a - ah;
    double cb = split * b, bh = cb - (cb - b), bl = b - bh;
    *e = ((ah * bh - *p) + ah * bl + al * bh) + al * bl;
}

/* j*step + (h + l) as a pair *s + *e: the exact product (two_product), TwoSum with h, then the low parts. */
static inline void multiple(double j, double step, double h, double l, double *s, double *e)
{
    double ph, pl;
    two_product(j, step, &ph, &pl);
    double rs = ph + h, bb = rs - ph;
    *s = rs;
    *e = ((ph - (rs - bb)) + (h - bb)) + (pl + l);
}

/* x - (h + l) as a pair d + e (TwoSum of x and -h, then the low parts). */
static inline void diff2(double xh, double xl, double h, double l, double *d, double *e)
{
    double s = xh - h, bb = xh - s;
    *d = s;
    *e = ((xh - (s + bb)) + (bb - h)) + (xl - l);
}

/* The samples at exact arc lengths j*step from the start of each of the pieces meeting this window
 * (panels of tp_panels), to the end of the piece or of the window. Piece k covers the window's segments
 * [bounds[k], bounds[k+1]) and starts at the prefix sum shi + slo of bounds[k], except piece 0, which
 * may have begun in an earlier window: it starts at start_hi + start_lo (both on the prefix sums' scale,
 * from h0 + l0 backwards). Its samples are j = next_j[k], next_j[k] + 1, ... while j*step is before its
 * end in this window; next_j[k] is advanced past them, and rem[k] is set to the distance from the last
 * multiple placed so far (j = next_j[k] - 1, or 0) to that end. Writes (segment of the path, t) per
 * sample and returns their count, or -1 (nothing usable) if that would exceed cap. */
int64_t tp_step(const Panels *Pn, int64_t npieces, const int64_t *bounds, double start_hi, double start_lo,
                double step, double atol, int64_t max_iter, int64_t cap, double *next_j, double *rem,
                int64_t *out_seg, double *out_t)
{
    Window W;
    window_init(&W, Pn, atol, max_iter);
    double s[BLK], s_lo[BLK];
    int64_t n = 0;
    int nb = 0;
    for (int64_t k = 0; k < npieces; k++) {
        double ps_hi, ps_lo, end_hi, end_lo, rs, rl;    /* relative to the window start */
        int64_t b0 = bounds[k], b1 = bounds[k + 1];
        diff2(k ? Pn->shi[b0] : start_hi, k ? Pn->slo[b0] : start_lo, Pn->h0, Pn->l0, &ps_hi, &ps_lo);
        diff2(Pn->shi[b1], Pn->slo[b1], Pn->h0, Pn->l0, &end_hi, &end_lo);
        double jj = next_j[k];
        for (;; jj += 1.0) {
            multiple(jj, step, ps_hi, ps_lo, &rs, &rl);
            if (!((rs - end_hi) + (rl - end_lo) < 0.0))
                break;
            if (n + nb >= cap)
                return -1;
            s[nb] = rs; s_lo[nb] = rl;
            if (++nb == BLK) {
                int done = 0;
                while (done < nb)
                    done += locate_block(&W, s + done, s_lo + done, nb - done, out_seg + n + done,
                                         out_t + n + done);
                n += nb;
                nb = 0;
            }
        }
        next_j[k] = jj;
        /* The last multiple: its position again, and the distance to the end (pairs, then rounded). */
        multiple(jj > 0.0 ? jj - 1.0 : 0.0, step, ps_hi, ps_lo, &rs, &rl);
        rem[k] = (end_hi - rs) + (end_lo - rl);
    }
    for (int done = 0; done < nb;)
        done += locate_block(&W, s + done, s_lo + done, nb - done, out_seg + n + done, out_t + n + done);
    return n + nb;
}

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_arckernel",
                                    "C kernel of toolpath.arclength, called through ctypes.", -1, NULL};

PyMODINIT_FUNC PyInit__arckernel(void)
{
    return PyModule_Create(&module);
}
