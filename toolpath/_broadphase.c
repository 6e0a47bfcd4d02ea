/* Compiled broad phase of toolpath.certify: every pair of axis-aligned boxes that meet, by a hierarchical
 * grid (the numpy form is the sort-and-sweep with a k-d tree fallback in certify.py). Called through
 * ctypes; built as an extension module only so that setuptools compiles it at install time.
 *
 * The grid. Cell sizes h_L = h0 * 2^L, cells cell_L(x) = floor((x - origin) / h_L) per axis. A box goes
 * to the lowest level L whose cells are wider than its largest extent, and is stored under every cell
 * it overlaps there (at most 2 per axis), in one hash table for all levels; an entry keeps its level
 * and cell, so that boxes of other cells sharing a bucket are skipped. The low 3 bits of the cell
 * coordinates pick the low bits of the bucket, so the cells of an 8^d block have neighbouring buckets
 * and entries: consecutive segments of a path look them up from cache.
 *
 * Completeness and uniqueness. Let boxes i and j meet, j at level L >= level(i). Their intersection's
 * low corner x = max(lo_i, lo_j) lies in both, and cell_L is monotone (rounding included), so the cell
 * cell_L(x) is overlapped by both: j is stored under it and i, looking at every level L >= level(i) and
 * every cell it overlaps there, looks at it. The pair is reported only from that cell, so once per
 * query; and only from the box of lower level, at equal levels only from the lower index. With an
 * active set the table holds the active boxes only, each at every level from its own up, and every box
 * asks it: a pair is then reported at the higher of the two own levels (where both are stored under
 * that cell), between two active boxes from the lower index. No tolerance is involved. Boxes with a non-finite coordinate (single
 * precision overflow) or an inverted axis (never made by the caller) are tested against every box.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#define MAXDIM 3
#define LEVELS 63
#define DELTA 1e-6                /* level slack: a box spans at most 2 cells per axis of its level */
#define QMAX 1e8                 /* cells per axis at most: int32 cells, exact quotients to 1e-8 */

int64_t bp_abi(void)
{
    return 1;
}

typedef struct {
    int64_t n, cap;
    int64_t *p;
    int failed;
} Pairs;

static void push(Pairs *out, int64_t i, int64_t j)
{
    if (out->n == out->cap) {
        int64_t cap = 2 * out->cap + 4096;
        int64_t *p = realloc(out->p, (size_t)cap * 2 * sizeof(int64_t));
        if (!p) {
            out->failed = 1;
            return;
        }
        out->p = p;
        out->cap = cap;
    }
    out->p[2 * out->n] = i < j ? i : j;
    out->p[2 * out->n + 1] = i < j ? j : i;
    out->n++;
}

typedef struct {
    const float *lo, *hi;
    int64_t m, dim;
    double origin[MAXDIM], inv[LEVELS];
    int8_t *level;                   /* per box; -1: a non-finite coordinate, or lo > hi */
    int top;                         /* the highest level of a box */
} Geometry;

/* A box as the table keeps it: next to its bucket's other boxes, so that a bucket is read in one sweep. */
typedef struct {
    float lo[MAXDIM], hi[MAXDIM];
    int32_t c[MAXDIM];               /* the cell it is stored under (one of its cells at that level) */
    int16_t level;                   /* the level it is stored at */
    int16_t own;                     /* the box's own level (lower in a table of active boxes) */
    int64_t i;
} Entry;

typedef struct {
    uint64_t mask;                   /* buckets - 1 */
    int64_t *start;                  /* mask + 2 */
    Entry *entries;                  /* the boxes, bucket by bucket */
    uint64_t present;                /* bit L: the table holds a box of level L */
    uint64_t owns;                   /* bit L: the table holds a box whose own level is L */
} Table;

static inline int64_t cell(double x, double origin, double inv)
{
    double q = (x - origin) * inv;         /* in [0, QMAX] for a low end, a little more for a high one */
    int64_t c = (int64_t)q;                /* floor without a call into libm (no SSE4.1 by default) */
    return c - (q < (double)c);
}

static inline uint64_t spread3(uint64_t x)     /* the low 3 bits of x at bits 0, 3, 6 */
{
    return (x & 1) | (x & 2) << 2 | (x & 4) << 4;
}

