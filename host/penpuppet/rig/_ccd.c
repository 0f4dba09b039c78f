/*
 * Forward kinematics and the paper's multi-constraint CCD inverse kinematics
 * (Yu & Wang 2010, section 1.2) for a 2D joint tree.
 *
 * The Python side (ik.py) owns the rig, the names and the validation; this file
 * only does the arithmetic, on flat arrays indexed by joint:
 *   parent[j]  parent joint of j, -1 for the root
 *   order[]    topological order, order[0] is the root
 *   length[j]  length of the link parent[j] -> j
 *   angle[j]   rotation of that link relative to its parent link (the root's
 *              entry is the character's world orientation)
 *
 * One CCD iteration ("sweep") visits every adjustable joint children-first. At
 * joint j it rotates the link into j about its pivot (the parent joint) by the
 * angle that best maps the effectors below j onto their goals, formula (2):
 *   phi = atan2(sum P_k x G_k, sum P_k . G_k)
 * which is the exact least-squares rotation, so the summed squared error never
 * grows. Steps at joints that are not ancestors of each other touch disjoint
 * effectors and pivots, so visiting them in reverse topological order is the
 * paper's order (each sub-chain tip to base, then the shared parent link).
 *
 * Rotations are kept as unit complex numbers (cos, sin) so that a step costs no
 * trigonometry; only limited joints track their angle exactly every step.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h> /* PyObject, buffers, argument parsing */
#include <math.h>   /* atan2, cos, sin, sqrt, hypot */
#include <stdlib.h> /* malloc, free */
#include <string.h> /* memcpy, memset */

#define NUDGE_RAD 0.15    /* bend given to a stalled straight chain */
#define MAX_NUDGES 2      /* nudges per solve before accepting the best reach */
#define STALL_REL 1e-12   /* relative error decrease that counts as no progress */
#define INNER_PASSES 8    /* passes over one segment per iteration, at most */
#define INNER_GAIN 0.01   /* a pass must cut a segment's error by this share to go on */
#define SLOW_RATE 0.5     /* a sweep keeping more than this share of the error is slow */
#define DLS_TRIES 4       /* damping increases per least-squares step before giving up */
#define DLS_MAX_STEP 0.5  /* radians: the largest joint change of one least-squares step */
#define POLISH_STEPS 60   /* projected least-squares steps after CCD stalls short of the goal */
#define RESTARTS 16       /* fresh starts tried when a goal that may be reachable is missed */
#define RESTART_ITER 60   /* CCD iterations of one fresh start */
#define RELAX_FROM 0.35   /* radians: a solve that moved a joint this far relaxes toward the start */
#define RELAX_STEPS 40    /* null-space steps toward the start pose, at most */
#define AT_LIMIT 1e-9     /* radians: this close to a limit, a joint counts as resting on it */

typedef struct {
    PyObject_HEAD
    int n;
    int root;
    int *parent;
    int *order;
    double *length;
    double *lo, *hi;
    unsigned char *limited;
    /* scratch, one entry per joint */
    double *px, *py;         /* world positions */
    double *dc, *ds;         /* world link directions */
    double *rc, *rs;         /* relative rotations */
    double *c0, *s0;         /* relative rotations at the start of a solve */
    double *best_a, *best_rc, *best_rs;
    double *keep_a, *keep_rc, *keep_rs; /* the best of several starts */
    double *a0;              /* angles at the start of a solve (limited joints clamped) */
    unsigned char *frozen;   /* per adjustable joint: held at its limit in a least-squares step */
    unsigned long long rng;  /* the fresh starts' generator, seeded the same for every solve */
    int *mark;               /* per joint flags, see MARK_* */
    int *first, *count;      /* CSR of the active effectors below each joint */
    int *members;            /* capacity n * depth */
    int *adj;                /* adjustable joints, children first */
    int *seg_bottom, *seg_top; /* segments: chains of joints with the same effectors below */
    int *seg_of;             /* segment a joint was assigned to, or -1 */
    int *stack;              /* scratch for walking a segment top-down */
    int depth;
    /* damped least squares scratch, grown on demand */
    double *jac, *gram, *delta, *trial;
    size_t jac_cap, gram_cap;
    /* scratch, one entry per effector (capacity n) */
    double *ex, *ey, *gx, *gy;
    int *active;             /* indices into the caller's effector list */
} Solver;

enum { MARK_MOVED_PATH = 1, MARK_ADJUSTABLE = 2 };

/* ---------------------------------------------------------------- helpers */

static void *
alloc_or_fail(size_t count, size_t size, int *failed)
{
    void *p = calloc(count ? count : 1, size);
    if (!p) *failed = 1;
    return p;
}

