/* The backward and forward passes of the time-optimal feed profile (toolpath/motion/feed.py).

   The path parameter is the curve's knot parameter σ (paper Eq. 1), the state at grid node k is
   w_k = σ̇², and on every grid interval σ̈ = b is constant, so w is linear in σ there:
   w(τ) = (1 − τ) x + τ y with x = w_k, y = w_{k+1}, b = (y − x) / 2H (H the interval's width in σ).

   The interval's data (interval_data below) are the Bernstein coefficients, in the interval's own
   parameter τ in [0, 1], of the curve's σ-derivatives: C'(σ) quadratic, Q0 Q1 Q2 per axis, and C''(σ)
   linear, P0 P1 per axis. Then for every point of the interval, exactly (not only at the nodes):

     acceleration   ẍᵢ = C''ᵢ w + C'ᵢ b,    a quadratic in τ with Bernstein coefficients
                    g0 = P0 x + Q0 k (y − x),  g1 = (P1 x + P0 y)/2 + Q1 k (y − x),
                    g2 = P1 y + Q2 k (y − x),  k = 1/2H;
     speed²         ẋᵢ² = C'ᵢ² w and |ẋ|² = |C'|² w, of degree 5, with Bernstein coefficients
                    e_j = ((5 − j) r_j x + j r_{j−1} y) / 5 from those r_j of C'ᵢ² (degree 4).

   A polynomial lies within the hull of its Bernstein coefficients (they weigh the nonnegative Bernstein
   basis, which sums to 1), so |g_j| <= amaxᵢ and e_j <= vmaxᵢ² (feed²) for all j make the limits hold
   everywhere in the interval. All of these are linear in (x, y): each interval is a small polygon of
   rows a x + b y <= 1 (normalized by the limit), convex and holding (0, 0).

   Backward pass (controllable sets, as in TOPP-RA): c_N = 0 at an exact stop; c_k = the largest x for
   which some y in [0, c_{k+1}] satisfies interval k's rows — a 2-variable LP, solved by Seidel's
   incremental method. Since (0, 0) and (c_k, y*) are feasible, so is the segment between them: every
   x in [0, c_k] can go on. Forward pass: from x = w_k the largest y <= c_{k+1} that the rows allow
   (the greedy choice, which is time-optimal for the discretized problem).
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

#define TP_FEED_ABI 6
#define MAXDIM 3
#define MAXROWS (6 + 6 * MAXDIM)
/* Inlined into passes() for each dimension: with dim a constant the per-axis loops unroll. */
#define INLINE static inline __attribute__((always_inline))

int64_t tp_feed_abi(void) { return TP_FEED_ABI; }

/* Rows a[j] x + b[j] y <= 1 of one interval; returns their number. inv_a: 1/amax per axis (0: no
   limit), inv_v2: 1/vmax² per axis (0: none), inv_f2: 1/feed². Speed rows first: their first row
   bounds x, and their merge is the tightest bound of x alone. */