static inline uint64_t bucket_of(int level, const int64_t *c, int64_t dim, uint64_t mask)
{
    uint64_t h = (uint64_t)level * 0x9E3779B97F4A7C15ull, near = 0;
    for (int64_t k = 0; k < dim; k++) {
        h ^= ((uint64_t)c[k] >> 3) + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
        h *= 0xBF58476D1CE4E5B9ull;
        near |= spread3((uint64_t)c[k]) << k;
    }
    h ^= h >> 31;
    if (mask >> (3 * dim + 6) == 0)        /* a small table (the active boxes): no room for blocks */
        return (h ^ near) & mask;
    return ((h << (3 * dim)) | near) & mask;
}

static inline int boxes_meet(const float *li, const float *hi_, const float *lj, const float *hj, int64_t dim)
{
    for (int64_t k = 0; k < dim; k++)
        if (!(li[k] <= hj[k] && lj[k] <= hi_[k]))
            return 0;
    return 1;
}

/* Levels and cell sizes: h0 is the mean extent, made at least range / QMAX. Returns 0 on success. */
static int geometry(Geometry *G, const float *lo, const float *hi, int64_t m, int64_t dim)
{
    G->lo = lo; G->hi = hi; G->m = m; G->dim = dim; G->top = 0;
    G->level = malloc((size_t)(m > 0 ? m : 1));
    if (!G->level)
        return -1;
    double mn[MAXDIM], mx[MAXDIM], sum = 0.0;
    int64_t finite = 0;
    for (int64_t k = 0; k < dim; k++) {
        mn[k] = INFINITY;
        mx[k] = -INFINITY;
    }
    for (int64_t i = 0; i < m; i++) {
        double e = 0.0;
        int ok = 1;
        for (int64_t k = 0; k < dim; k++) {
            double a = lo[i * dim + k], b = hi[i * dim + k];
            ok &= isfinite(a) && isfinite(b) && a <= b;
            e = b - a > e ? b - a : e;
        }
        G->level[i] = ok ? 0 : -1;
        if (!ok)
            continue;
        finite++;
        sum += e;
        for (int64_t k = 0; k < dim; k++) {
            double a = lo[i * dim + k], b = hi[i * dim + k];
            mn[k] = a < mn[k] ? a : mn[k];
            mx[k] = b > mx[k] ? b : mx[k];
        }
    }
    double range = 0.0;
    for (int64_t k = 0; k < dim; k++) {
        G->origin[k] = finite ? mn[k] : 0.0;
        if (finite && mx[k] - mn[k] > range)
            range = mx[k] - mn[k];
    }
    double h0 = finite ? sum / (double)finite : 1.0;
    if (h0 < range / QMAX)
        h0 = range / QMAX;
    if (!(h0 > 0.0))
        h0 = range > 0.0 ? range / QMAX : 1.0;
    for (int L = 0; L < LEVELS; L++)
        G->inv[L] = 1.0 / ldexp(h0, L);
    for (int64_t i = 0; i < m; i++) {
        if (G->level[i] < 0)
            continue;
        double e = 0.0;
        for (int64_t k = 0; k < dim; k++) {
            double d = (double)hi[i * dim + k] - (double)lo[i * dim + k];
            e = d > e ? d : e;
        }
        int L = 0;
        while (L < LEVELS - 1 && e > ldexp(h0, L) * (1.0 - DELTA))
            L++;
        G->level[i] = (int8_t)L;     /* e <= range <= h0 * QMAX < h0 * 2^27: always within LEVELS */
        G->top = L > G->top ? L : G->top;
    }
    return 0;
}

static void table_free(Table *T)
{
    free(T->start);
    free(T->entries);
    T->start = NULL;
    T->entries = NULL;
}

/* The range of cells box i overlaps at level L; returns how many cells. */
static inline int64_t cell_range(const Geometry *G, int64_t i, int L, int64_t *lo_c, int64_t *hi_c)
{
    int64_t n = 1;
    for (int64_t k = 0; k < G->dim; k++) {
        lo_c[k] = cell(G->lo[i * G->dim + k], G->origin[k], G->inv[L]);
        hi_c[k] = cell(G->hi[i * G->dim + k], G->origin[k], G->inv[L]);
        n *= hi_c[k] - lo_c[k] + 1;
    }
    return n;
}