static int
get_buffer(PyObject *obj, Py_buffer *view, int writable, size_t itemsize,
           Py_ssize_t expected, const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if ((size_t)view->itemsize != itemsize
        || (expected >= 0 && view->len != expected * (Py_ssize_t)itemsize)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of %zu bytes",
                     what, expected, itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static void
release(Py_buffer *views, int count)
{
    for (int i = 0; i < count; i++) PyBuffer_Release(&views[i]);
}

/* Gets count buffers; on failure releases the ones already taken. */
static int
get_buffers(PyObject **objs, Py_buffer *views, const int *writable, const size_t *itemsize,
            const Py_ssize_t *expected, const char **what, int count)
{
    for (int i = 0; i < count; i++)
        if (get_buffer(objs[i], &views[i], writable[i], itemsize[i], expected[i], what[i]) < 0) {
            release(views, i);
            return -1;
        }
    return 0;
}

/* Joint j's world direction and position from its parent's and its own rotation. */
static void
place(Solver *S, int j)
{
    int p = S->parent[j];
    double c = S->dc[p] * S->rc[j] - S->ds[p] * S->rs[j];
    double s = S->ds[p] * S->rc[j] + S->dc[p] * S->rs[j];
    S->dc[j] = c;
    S->ds[j] = s;
    S->px[j] = S->px[p] + S->length[j] * c;
    S->py[j] = S->py[p] + S->length[j] * s;
}

static void
forward(Solver *S, double rx, double ry)
{
    int r = S->root;
    S->dc[r] = S->rc[r];
    S->ds[r] = S->rs[r];
    S->px[r] = rx;
    S->py[r] = ry;
    for (int i = 1; i < S->n; i++) place(S, S->order[i]);
}

static double
clamp(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

static void
set_rotation(Solver *S, int j, double a)
{
    S->rc[j] = cos(a);
    S->rs[j] = sin(a);
}

/* ---------------------------------------------------------------- type */

static void
Solver_dealloc(Solver *S)
{
    void *blocks[] = {S->parent, S->order, S->length, S->lo, S->hi, S->limited,
                      S->px, S->py, S->dc, S->ds, S->rc, S->rs, S->c0, S->s0,
                      S->best_a, S->best_rc, S->best_rs, S->keep_a, S->keep_rc,
                      S->keep_rs, S->a0, S->frozen, S->mark, S->first,
                      S->count, S->members, S->adj, S->seg_bottom, S->seg_top,
                      S->seg_of, S->stack, S->ex, S->ey, S->gx, S->gy, S->active,
                      S->jac, S->gram, S->delta, S->trial};
    for (size_t i = 0; i < sizeof blocks / sizeof blocks[0]; i++) free(blocks[i]);
    Py_TYPE(S)->tp_free((PyObject *)S);
}

static int
Solver_init(Solver *S, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"parent", "order", "length", "lo", "hi", "limited", NULL};
    PyObject *o_parent, *o_order, *o_length, *o_lo, *o_hi, *o_limited;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOOO", kwlist, &o_parent, &o_order,
                                     &o_length, &o_lo, &o_hi, &o_limited))
        return -1;
    if (S->parent) {
        PyErr_SetString(PyExc_RuntimeError, "Solver is already initialised");
        return -1;
    }
    Py_buffer b_parent;
    if (get_buffer(o_parent, &b_parent, 0, sizeof(int), -1, "parent") < 0) return -1;
    int n = (int)(b_parent.len / (Py_ssize_t)sizeof(int));
    /* order, length, lo, hi, limited */
    Py_buffer v[5];
    PyObject *objs[5] = {o_order, o_length, o_lo, o_hi, o_limited};
    const int writable[5] = {0, 0, 0, 0, 0};
    const size_t itemsize[5] = {sizeof(int), sizeof(double), sizeof(double), sizeof(double), 1};
    const Py_ssize_t expected[5] = {n, n, n, n, n};
    const char *what[5] = {"order", "length", "lo", "hi", "limited"};
    if (get_buffers(objs, v, writable, itemsize, expected, what, 5) < 0) {
        PyBuffer_Release(&b_parent);
        return -1;
    }
    const int *parent = b_parent.buf, *order = v[0].buf;
    int ok = n > 0 && order[0] >= 0 && order[0] < n && parent[order[0]] == -1;
    /* every joint appears once, after its parent */
    int *seen = calloc((size_t)n + 1, sizeof(int));
    int *depth = calloc((size_t)n + 1, sizeof(int));
    int maxdepth = 1;
    if (!seen || !depth) ok = 0;
    for (int i = 0; ok && i < n; i++) {
        int j = order[i];
        if (j < 0 || j >= n || seen[j]) { ok = 0; break; }
        if (i > 0) {
            int p = parent[j];
            if (p < 0 || p >= n || !seen[p]) { ok = 0; break; }
            depth[j] = depth[p] + 1;
            if (depth[j] > maxdepth) maxdepth = depth[j];
        }
        seen[j] = 1;
    }
    free(seen);
    free(depth);
    int failed = 0;
    if (ok) {
        size_t N = (size_t)n;
        S->n = n;
        S->root = order[0];
        S->depth = maxdepth;
        S->parent = alloc_or_fail(N, sizeof(int), &failed);
        S->order = alloc_or_fail(N, sizeof(int), &failed);
        S->length = alloc_or_fail(N, sizeof(double), &failed);
        S->lo = alloc_or_fail(N, sizeof(double), &failed);
        S->hi = alloc_or_fail(N, sizeof(double), &failed);
        S->limited = alloc_or_fail(N, 1, &failed);
        double **scratch[] = {&S->px, &S->py, &S->dc, &S->ds, &S->rc, &S->rs, &S->c0,
                              &S->s0, &S->best_a, &S->best_rc, &S->best_rs, &S->keep_a,
                              &S->keep_rc, &S->keep_rs, &S->a0, &S->ex, &S->ey, &S->gx,
                              &S->gy};
        S->frozen = alloc_or_fail(N, 1, &failed);
        for (size_t i = 0; i < sizeof scratch / sizeof scratch[0]; i++)
            *scratch[i] = alloc_or_fail(N, sizeof(double), &failed);
        S->mark = alloc_or_fail(N, sizeof(int), &failed);
        S->first = alloc_or_fail(N, sizeof(int), &failed);
        S->count = alloc_or_fail(N, sizeof(int), &failed);
        S->adj = alloc_or_fail(N, sizeof(int), &failed);
        S->seg_bottom = alloc_or_fail(N, sizeof(int), &failed);
        S->seg_top = alloc_or_fail(N, sizeof(int), &failed);
        S->seg_of = alloc_or_fail(N, sizeof(int), &failed);
        S->stack = alloc_or_fail(N, sizeof(int), &failed);
        S->delta = alloc_or_fail(N, sizeof(double), &failed);
        S->trial = alloc_or_fail(3 * N, sizeof(double), &failed);
        S->active = alloc_or_fail(N, sizeof(int), &failed);
        S->members = alloc_or_fail(N * (size_t)maxdepth, sizeof(int), &failed);
        if (!failed) {
            memcpy(S->parent, parent, N * sizeof(int));
            memcpy(S->order, order, N * sizeof(int));
            memcpy(S->length, v[1].buf, N * sizeof(double));
            memcpy(S->lo, v[2].buf, N * sizeof(double));
            memcpy(S->hi, v[3].buf, N * sizeof(double));
            memcpy(S->limited, v[4].buf, N);
        }
    }
    PyBuffer_Release(&b_parent);
    release(v, 5);
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "parent/order do not describe a tree");
        return -1;
    }
    if (failed) {
        PyErr_NoMemory();
        return -1;
    }
    return 0;
}