INLINE int interval_rows(int dim, const double *P, const double *Q, double H, const double *inv_a,
                         const double *inv_v2, double inv_f2, double *a, double *b)
{
    /* r_j of C'ᵢ² (the product of two quadratics in Bernstein form), per source (axes, feed), merged
       by the coefficient-wise maximum: with x, y >= 0 a row of larger coefficients implies the others.
       (Constant factors are multiplications: a division costs several, and this runs per interval.) */
    static const double A5[5] = {1.0, 0.8, 0.6, 0.4, 0.2}, B5[5] = {0.2, 0.4, 0.6, 0.8, 1.0};
    double R[5], F[5] = {0, 0, 0, 0, 0};
    for (int j = 0; j < 5; j++) R[j] = -INFINITY;
    for (int i = 0; i < dim; i++) {
        double q0 = Q[i], q1 = Q[dim + i], q2 = Q[2 * dim + i];
        double r[5] = {q0 * q0, q0 * q1, (q0 * q2 + 2.0 * q1 * q1) * (1.0 / 3.0), q1 * q2, q2 * q2};
        double s = inv_v2[i];
        for (int j = 0; j < 5; j++) F[j] += r[j];
        if (s > 0)
            for (int j = 0; j < 5; j++) R[j] = r[j] * s > R[j] ? r[j] * s : R[j];
    }
    for (int j = 0; j < 5; j++)
        if (F[j] * inv_f2 > R[j]) R[j] = F[j] * inv_f2;
    /* All 6 + 6 dim rows, a row of zeros (an axis without a limit) or of negative coefficients
       included: they hold for every x, y >= 0, and a fixed count lets the loops over rows unroll. */
    int n = 0;
    a[n] = R[0]; b[n] = 0.0; n++;                              /* e_0 = r_0 x: first (see X) */
    for (int j = 1; j < 5; j++) { a[n] = A5[j] * R[j]; b[n] = B5[j - 1] * R[j - 1]; n++; }
    a[n] = 0.0; b[n] = R[4]; n++;
    double k = 0.5 / H;
    for (int i = 0; i < dim; i++) {
        double s = inv_a[i] > 0 ? inv_a[i] : 0.0;
        double p0 = P[i], p1 = P[dim + i], q0 = Q[i] * k, q1 = Q[dim + i] * k, q2 = Q[2 * dim + i] * k;
        double ga[3] = {(p0 - q0) * s, (0.5 * p1 - q1) * s, -q2 * s};
        double gb[3] = {q0 * s, (0.5 * p0 + q1) * s, (p1 + q2) * s};
        for (int j = 0; j < 3; j++) {
            a[n] = -ga[j]; b[n] = -gb[j]; n++;      /* decelerating side first: the backward */
            a[n] = ga[j]; b[n] = gb[j]; n++;        /* pass is bound by it most often */
        }
    }
    return n;
}

/* c t <= r narrows [lo, hi]. */
INLINE void clip(double *lo, double *hi, double c, double r)
{
    if (c > 0) { double t = r / c; if (t < *hi) *hi = t; }
    else if (c < 0) { double t = r / c; if (t > *lo) *lo = t; }
    else if (r < 0) { *lo = INFINITY; }
}

/* The feasible y of rows at a given x, within [0, Y]: [*ylo, *yhi]. A row divides only when it
   narrows the range (a product decides that first): most rows do not, and a division costs several
   multiplications. */
INLINE void y_range(int n, const double *a, const double *b, double x, double Y, double *ylo, double *yhi)
{
    double lo = 0.0, hi = Y;
    for (int j = 0; j < n; j++) {
        double r = 1.0 - a[j] * x, bj = b[j];
        if (bj > 0) { if (r < hi * bj) hi = r / bj; }
        else if (bj < 0) { if (r < lo * bj) lo = r / bj; }
        else if (r < 0) lo = INFINITY;
    }
    *ylo = lo; *yhi = hi;
}

/* The largest y <= Y the rows allow at a given x (the forward pass's greedy step: only rows with b > 0
   bound y from above; the forward pass keeps w_{k+1} >= 0 itself). */
INLINE double y_max(int n, const double *a, const double *b, double x, double Y)
{
    double hi = Y;
    for (int j = 0; j < n; j++)
        if (b[j] > 0) {
            double r = 1.0 - a[j] * x;
            if (r < hi * b[j]) hi = r / b[j];
        }
    return hi;
}

/* max x over rows and 0 <= x <= X, 0 <= y <= Y by bisection: the fallback where Seidel's line solve
   meets rounding at a degenerate vertex (x = 0 is always feasible). */
static double lp_bisect(int n, const double *a, const double *b, double X, double Y)
{
    double lo = 0.0, hi = X, ylo, yhi;
    y_range(n, a, b, hi, Y, &ylo, &yhi);
    if (ylo <= yhi) return hi;
    for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; it++) {
        double mid = 0.5 * (lo + hi);
        y_range(n, a, b, mid, Y, &ylo, &yhi);
        if (ylo <= yhi) lo = mid; else hi = mid;
    }
    return lo;
}