/* The next cell c of the range [lo_c, hi_c], odometer style; 0 after the last. */
static inline int next_cell(int64_t *c, const int64_t *lo_c, const int64_t *hi_c, int64_t dim)
{
    int64_t k = 0;
    while (k < dim && c[k] == hi_c[k]) {
        c[k] = lo_c[k];
        k++;
    }
    if (k == dim)
        return 0;
    c[k]++;
    return 1;
}

/* The boxes ids[0..k) (all m when ids is NULL; finite ones only), each under every cell it overlaps at
 * its level (and, when `every`, at every level above it), in a table of at least twice as many buckets as
 * entries. Returns 0 on success. */
static int table_build(Table *T, const Geometry *G, const int64_t *ids, int64_t k, int every)
{
    int64_t dim = G->dim, lo_c[MAXDIM], hi_c[MAXDIM], c[MAXDIM], n = 0;
    for (int64_t q = 0; q < k; q++) {
        int64_t i = ids ? ids[q] : q;
        for (int L = G->level[i]; L >= 0 && L <= (every ? G->top : G->level[i]); L++)
            n += cell_range(G, i, L, lo_c, hi_c);
    }
    uint64_t buckets = 1;
    while (buckets < 2 * (uint64_t)n)
        buckets <<= 1;
    T->mask = buckets - 1;
    T->present = T->owns = 0;
    T->start = calloc(buckets + 2, sizeof(int64_t));
    T->entries = malloc((size_t)(n > 0 ? n : 1) * sizeof(Entry));
    if (!T->start || !T->entries) {
        table_free(T);
        return -1;
    }
    for (int pass = 0; pass < 2; pass++) {      /* count per bucket, then fill */
        for (int64_t q = 0; q < k; q++)
          for (int L = ids ? G->level[ids[q]] : G->level[q]; L >= 0; L++) {
            int64_t i = ids ? ids[q] : q;
            if (L > (every ? G->top : G->level[i]))
                break;
            T->present |= 1ull << L;
            T->owns |= 1ull << G->level[i];
            cell_range(G, i, L, lo_c, hi_c);
            for (int64_t d = 0; d < dim; d++)
                c[d] = lo_c[d];
            do {
                uint64_t u = bucket_of(L, c, dim, T->mask);
                if (pass == 0) {
                    T->start[u + 2]++;
                    continue;
                }
                Entry *e = T->entries + T->start[u + 1]++;   /* start[u + 1] runs through bucket u */
                for (int64_t d = 0; d < MAXDIM; d++) {
                    e->lo[d] = d < dim ? G->lo[i * dim + d] : 0.0f;
                    e->hi[d] = d < dim ? G->hi[i * dim + d] : 0.0f;
                    e->c[d] = d < dim ? (int32_t)c[d] : 0;
                }
                e->level = (int16_t)L;
                e->own = (int16_t)G->level[i];
                e->i = i;
            } while (next_cell(c, lo_c, hi_c, dim));
        }
        if (pass == 0)
            for (uint64_t u = 2; u < buckets + 2; u++)
                T->start[u] += T->start[u - 1];
    }
    return 0;
}

/* Pairs of box i with the boxes of table T at levels from..: only entries of that level and of the very
 * cell looked at (a bucket may hold others), only where that cell holds the low corner of the
 * intersection, and what `rule` admits. HIGHER_INDEX (a table of every box at its own level): at i's
 * own level only boxes of higher index. ACTIVE (a table of the active boxes at every level from their
 * own up): only at the higher of the two boxes' own levels, and between two active boxes only from the
 * lower index. */
enum { HIGHER_INDEX, ACTIVE };