/* ---------------------------------------------------------------- FK */

PyDoc_STRVAR(forward_doc,
"forward(angles, root_x, root_y, out)\n--\n\n"
"World positions of every joint: out[2j], out[2j+1] for joint j.");

static PyObject *
Solver_forward(Solver *S, PyObject *args)
{
    PyObject *o_angles, *o_out;
    double rx, ry;
    if (!PyArg_ParseTuple(args, "OddO", &o_angles, &rx, &ry, &o_out)) return NULL;
    Py_buffer v[2];
    PyObject *objs[2] = {o_angles, o_out};
    const int writable[2] = {0, 1};
    const size_t itemsize[2] = {sizeof(double), sizeof(double)};
    const Py_ssize_t expected[2] = {S->n, 2 * (Py_ssize_t)S->n};
    const char *what[2] = {"angles", "out"};
    if (get_buffers(objs, v, writable, itemsize, expected, what, 2) < 0) return NULL;
    const double *a = v[0].buf;
    double *out = v[1].buf;
    for (int j = 0; j < S->n; j++) set_rotation(S, j, a[j]);
    forward(S, rx, ry);
    for (int j = 0; j < S->n; j++) {
        out[2 * j] = S->px[j];
        out[2 * j + 1] = S->py[j];
    }
    release(v, 2);
    Py_RETURN_NONE;
}

/* ---------------------------------------------------------------- IK */

/* Marks the joints whose links the solve may rotate and lists, for each,
 * the active effectors below it. Returns the number of active effectors. */
static int
plan(Solver *S, const int *eff, const unsigned char *moved, int m, int *n_adj, int *n_seg)
{
    int root = S->root;
    memset(S->mark, 0, (size_t)S->n * sizeof(int));
    memset(S->count, 0, (size_t)S->n * sizeof(int));
    for (int k = 0; k < m; k++)
        if (moved[k])
            for (int j = eff[k]; j != root; j = S->parent[j]) S->mark[j] |= MARK_MOVED_PATH;
    /* A pinned effector matters only if it shares a link with a moved one;
     * the others cannot move, because nothing above them rotates. */
    int na = 0;
    for (int k = 0; k < m; k++) {
        int coupled = moved[k];
        for (int j = eff[k]; !coupled && j != root; j = S->parent[j])
            coupled = S->mark[j] & MARK_MOVED_PATH;
        if (!coupled) continue;
        S->active[na++] = k;
        for (int j = eff[k]; j != root; j = S->parent[j]) {
            S->mark[j] |= MARK_ADJUSTABLE;
            S->count[j]++;
        }
    }
    int total = 0;
    for (int j = 0; j < S->n; j++) {
        S->first[j] = total;
        total += S->count[j];
        S->count[j] = 0;
    }
    for (int a = 0; a < na; a++)
        for (int j = eff[S->active[a]]; j != root; j = S->parent[j])
            S->members[S->first[j] + S->count[j]++] = a;
    int c = 0;
    for (int i = S->n - 1; i > 0; i--) {
        int j = S->order[i];
        if (S->mark[j] & MARK_ADJUSTABLE) S->adj[c++] = j;
    }
    *n_adj = c;
    /* Segments, children first: a parent with the same effectors below it as its child
     * continues the child's chain; anywhere else (a branch point, an effector) one starts. */
    for (int i = 0; i < c; i++) S->seg_of[S->adj[i]] = -1;
    int ns = 0;
    for (int i = 0; i < c; i++) {
        int j = S->adj[i], s = S->seg_of[j];
        if (s < 0) {
            s = ns++;
            S->seg_bottom[s] = j;
        }
        S->seg_top[s] = j;
        int p = S->parent[j];
        if (p != root && S->count[p] == S->count[j]) S->seg_of[p] = s;
    }
    *n_seg = ns;
    return na;
}

static double
load_effectors(Solver *S, int na, const int *eff)
{
    double e = 0.0;
    for (int a = 0; a < na; a++) {
        int j = eff[S->active[a]];
        S->ex[a] = S->px[j];
        S->ey[a] = S->py[j];
        double dx = S->ex[a] - S->gx[a], dy = S->ey[a] - S->gy[a];
        e += dx * dx + dy * dy;
    }
    return e;
}

/* One CCD step at joint j: the least-squares rotation of its link (formula 2). Returns the
 * size of the step (0 for none, up to 2 for a half turn). */
static double
step(Solver *S, double *angle, int j)
{
    int p = S->parent[j];
    double ox = S->px[p], oy = S->py[p];
    const int *mem = S->members + S->first[j];
    int cnt = S->count[j];
    double k1 = 0.0, k2 = 0.0;
    for (int q = 0; q < cnt; q++) {
        int a = mem[q];
        double Px = S->ex[a] - ox, Py = S->ey[a] - oy;
        double Gx = S->gx[a] - ox, Gy = S->gy[a] - oy;
        k1 += Px * Gy - Py * Gx;
        k2 += Px * Gx + Py * Gy;
    }
    /* sqrt, not hypot: k1 and k2 are products of rig coordinates, far from overflow */
    double r2 = k1 * k1 + k2 * k2;
    if (!(r2 > 1e-300)) return 0.0;
    double inv = 1.0 / sqrt(r2);
    double c = k2 * inv, s = k1 * inv;
    if (S->limited[j]) {
        double na = clamp(angle[j] + atan2(s, c), S->lo[j], S->hi[j]);
        double phi = na - angle[j];
        if (phi == 0.0) return 0.0;
        angle[j] = na;
        c = cos(phi);
        s = sin(phi);
        set_rotation(S, j, na);
    } else {
        double t = S->rc[j] * c - S->rs[j] * s;
        S->rs[j] = S->rs[j] * c + S->rc[j] * s;
        S->rc[j] = t;
    }
    for (int q = 0; q < cnt; q++) {
        int a = mem[q];
        double dx = S->ex[a] - ox, dy = S->ey[a] - oy;
        S->ex[a] = ox + c * dx - s * dy;
        S->ey[a] = oy + s * dx + c * dy;
    }
    return c > 0.0 ? fabs(s) : 2.0 - fabs(s);
}