/* Seidel's incremental LP in 2 variables: maximize x (then y) subject to a[j] x + b[j] y <= 1 and the
   box 0 <= x <= X, 0 <= y <= Y. The optimum of the first j rows is kept; a row it violates holds the
   new optimum on its line, a 1-variable LP over the rows before it. */
static double lp_max_x(int n, const double *a, const double *b, double X, double Y)
{
    double x = X, y = Y;
    for (int j = 0; j < n; j++) {
        if (a[j] * x + b[j] * y <= 1.0 + 1e-13) continue;
        double nn = a[j] * a[j] + b[j] * b[j];
        double px = a[j] / nn, py = b[j] / nn, dx = -b[j], dy = a[j];
        double lo = -INFINITY, hi = INFINITY;
        clip(&lo, &hi, -dx, px);
        clip(&lo, &hi, dx, X - px);
        clip(&lo, &hi, -dy, py);
        clip(&lo, &hi, dy, Y - py);
        for (int i = 0; i < j; i++) clip(&lo, &hi, a[i] * dx + b[i] * dy, 1.0 - a[i] * px - b[i] * py);
        if (!(lo <= hi)) return lp_bisect(n, a, b, X, Y);
        double t = (dx > 0 || (dx == 0 && dy > 0)) ? hi : lo;
        x = px + t * dx;
        y = py + t * dy;
    }
    if (!(x >= 0)) return 0.0;
    return x < X ? x : X;
}

/* The LP's usual answer in one pass over the rows: at y = Y, x = the least bound of the rows with
   a > 0 (capped by X). It is the optimum when that point satisfies every row and the bound that
   binds does not grow as y falls (its b <= 0): x(y) = min over those rows is concave, so it cannot be
   larger at any y < Y. Returns −1 where that does not hold (then Seidel's method decides). */
INLINE double fast_max_x(int n, const double *a, const double *b, double X, double Y)
{
    double x = X, bb = 0.0;
    for (int j = 0; j < n; j++) {
        if (a[j] > 0) {
            double r = 1.0 - b[j] * Y;
            if (r < x * a[j]) { x = r / a[j]; bb = b[j]; }
        }
    }
    if (!(x >= 0) || bb > 0) return -1.0;
    for (int j = 0; j < n; j++)
        if (a[j] <= 0 && a[j] * x + b[j] * Y > 1.0) return -1.0;
    return x;
}

/* C'(σ) and C''(σ) at t of a segment, from its power basis c1, c2, c3 (dim each; C'(t) = c1 + 2 c2 t +
   3 c3 t², C''(t) = 2 c2 + 6 c3 t) and 1/a, its span's inverse: C'(σ) = C'(t)/a and C''(σ) =
   C''(t)/a² (σ = knot + a t, Eq. 1). Consecutive intervals share a node, so the passes evaluate each
   node once (the same operations on the same t: the same values). */
INLINE void node_data(int dim, const double *c1, const double *c2, const double *c3, double ia, double t,
                      double *q, double *p)
{
    for (int i = 0; i < dim; i++) {
        q[i] = (c1[i] + t * (2.0 * c2[i] + 3.0 * c3[i] * t)) * ia;
        p[i] = (2.0 * c2[i] + 6.0 * c3[i] * t) * ia * ia;
    }
}

/* The Bernstein data of an interval of width H in σ from its end nodes' values (node_data): C''(σ)
   linear, P0 P1, and C'(σ) quadratic, Q0 Q1 Q2 with Q1 = Q0 + (H/2) dQ/dσ at the start. */
INLINE void interval_data(int dim, const double *q0, const double *p0, const double *q2, const double *p1,
                          double H, double *P, double *Q)
{
    for (int i = 0; i < dim; i++) {
        Q[i] = q0[i]; Q[dim + i] = q0[i] + 0.5 * H * p0[i]; Q[2 * dim + i] = q2[i];
        P[i] = p0[i]; P[dim + i] = p1[i];
    }
}