static void query(const Geometry *G, const Table *T, int64_t i, int from, int rule, const uint8_t *active,
                  Pairs *out)
{
    int64_t dim = G->dim, lo_c[MAXDIM], hi_c[MAXDIM], c[MAXDIM];
    const float *li = G->lo + i * dim, *hi = G->hi + i * dim;
    int own = G->level[i];
    /* ACTIVE reports at the higher own level only: above i's own level, only where an active box has
     * its own level (the others' entries there are never reported from i). */
    uint64_t levels = rule == ACTIVE ? T->present & ((T->owns & ~((2ull << own) - 1)) | 1ull << own)
                                     : T->present;
    for (int L = from; L < LEVELS; L++) {
        if (!(levels >> L))
            break;
        if (!(levels >> L & 1))
            continue;
        cell_range(G, i, L, lo_c, hi_c);
        for (int64_t k = 0; k < dim; k++)
            c[k] = lo_c[k];
        do {
            uint64_t u = bucket_of(L, c, dim, T->mask);
            for (const Entry *e = T->entries + T->start[u], *end = T->entries + T->start[u + 1]; e < end; e++) {
                if (e->level != L || e->i == i)
                    continue;
                int same = 1;
                for (int64_t k = 0; k < dim; k++)
                    same &= e->c[k] == c[k];
                if (!same || !boxes_meet(li, hi, e->lo, e->hi, dim))
                    continue;
                for (int64_t k = 0; k < dim; k++) {
                    float x = li[k] > e->lo[k] ? li[k] : e->lo[k];
                    same &= cell(x, G->origin[k], G->inv[L]) == c[k];
                }
                int64_t j = e->i;
                if (!same)
                    continue;
                if (rule == HIGHER_INDEX && L == own && j < i)
                    continue;
                if (rule == ACTIVE && (L != (own > e->own ? own : e->own) || (active[i] && j < i)))
                    continue;
                push(out, i, j);
            }
        } while (next_cell(c, lo_c, hi_c, dim));
    }
}

/* Every pair i < j of the m boxes [lo, hi] (m x dim floats) that meet in every axis, closed intervals;
 * with `active` (m flags, or NULL) only the pairs with an active box; up to `brute` active boxes are
 * tested against every box instead (no grid to build). *out receives a malloc'ed array
 * of (i, j) rows, to be released with bp_free. Returns the number of pairs, or -1 when out of memory. */
int64_t bp_pairs(const float *lo, const float *hi, int64_t m, int64_t dim, const uint8_t *active,
                 int64_t brute, int64_t **out)
{
    Geometry G;
    Pairs P = {0, 0, NULL, 0};
    Table all = {0}, act = {0};
    int64_t *ids = NULL;
    *out = NULL;
    if (dim < 1 || dim > MAXDIM)
        return -1;
    int64_t few = 0;
    for (int64_t i = 0; active && i < m && few <= brute; i++)
        few += active[i] != 0;
    if (active && few <= brute) {              /* a few active boxes against all: cheaper than a grid */
        for (int64_t i = 0; i < m && !P.failed; i++) {
            if (!active[i])
                continue;
            for (int64_t j = 0; j < m; j++)
                if (j != i && !(active[j] && j < i)
                    && boxes_meet(lo + i * dim, hi + i * dim, lo + j * dim, hi + j * dim, dim))
                    push(&P, i, j);
        }
        *out = P.p;
        return P.failed ? (free(P.p), *out = NULL, -1) : P.n;
    }
    if (geometry(&G, lo, hi, m, dim) != 0)
        return -1;
    int failed = 0;
    if (active) {                              /* the active boxes at every level: each box asks them */
        int64_t k = 0;
        ids = malloc((size_t)(m > 0 ? m : 1) * sizeof(int64_t));
        failed = !ids;
        for (int64_t i = 0; !failed && i < m; i++)
            if (active[i])
                ids[k++] = i;
        failed = failed || table_build(&act, &G, ids, k, 1) != 0;
    } else {
        failed = table_build(&all, &G, NULL, m, 0) != 0;
    }
    for (int64_t i = 0; !failed && i < m; i++) {
        int L = G.level[i];
        if (L < 0) {                           /* against every box; a pair of two such boxes once */
            for (int64_t j = 0; j < m; j++)
                if (j != i && !(G.level[j] < 0 && j < i) && (!active || active[i] || active[j])
                    && boxes_meet(lo + i * dim, hi + i * dim, lo + j * dim, hi + j * dim, dim))
                    push(&P, i, j);
        } else if (!active) {
            query(&G, &all, i, L, HIGHER_INDEX, NULL, &P);
        } else {
            query(&G, &act, i, L, ACTIVE, active, &P);
        }
        failed = P.failed;
    }
    free(ids);
    table_free(&all);
    table_free(&act);
    free(G.level);
    if (failed) {
        free(P.p);
        return -1;
    }
    *out = P.p;
    return P.n;
}

void bp_free(int64_t *p)
{
    free(p);
}

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_broadphase",
                                    "C broad phase of toolpath.certify, called through ctypes.", -1, NULL};

PyMODINIT_FUNC PyInit__broadphase(void)
{
    return PyModule_Create(&module);
}