static double
members_error(Solver *S, int j)
{
    const int *mem = S->members + S->first[j];
    double e = 0.0;
    for (int q = 0; q < S->count[j]; q++) {
        int a = mem[q];
        double dx = S->ex[a] - S->gx[a], dy = S->ey[a] - S->gy[a];
        e += dx * dx + dy * dy;
    }
    return e;
}

/* Positions along a segment after its own joints turned (its top's pivot has not moved). */
static void
segment_forward(Solver *S, int bottom, int top)
{
    int n = 0;
    for (int j = bottom;; j = S->parent[j]) {
        S->stack[n++] = j;
        if (j == top) break;
    }
    while (n > 0) place(S, S->stack[--n]);
}

/* One iteration: every segment, children first, is adjusted tip to base until its effectors
 * reach their goals (their share of the tolerance) or stop gaining (the paper's steps 2 and 3),
 * so that a shared parent link (step 4) turns only for what its sub-chains cannot do. */
static void
sweep(Solver *S, double *angle, int n_seg, double tol2_each, double *maxstep)
{
    double biggest = 0.0;
    for (int s = 0; s < n_seg; s++) {
        int bottom = S->seg_bottom[s], top = S->seg_top[s];
        double e = members_error(S, bottom), enough = tol2_each * S->count[bottom];
        for (int pass = 0; pass < INNER_PASSES && e >= enough; pass++) {
            if (pass > 0) segment_forward(S, bottom, top);
            for (int j = bottom;; j = S->parent[j]) {
                double st = step(S, angle, j);
                if (st > biggest) biggest = st;
                if (j == top) break;
            }
            double after = members_error(S, bottom);
            int gaining = e - after > INNER_GAIN * e;
            e = after;
            if (!gaining || bottom == top) break;
        }
    }
    *maxstep = biggest;
}

static void
renormalise(Solver *S, int n_adj)
{
    /* keep the unlimited rotations unit length against rounding drift */
    for (int i = 0; i < n_adj; i++) {
        int j = S->adj[i];
        if (S->limited[j]) continue;
        double h = 1.0 / sqrt(S->rc[j] * S->rc[j] + S->rs[j] * S->rs[j]);
        S->rc[j] *= h;
        S->rs[j] *= h;
    }
}

static double
error_now(Solver *S, int na)
{
    double e = 0.0;
    for (int a = 0; a < na; a++) {
        double dx = S->ex[a] - S->gx[a], dy = S->ey[a] - S->gy[a];
        e += dx * dx + dy * dy;
    }
    return e;
}

/* A straight chain whose goal lies on its own line gets all-zero steps: CCD
 * stalls although bending would bring the effector closer. That is the case
 * when a goal is nearer the root than its effector is. */
static int
bend_would_help(Solver *S, int na, const unsigned char *moved, double tol)
{
    double rx = S->px[S->root], ry = S->py[S->root];
    for (int a = 0; a < na; a++) {
        if (!moved[S->active[a]]) continue;
        double ge = hypot(S->gx[a] - rx, S->gy[a] - ry);
        double ee = hypot(S->ex[a] - rx, S->ey[a] - ry);
        if (ge < ee - tol) return 1;
    }
    return 0;
}

/* Turns joint j by d radians, stopping at its limits. */
static void
turn(Solver *S, double *angle, int j, double d)
{
    if (S->limited[j]) {
        angle[j] = clamp(angle[j] + d, S->lo[j], S->hi[j]);
        set_rotation(S, j, angle[j]);
    } else {
        double c = cos(d), s = sin(d);
        double t = S->rc[j] * c - S->rs[j] * s;
        S->rs[j] = S->rs[j] * c + S->rc[j] * s;
        S->rc[j] = t;
    }
}

static void
nudge(Solver *S, double *angle, int n_adj)
{
    for (int i = 0; i < n_adj; i++) {
        int j = S->adj[i];
        /* a limited joint bends toward the middle of its range */
        double dir = S->limited[j] && angle[j] >= 0.5 * (S->lo[j] + S->hi[j]) ? -1.0 : 1.0;
        turn(S, angle, j, dir * NUDGE_RAD);
    }
}

static void
snapshot(Solver *S, const double *angle)
{
    size_t N = (size_t)S->n * sizeof(double);
    memcpy(S->best_a, angle, N);
    memcpy(S->best_rc, S->rc, N);
    memcpy(S->best_rs, S->rs, N);
}

/* ---------------------------------------------------------------- least squares */

static int
grow(double **buf, size_t *cap, size_t need)
{
    if (need <= *cap) return 0;
    double *p = realloc(*buf, need * sizeof(double));
    if (!p) return -1;
    *buf = p;
    *cap = need;
    return 0;
}

/* Solves (A) y = r in place for symmetric positive definite A (n x n, row major), by
 * Cholesky. Returns -1 if A is not positive definite. */