/* The intervals of segment i in order, into t0[], t1[] (returns their number): where a piece starts
   (first), G + 1 intervals halving toward it (edges e[r]/K: e[0] = 0 < e[1] < … < e[G + 1] = 1) in place of
   the first uniform one; the uniform ones j/K … (j + 1)/K; where a piece ends (last), the mirror image.
   feed.py's _Grid lists the same intervals. */
static int segment_intervals(int64_t K, int64_t G, const double *e, int first, int last, double *t0,
                             double *t1)
{
    int n = 0;
    double k = (double)K;
    if (first)
        for (int64_t r = 0; r <= G; r++) { t0[n] = e[r] / k; t1[n] = e[r + 1] / k; n++; }
    for (int64_t j = first ? 1 : 0; j < K - (last ? 1 : 0); j++) {
        t0[n] = (double)j / k; t1[n] = (double)(j + 1) / k; n++;
    }
    if (last)
        for (int64_t r = G; r >= 0; r--) { t0[n] = 1.0 - e[r + 1] / k; t1[n] = 1.0 - e[r] / k; n++; }
    return n;
}

#define MAXSEG 1024        /* intervals of one segment at most: K[i] + 2G + 2 */

/* Both passes over one part of dimension dim <= 3 with m segments: their power bases coef (4 × m × dim,
   C-contiguous; c0 unused) and spans (m); K[i] uniform intervals on segment i, G graded ones at
   every exact stop with edges e (G + 2, in units of 1/K[i]); pflags[i] bit 1: a piece starts at segment i (an exact stop: the
   part's start and every break), bit 2: a piece ends there. n: the number of intervals (the sum over
   the segments). Out: w (n + 1) the chosen σ̇² at the nodes, dt (n) the intervals' durations,
   2H/(√w_k + √w_{k+1}), c (n + 1) the backward bounds, reach (n) scratch. Returns 0, or −1 for
   arguments out of range.
   Rows are rebuilt in the forward pass: storing them would take 48 doubles per interval, and building
   them costs less than reading that back. */