static int
cholesky_solve(double *A, double *r, int n)
{
    for (int i = 0; i < n; i++) {
        for (int j = 0; j <= i; j++) {
            double sum = A[i * n + j];
            for (int k = 0; k < j; k++) sum -= A[i * n + k] * A[j * n + k];
            if (i == j) {
                if (!(sum > 0.0)) return -1;
                A[i * n + i] = sqrt(sum);
            } else {
                A[i * n + j] = sum / A[j * n + j];
            }
        }
    }
    for (int i = 0; i < n; i++) {
        double sum = r[i];
        for (int k = 0; k < i; k++) sum -= A[i * n + k] * r[k];
        r[i] = sum / A[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double sum = r[i];
        for (int k = i + 1; k < n; k++) sum -= A[k * n + i] * r[k];
        r[i] = sum / A[i * n + i];
    }
    return 0;
}

static void
apply_delta(Solver *S, double *angle, int n_adj, double scale)
{
    for (int i = 0; i < n_adj; i++) turn(S, angle, S->adj[i], scale * S->delta[i]);
}

/* One damped least-squares (Levenberg-Marquardt) step on every adjustable joint at once:
 * dtheta = J^T (J J^T + mu I)^-1 (G - E). CCD alone crawls where sub-chains trade error
 * through a shared link or a chain nears full reach; this step is taken only then, and kept
 * only if it lowers the error. Expects positions current. Returns the new error. */
static double
least_squares_step(Solver *S, double *angle, int na, int n_adj, const int *eff, double rx,
                   double ry, double e, double *mu, int active_set)
{
    int rows = 2 * na;
    if (grow(&S->jac, &S->jac_cap, (size_t)rows * (size_t)n_adj) < 0
        || grow(&S->gram, &S->gram_cap, 2 * (size_t)rows * (size_t)rows + (size_t)rows) < 0)
        return e;
    /* J (rows x n_adj), then A = J J^T, its damped copy M, and the residual r */
    size_t rr = (size_t)rows * (size_t)rows;
    double *J = S->jac, *A = S->gram, *M = S->gram + rr, *r = S->gram + 2 * rr;
    memset(J, 0, (size_t)rows * (size_t)n_adj * sizeof(double));
    for (int i = 0; i < n_adj; i++) {
        int j = S->adj[i], p = S->parent[j];
        const int *mem = S->members + S->first[j];
        for (int q = 0; q < S->count[j]; q++) {
            int a = mem[q];
            J[(2 * a) * n_adj + i] = -(S->ey[a] - S->py[p]);
            J[(2 * a + 1) * n_adj + i] = S->ex[a] - S->px[p];
        }
    }
    if (active_set) {
        /* a joint resting on a limit that the step would push further is held there, so
         * that the other joints take the whole rotation (a projected step, not a clamped one) */
        for (int i = 0; i < n_adj; i++) {
            int j = S->adj[i];
            S->frozen[i] = 0;
            if (!S->limited[j]) continue;
            double g = 0.0;
            for (int a = 0; a < na; a++)
                g += J[(2 * a) * n_adj + i] * (S->gx[a] - S->ex[a])
                     + J[(2 * a + 1) * n_adj + i] * (S->gy[a] - S->ey[a]);
            if ((angle[j] <= S->lo[j] + AT_LIMIT && g < 0.0)
                || (angle[j] >= S->hi[j] - AT_LIMIT && g > 0.0)) {
                S->frozen[i] = 1;
                for (int u = 0; u < rows; u++) J[u * n_adj + i] = 0.0;
            }
        }
    }
    double trace = 0.0;
    for (int u = 0; u < rows; u++)
        for (int v = 0; v <= u; v++) {
            double sum = 0.0;
            for (int i = 0; i < n_adj; i++) sum += J[u * n_adj + i] * J[v * n_adj + i];
            A[u * rows + v] = A[v * rows + u] = sum;
            if (u == v) trace += sum;
        }
    if (*mu <= 0.0) *mu = 1e-3 * trace / rows + 1e-300;
    double *saved = S->trial; /* angles, rc, rs of the adjustable joints */
    for (int i = 0; i < n_adj; i++) {
        int j = S->adj[i];
        saved[3 * i] = angle[j];
        saved[3 * i + 1] = S->rc[j];
        saved[3 * i + 2] = S->rs[j];
    }
    for (int attempt = 0; attempt < DLS_TRIES; attempt++) {
        memcpy(M, A, (size_t)rows * (size_t)rows * sizeof(double));
        for (int u = 0; u < rows; u++) M[u * rows + u] += *mu;
        for (int a = 0; a < na; a++) {
            r[2 * a] = S->gx[a] - S->ex[a];
            r[2 * a + 1] = S->gy[a] - S->ey[a];
        }
        if (cholesky_solve(M, r, rows) < 0) {
            *mu *= 10.0;
            continue;
        }
        double biggest = 0.0;
        for (int i = 0; i < n_adj; i++) {
            double sum = 0.0;
            for (int u = 0; u < rows; u++) sum += J[u * n_adj + i] * r[u];
            S->delta[i] = sum;
            if (fabs(sum) > biggest) biggest = fabs(sum);
        }
        double scale = biggest > DLS_MAX_STEP ? DLS_MAX_STEP / biggest : 1.0;
        apply_delta(S, angle, n_adj, scale);
        forward(S, rx, ry);
        double trial = load_effectors(S, na, eff);
        if (trial < e) {
            *mu *= 0.3;
            return trial;
        }
        for (int i = 0; i < n_adj; i++) {
            int j = S->adj[i];
            angle[j] = saved[3 * i];
            S->rc[j] = saved[3 * i + 1];
            S->rs[j] = saved[3 * i + 2];
        }
        *mu *= 10.0;
    }
    forward(S, rx, ry);
    load_effectors(S, na, eff);
    return e;
}

/* ---------------------------------------------------------------- the solve */

/* Everything one solve needs besides the solver's scratch. */
typedef struct {
    double *angle;
    const int *eff;
    const unsigned char *moved;
    int na, n_adj, n_seg;
    double rx, ry, tol, tol2;
} Goal;

/* The paper's CCD from the current rotations, with its least-squares assist and the nudges
 * that bend a stalled straight chain. Returns the summed squared error; adds the iterations
 * done to *iters. Leaves positions current. */
static double
ccd(Solver *S, const Goal *G, int max_iter, int *iters)
{
    double *angle = G->angle;
    forward(S, G->rx, G->ry);
    double e = load_effectors(S, G->na, G->eff);
    double best = INFINITY, prev = e, mu = 0.0;
    int it = 0, nudges = 0;
    while (e >= G->tol2 && it < max_iter) {
        if (it > 0) {
            forward(S, G->rx, G->ry);
            load_effectors(S, G->na, G->eff);
        }
        double maxstep;
        sweep(S, angle, G->n_seg, G->na > 0 ? G->tol2 / G->na : G->tol2, &maxstep);
        renormalise(S, G->n_adj);
        e = error_now(S, G->na);
        it++;
        if (e < G->tol2) break;
        if (e > SLOW_RATE * prev && maxstep >= 1e-12) {
            forward(S, G->rx, G->ry);
            e = least_squares_step(S, angle, G->na, G->n_adj, G->eff, G->rx, G->ry, e, &mu, 0);
            if (e < G->tol2) break;
        }
        int stalled = prev - e <= STALL_REL * prev || maxstep < 1e-12;
        if (stalled) {
            if (nudges >= MAX_NUDGES || !bend_would_help(S, G->na, G->moved, G->tol)) break;
            if (e < best) {
                best = e;
                snapshot(S, angle);
            }
            nudge(S, angle, G->n_adj);
            nudges++;
            prev = INFINITY;
            continue;
        }
        prev = e;
    }
    if (best < e) {
        size_t N = (size_t)S->n * sizeof(double);
        memcpy(angle, S->best_a, N);
        memcpy(S->rc, S->best_rc, N);
        memcpy(S->rs, S->best_rs, N);
        e = best;
    }
    forward(S, G->rx, G->ry);
    e = load_effectors(S, G->na, G->eff);
    *iters += it;
    return e;
}

/* Projected least squares (Levenberg-Marquardt with the limits as an active set) from where
 * CCD stopped: where a joint rests on a limit, the rest of the chain takes the rotation that
 * CCD's joint-by-joint clamp keeps refusing. Returns the new error; positions current. */
static double
polish(Solver *S, const Goal *G, double e)
{
    double mu = 0.0;
    for (int k = 0; k < POLISH_STEPS && e >= G->tol2; k++) {
        double before = e;
        e = least_squares_step(S, G->angle, G->na, G->n_adj, G->eff, G->rx, G->ry, e, &mu, 1);
        if (!(before - e > STALL_REL * before)) break;
    }
    return e;
}

static double
uniform(Solver *S)
{
    /* xorshift64*: enough for spreading fresh starts, the same sequence every solve */
    S->rng ^= S->rng >> 12;
    S->rng ^= S->rng << 25;
    S->rng ^= S->rng >> 27;
    return (double)((S->rng * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

/* Whether some moved effector's goal lies beyond the reach of the links above it: then no
 * start can reach it and fresh starts are not worth their time. */
static int
surely_unreachable(Solver *S, const Goal *G)
{
    double rx = S->px[S->root], ry = S->py[S->root];
    for (int a = 0; a < G->na; a++) {
        if (!G->moved[S->active[a]]) continue;
        double reach = 0.0;
        for (int j = G->eff[S->active[a]]; j != S->root; j = S->parent[j]) reach += S->length[j];
        if (hypot(S->gx[a] - rx, S->gy[a] - ry) > reach + G->tol) return 1;
    }
    return 0;
}

static void
keep_current(Solver *S, const double *angle)
{
    size_t N = (size_t)S->n * sizeof(double);
    memcpy(S->keep_a, angle, N);
    memcpy(S->keep_rc, S->rc, N);
    memcpy(S->keep_rs, S->rs, N);
}

static void
restore_kept(Solver *S, double *angle)
{
    size_t N = (size_t)S->n * sizeof(double);
    memcpy(angle, S->keep_a, N);
    memcpy(S->rc, S->keep_rc, N);
    memcpy(S->rs, S->keep_rs, N);
}

/* A fresh start: the adjustable joints spread from the start pose, more widely each time;
 * every other start puts each limited joint anywhere in its range or near one of its ends
 * (where a folded arm's answer often lies), and an unlimited one at any angle. */
static void
fresh_start(Solver *S, const Goal *G, int r)
{
    double spread = 0.25 + 0.75 * (double)r / (double)RESTARTS;
    int kind = r % 4; /* 0, 2: near the start; 1: near the ends; 3: anywhere */
    for (int i = 0; i < G->n_adj; i++) {
        int j = S->adj[i];
        double u = 2.0 * uniform(S) - 1.0;
        if (S->limited[j]) {
            double width = S->hi[j] - S->lo[j], a;
            if (kind == 1)
                a = u < 0.0 ? S->lo[j] + 0.05 * width * (u + 1.0) : S->hi[j] - 0.05 * width * u;
            else if (kind == 3)
                a = S->lo[j] + 0.5 * (u + 1.0) * width;
            else
                a = clamp(S->a0[j] + u * spread * width, S->lo[j], S->hi[j]);
            G->angle[j] = a;
            set_rotation(S, j, a);
        } else {
            double d = u * Py_MATH_PI * (kind % 2 == 1 ? 1.0 : spread);
            S->rc[j] = S->c0[j];
            S->rs[j] = S->s0[j];
            turn(S, G->angle, j, d);
        }
    }
}

/* How far each adjustable joint is from the start pose (radians), into S->delta; returns
 * the sum of squares. */
static double
offsets(Solver *S, const Goal *G, double *out)
{
    double sum = 0.0;
    for (int i = 0; i < G->n_adj; i++) {
        int j = S->adj[i];
        double d;
        if (S->limited[j]) {
            d = G->angle[j] - S->a0[j];
        } else {
            double c = S->rc[j] * S->c0[j] + S->rs[j] * S->s0[j];
            double s = S->rs[j] * S->c0[j] - S->rc[j] * S->s0[j];
            d = atan2(s, c);
        }
        out[i] = d;
        sum += d * d;
    }
    return sum;
}

/* Prefers the smallest change: having reached the goals, moves the joints back toward the
 * start pose within the goals' null space (dtheta = -(I - J+ J) k d + J+ r), keeping a step
 * only if the goals stay reached and the change shrinks. A chain that CCD folded from the tip
 * unfolds into the even bend the start pose suggests. Returns the error; positions current. */
static double
relax(Solver *S, const Goal *G, double e)
{
    int rows = 2 * G->na, n = G->n_adj;
    if (rows == 0 || n == 0) return e;
    if (grow(&S->jac, &S->jac_cap, (size_t)rows * (size_t)n) < 0
        || grow(&S->gram, &S->gram_cap, 2 * (size_t)rows * (size_t)rows + 2 * (size_t)rows) < 0)
        return e;
    double *off = S->trial; /* each adjustable joint's offset from the start */
    double change = offsets(S, G, off);
    double kappa = 0.5;
    for (int k = 0; k < RELAX_STEPS && kappa > 1e-3; k++) {
        /* J, A = J J^T (+ a little damping), the residual */
        size_t rr = (size_t)rows * (size_t)rows;
        double *J = S->jac, *A = S->gram, *y = S->gram + rr;
        memset(J, 0, (size_t)rows * (size_t)n * sizeof(double));
        for (int i = 0; i < n; i++) {
            int j = S->adj[i], p = S->parent[j];
            const int *mem = S->members + S->first[j];
            for (int q = 0; q < S->count[j]; q++) {
                int a = mem[q];
                J[(2 * a) * n + i] = -(S->ey[a] - S->py[p]);
                J[(2 * a + 1) * n + i] = S->ex[a] - S->px[p];
            }
        }
        double trace = 0.0;
        for (int u = 0; u < rows; u++)
            for (int v = 0; v <= u; v++) {
                double sum = 0.0;
                for (int i = 0; i < n; i++) sum += J[u * n + i] * J[v * n + i];
                A[u * rows + v] = A[v * rows + u] = sum;
                if (u == v) trace += sum;
            }
        for (int u = 0; u < rows; u++) A[u * rows + u] += 1e-9 * trace / rows + 1e-300;
        /* y = (J J^T)^-1 (r + J k off): the step's row-space part, which keeps the goals
         * (J dtheta = r) while -k off is taken in the null space */
        for (int u = 0; u < rows; u++) {
            double sum = 0.0;
            for (int i = 0; i < n; i++) sum += J[u * n + i] * kappa * off[i];
            int a = u / 2;
            double r = (u % 2 == 0) ? S->gx[a] - S->ex[a] : S->gy[a] - S->ey[a];
            y[u] = r + sum;
        }
        if (cholesky_solve(A, y, rows) < 0) break;
        double biggest = 0.0;
        for (int i = 0; i < n; i++) {
            double sum = 0.0;
            for (int u = 0; u < rows; u++) sum += J[u * n + i] * y[u];
            S->delta[i] = sum - kappa * off[i];
            if (fabs(S->delta[i]) > biggest) biggest = fabs(S->delta[i]);
        }
        double scale = biggest > DLS_MAX_STEP ? DLS_MAX_STEP / biggest : 1.0;
        keep_current(S, G->angle);
        apply_delta(S, G->angle, n, scale);
        forward(S, G->rx, G->ry);
        double trial = load_effectors(S, G->na, G->eff);
        /* the null-space step is exact only to first order: bring the goals back */
        double mu = 0.0;
        for (int c = 0; c < 4 && trial >= G->tol2; c++) {
            double before = trial;
            trial = least_squares_step(S, G->angle, G->na, n, G->eff, G->rx, G->ry, trial, &mu, 1);
            if (!(trial < before)) break;
        }
        double trial_change = offsets(S, G, off);
        if (trial < G->tol2 && trial_change < change * (1.0 - 1e-6)) {
            e = trial;
            if (change - trial_change < 1e-6 * change) break;
            change = trial_change;
            kappa = kappa * 1.5 > 0.9 ? 0.9 : kappa * 1.5;
        } else {
            restore_kept(S, G->angle);
            forward(S, G->rx, G->ry);
            e = load_effectors(S, G->na, G->eff);
            change = offsets(S, G, off);
            kappa *= 0.5;
        }
    }
    return e;
}

PyDoc_STRVAR(solve_doc,
"solve(angles, root_x, root_y, effectors, goals, moved, tolerance, max_iterations)\n--\n\n"
"Multi-constraint CCD. angles (float64, writable) is the warm start and receives\n"
"the result. effectors (int32) are joint indices, goals (float64) their goal\n"
"points as x0, y0, x1, y1, ..., moved (uint8) 1 for a dragged effector and 0 for\n"
"a pinned one. Stops when the summed squared distance is below tolerance**2.\n"
"Returns (iterations, summed squared distance).");

static PyObject *
Solver_solve(Solver *S, PyObject *args)
{
    PyObject *o_angles, *o_eff, *o_goals, *o_moved;
    double rx, ry, tol;
    int max_iter;
    if (!PyArg_ParseTuple(args, "OddOOOdi", &o_angles, &rx, &ry, &o_eff, &o_goals,
                          &o_moved, &tol, &max_iter))
        return NULL;
    Py_buffer b_eff;
    if (get_buffer(o_eff, &b_eff, 0, sizeof(int), -1, "effectors") < 0) return NULL;
    Py_ssize_t m = b_eff.len / (Py_ssize_t)sizeof(int);
    PyBuffer_Release(&b_eff);
    if (m > S->n) {
        PyErr_SetString(PyExc_ValueError, "more effectors than joints");
        return NULL;
    }
    /* angles, effectors, goals, moved */
    Py_buffer v[4];
    PyObject *objs[4] = {o_angles, o_eff, o_goals, o_moved};
    const int writable[4] = {1, 0, 0, 0};
    const size_t itemsize[4] = {sizeof(double), sizeof(int), sizeof(double), 1};
    const Py_ssize_t expected[4] = {S->n, m, 2 * m, m};
    const char *what[4] = {"angles", "effectors", "goals", "moved"};
    if (get_buffers(objs, v, writable, itemsize, expected, what, 4) < 0) return NULL;
    double *angle = v[0].buf;
    const int *eff = v[1].buf;
    const double *goals = v[2].buf;
    const unsigned char *moved = v[3].buf;
    int bad = 0;
    for (Py_ssize_t k = 0; k < m; k++)
        if (eff[k] < 0 || eff[k] >= S->n || eff[k] == S->root) bad = 1;
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "effector index out of range or the root");
        release(v, 4);
        return NULL;
    }

    for (int j = 0; j < S->n; j++) {
        if (S->limited[j]) angle[j] = clamp(angle[j], S->lo[j], S->hi[j]);
        S->a0[j] = angle[j];
        set_rotation(S, j, angle[j]);
        S->c0[j] = S->rc[j];
        S->s0[j] = S->rs[j];
    }
    int n_adj, n_seg;
    int na = plan(S, eff, moved, (int)m, &n_adj, &n_seg);
    for (int a = 0; a < na; a++) {
        S->gx[a] = goals[2 * S->active[a]];
        S->gy[a] = goals[2 * S->active[a] + 1];
    }
    Goal G = {angle, eff, moved, na, n_adj, n_seg, rx, ry, tol, tol * tol};
    int it = 0;
    double e = ccd(S, &G, max_iter, &it);
    int more = n_adj > 0 && max_iter > 0; /* a cap of 0 asks for the start pose back */
    if (e >= G.tol2 && more) e = polish(S, &G, e);
    if (e >= G.tol2 && more && !surely_unreachable(S, &G)) {
        /* CCD and the polish end in a local minimum (an elbow that must swing through its
         * range, a straight chain): fresh starts, keeping the best */
        keep_current(S, angle);
        double best = e;
        S->rng = 0x9E3779B97F4A7C15ULL;
        for (int r = 0; r < RESTARTS && best >= G.tol2; r++) {
            fresh_start(S, &G, r);
            int budget = RESTART_ITER < max_iter ? RESTART_ITER : max_iter;
            double er = ccd(S, &G, budget, &it);
            if (er >= G.tol2) er = polish(S, &G, er);
            if (er < best) {
                best = er;
                keep_current(S, angle);
            }
        }
        restore_kept(S, angle);
        forward(S, rx, ry);
        e = load_effectors(S, na, eff);
    }
    if (e < G.tol2 && more) {
        double biggest = 0.0;
        offsets(S, &G, S->trial);
        for (int i = 0; i < n_adj; i++)
            if (fabs(S->trial[i]) > biggest) biggest = fabs(S->trial[i]);
        if (biggest > RELAX_FROM) {
            /* a big move: least squares straight from the start takes the smallest change
             * to first order at every step; keep it if it reaches the goals with less change
             * than CCD's tip-first answer, then relax whichever is kept */
            double ccd_change = offsets(S, &G, S->trial);
            double ccd_e = e;
            keep_current(S, angle);
            for (int j = 0; j < S->n; j++) {
                angle[j] = S->a0[j];
                S->rc[j] = S->c0[j];
                S->rs[j] = S->s0[j];
            }
            forward(S, rx, ry);
            double el = polish(S, &G, load_effectors(S, na, eff));
            if (el < G.tol2 && offsets(S, &G, S->trial) < ccd_change) {
                e = el;
            } else {
                restore_kept(S, angle);
                forward(S, rx, ry);
                load_effectors(S, na, eff);
                e = ccd_e;
            }
            e = relax(S, &G, e);
        }
    }
    /* Unlimited joints: the net rotation from the start, taken the short way,
     * so successive solves of a drag give continuous angles. */
    for (int i = 0; i < n_adj; i++) {
        int j = S->adj[i];
        if (S->limited[j]) continue;
        double c = S->rc[j] * S->c0[j] + S->rs[j] * S->s0[j];
        double s = S->rs[j] * S->c0[j] - S->rc[j] * S->s0[j];
        angle[j] += atan2(s, c);
    }
    release(v, 4);
    return Py_BuildValue("id", it, e);
}

/* ---------------------------------------------------------------- module */

static PyMethodDef Solver_methods[] = {
    {"forward", (PyCFunction)Solver_forward, METH_VARARGS, forward_doc},
    {"solve", (PyCFunction)Solver_solve, METH_VARARGS, solve_doc},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject SolverType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "penpuppet.rig._ccd.Solver",
    .tp_basicsize = sizeof(Solver),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Solver(parent, order, length, lo, hi, limited): FK and CCD for one joint tree.",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Solver_init,
    .tp_dealloc = (destructor)Solver_dealloc,
    .tp_methods = Solver_methods,
};

static struct PyModuleDef ccd_module = {
    PyModuleDef_HEAD_INIT, "_ccd", "FK and multi-constraint CCD IK for 2D joint trees.", -1,
    NULL, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__ccd(void)
{
    if (PyType_Ready(&SolverType) < 0) return NULL;
    PyObject *m = PyModule_Create(&ccd_module);
    if (!m) return NULL;
    Py_INCREF(&SolverType);
    if (PyModule_AddObject(m, "Solver", (PyObject *)&SolverType) < 0) {
        Py_DECREF(&SolverType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