INLINE int64_t passes(int64_t n, int64_t m, const int dim, const double *coef, const double *span,
                      const int64_t *K, int64_t G, const double *e, const uint8_t *pflags,
                      const double *inv_a, const double *inv_v2, double inv_f2, double *w, double *dt,
                      double *c, uint8_t *reach)
{
    double a[MAXROWS], b[MAXROWS], P[2 * MAXDIM], Q[3 * MAXDIM], t0[MAXSEG], t1[MAXSEG];
    double qs[MAXDIM] = {0}, ps[MAXDIM] = {0}, qe[MAXDIM] = {0}, pe[MAXDIM] = {0};   /* an interval's ends */
    const double *C1 = coef + m * dim, *C2 = coef + 2 * m * dim, *C3 = coef + 3 * m * dim;
    int64_t k = n;
    c[n] = 0.0;
    for (int64_t i = m - 1; i >= 0; i--) {
        int first = pflags[i] & 1;
        int cnt = segment_intervals(K[i], G, e, first, pflags[i] & 2, t0, t1);
        double ia = 1.0 / span[i];
        int have = 0;                                  /* qs, ps hold the node t0[q + 1] */
        for (int q = cnt - 1; q >= 0; q--) {
            k--;
            if (k < 0) return -1;
            reach[k] = 0;
            if (q == 0 && first) { c[k] = 0.0; continue; }            /* an exact stop */
            double H = span[i] * (t1[q] - t0[q]);
            /* the end node is the start of the interval after (evaluated just before) when it is the
               same t: not always, (K − 1)/K and 1 − 1/K may differ in the last bit */
            if (q + 1 < cnt && have && t1[q] == t0[q + 1])
                for (int j = 0; j < dim; j++) { qe[j] = qs[j]; pe[j] = ps[j]; }
            else node_data(dim, C1 + i * dim, C2 + i * dim, C3 + i * dim, ia, t1[q], qe, pe);
            node_data(dim, C1 + i * dim, C2 + i * dim, C3 + i * dim, ia, t0[q], qs, ps);
            have = 1;
            interval_data(dim, qs, ps, qe, pe, H, P, Q);
            const int r = 6 + 6 * dim;                 /* interval_rows' count, a constant */
            interval_rows(dim, P, Q, H, inv_a, inv_v2, inv_f2, a, b);
            double X = a[0] > 0 ? 1.0 / a[0] : INFINITY;     /* e_0 = r_0 x <= 1: the speed at node k */
            double x = fast_max_x(r, a, b, X, c[k + 1]);
            /* reach[k]: from x = c_k the rows allow y = c_{k+1} (the fast answer says so), so the
               forward pass, arriving at c_k, goes on to c_{k+1} without building the rows again. */
            reach[k] = x >= 0;
            c[k] = x >= 0 ? x : lp_max_x(r, a, b, X, c[k + 1]);
        }
    }
    if (k != 0) return -1;
    w[0] = 0.0;
    double sq = 0.0;                                     /* √w_k, carried to the next interval */
    for (int64_t i = 0; i < m; i++) {
        int cnt = segment_intervals(K[i], G, e, pflags[i] & 1, pflags[i] & 2, t0, t1);
        int stop_after = i + 1 == m || (pflags[i + 1] & 1);
        double ia = 1.0 / span[i];
        int built = -2;                               /* the interval whose end node qe, pe hold */
        for (int q = 0; q < cnt; q++, k++) {
            double H = span[i] * (t1[q] - t0[q]);
            if (q == cnt - 1 && stop_after) w[k + 1] = 0.0;
            else if (reach[k] && w[k] == c[k]) w[k + 1] = c[k + 1];
            else {
                if (built == q - 1 && t0[q] == t1[q - 1])
                    for (int j = 0; j < dim; j++) { qs[j] = qe[j]; ps[j] = pe[j]; }
                else node_data(dim, C1 + i * dim, C2 + i * dim, C3 + i * dim, ia, t0[q], qs, ps);
                node_data(dim, C1 + i * dim, C2 + i * dim, C3 + i * dim, ia, t1[q], qe, pe);
                built = q;
                interval_data(dim, qs, ps, qe, pe, H, P, Q);
                const int r = 6 + 6 * dim;                 /* interval_rows' count, a constant */
                interval_rows(dim, P, Q, H, inv_a, inv_v2, inv_f2, a, b);
                double yhi = y_max(r, a, b, w[k], c[k + 1]);
                w[k + 1] = yhi > 0 ? yhi : 0.0;
            }
            double sq1 = sqrt(w[k + 1]);
            dt[k] = 2.0 * H / (sq + sq1);
            sq = sq1;
        }
    }
    return 0;
}

int64_t tp_feed_passes(int64_t n, int64_t m, int64_t dim, const double *coef, const double *span,
                       const int64_t *K, int64_t G, const double *e, const uint8_t *pflags,
                       const double *inv_a, const double *inv_v2, double inv_f2, double *w, double *dt,
                       double *c, uint8_t *reach)
{
    if (dim < 1 || dim > MAXDIM || G < 0) return -1;
    for (int64_t i = 0; i < m; i++)
        if (K[i] < 2 || K[i] + 2 * G + 2 > MAXSEG) return -1;
    switch (dim) {
    case 1: return passes(n, m, 1, coef, span, K, G, e, pflags, inv_a, inv_v2, inv_f2, w, dt, c, reach);
    case 2: return passes(n, m, 2, coef, span, K, G, e, pflags, inv_a, inv_v2, inv_f2, w, dt, c, reach);
    default: return passes(n, m, 3, coef, span, K, G, e, pflags, inv_a, inv_v2, inv_f2, w, dt, c, reach);
    }
}

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_feedkernel",
                                    "C passes of toolpath.motion.feed, called through ctypes.", -1, NULL};

PyMODINIT_FUNC PyInit__feedkernel(void)
{
    return PyModule_Create(&module);
}
