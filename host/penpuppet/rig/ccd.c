/*
 * The solver's interface (ccd.h): the tree it is made for, forward kinematics, and the whole
 * solve: CCD (ccd_sweep.c), then where it stops short the least-squares polish (ccd_lsq.c),
 * fresh starts where that ends in a local minimum, and after a big move the smallest change.
 */
#include <math.h>   /* atan2, fabs, hypot */
#include <stdlib.h> /* calloc, free */
#include <string.h> /* memcpy */

#include "ccd.h"          /* the interface this file implements */
#include "ccd_internal.h" /* Solver, Goal, the tuning, the steps of a solve */

#define PI 3.14159265358979323846 /* the digits of Python's Py_MATH_PI: the same double */

/* ---------------------------------------------------------------- the tree */

static void *
alloc_or_fail(size_t count, size_t size, int *failed)
{
    void *p = calloc(count ? count : 1, size);
    if (!p) *failed = 1;
    return p;
}

void
ccd_free(ccd_solver *S)
{
    if (!S) return;
    void *blocks[] = {S->parent, S->order, S->length, S->lo, S->hi, S->limited,
                      S->px, S->py, S->dc, S->ds, S->rc, S->rs, S->c0, S->s0,
                      S->best_a, S->best_rc, S->best_rs, S->keep_a, S->keep_rc,
                      S->keep_rs, S->a0, S->frozen, S->mark, S->first,
                      S->count, S->members, S->adj, S->seg_bottom, S->seg_top,
                      S->seg_of, S->stack, S->ex, S->ey, S->gx, S->gy, S->active,
                      S->jac, S->gram, S->delta, S->trial};
    for (size_t i = 0; i < sizeof blocks / sizeof blocks[0]; i++) free(blocks[i]);
    free(S);
}

ccd_solver *
ccd_new(const ccd_tree *tree, ccd_status *status)
{
    int n = tree->n;
    const int *parent = tree->parent, *order = tree->order;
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
    if (!ok) {
        *status = CCD_NOT_A_TREE;
        return NULL;
    }
    Solver *S = calloc(1, sizeof *S);
    if (!S) {
        *status = CCD_NO_MEMORY;
        return NULL;
    }
    int failed = 0;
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
    if (failed) {
        ccd_free(S);
        *status = CCD_NO_MEMORY;
        return NULL;
    }
    memcpy(S->parent, parent, N * sizeof(int));
    memcpy(S->order, order, N * sizeof(int));
    memcpy(S->length, tree->length, N * sizeof(double));
    memcpy(S->lo, tree->lo, N * sizeof(double));
    memcpy(S->hi, tree->hi, N * sizeof(double));
    memcpy(S->limited, tree->limited, N);
    *status = CCD_OK;
    return S;
}

int
ccd_joints(const ccd_solver *S)
{
    return S->n;
}

const char *
ccd_status_text(ccd_status status)
{
    switch (status) {
    case CCD_OK: return "ok";
    case CCD_NOT_A_TREE: return "parent/order do not describe a tree";
    case CCD_NO_MEMORY: return "out of memory";
    case CCD_TOO_MANY_EFFECTORS: return "more effectors than joints";
    case CCD_BAD_EFFECTOR: return "effector index out of range or the root";
    }
    return "unknown status";
}

/* ---------------------------------------------------------------- FK */

void
ccd_forward(ccd_solver *S, const double *angle, double root_x, double root_y, double *out)
{
    for (int j = 0; j < S->n; j++) set_rotation(S, j, angle[j]);
    forward(S, root_x, root_y);
    for (int j = 0; j < S->n; j++) {
        out[2 * j] = S->px[j];
        out[2 * j + 1] = S->py[j];
    }
}

/* ---------------------------------------------------------------- fresh starts */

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
            double d = u * PI * (kind % 2 == 1 ? 1.0 : spread);
            S->rc[j] = S->c0[j];
            S->rs[j] = S->s0[j];
            turn(S, G->angle, j, d);
        }
    }
}

/* ---------------------------------------------------------------- the solve */

ccd_status
ccd_solve(ccd_solver *S, double *angle, double rx, double ry, const ccd_goals *goals,
          ccd_result *result)
{
    int m = goals->count;
    const int *eff = goals->effector;
    const double *points = goals->point;
    const unsigned char *moved = goals->moved;
    double tol = goals->tolerance;
    int max_iter = goals->max_iterations;
    if (m > S->n) return CCD_TOO_MANY_EFFECTORS;
    for (int k = 0; k < m; k++)
        if (eff[k] < 0 || eff[k] >= S->n || eff[k] == S->root) return CCD_BAD_EFFECTOR;

    for (int j = 0; j < S->n; j++) {
        if (S->limited[j]) angle[j] = clamp(angle[j], S->lo[j], S->hi[j]);
        S->a0[j] = angle[j];
        set_rotation(S, j, angle[j]);
        S->c0[j] = S->rc[j];
        S->s0[j] = S->rs[j];
    }
    int n_adj, n_seg;
    int na = ccd_plan(S, eff, moved, m, &n_adj, &n_seg);
    for (int a = 0; a < na; a++) {
        S->gx[a] = points[2 * S->active[a]];
        S->gy[a] = points[2 * S->active[a] + 1];
    }
    Goal G = {angle, eff, moved, na, n_adj, n_seg, rx, ry, tol, tol * tol};
    int it = 0;
    double e = ccd_iterate(S, &G, max_iter, &it);
    int more = n_adj > 0 && max_iter > 0; /* a cap of 0 asks for the start pose back */
    if (e >= G.tol2 && more) e = ccd_polish(S, &G, e);
    if (e >= G.tol2 && more && !surely_unreachable(S, &G)) {
        /* CCD and the polish end in a local minimum (an elbow that must swing through its
         * range, a straight chain): fresh starts, keeping the best */
        keep_current(S, angle);
        double best = e;
        S->rng = 0x9E3779B97F4A7C15ULL;
        for (int r = 0; r < RESTARTS && best >= G.tol2; r++) {
            fresh_start(S, &G, r);
            int budget = RESTART_ITER < max_iter ? RESTART_ITER : max_iter;
            double er = ccd_iterate(S, &G, budget, &it);
            if (er >= G.tol2) er = ccd_polish(S, &G, er);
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
        ccd_offsets(S, &G, S->trial);
        for (int i = 0; i < n_adj; i++)
            if (fabs(S->trial[i]) > biggest) biggest = fabs(S->trial[i]);
        if (biggest > RELAX_FROM) {
            /* a big move: least squares straight from the start takes the smallest change
             * to first order at every step; keep it if it reaches the goals with less change
             * than CCD's tip-first answer, then relax whichever is kept */
            double ccd_change = ccd_offsets(S, &G, S->trial);
            double ccd_e = e;
            keep_current(S, angle);
            for (int j = 0; j < S->n; j++) {
                angle[j] = S->a0[j];
                S->rc[j] = S->c0[j];
                S->rs[j] = S->s0[j];
            }
            forward(S, rx, ry);
            double el = ccd_polish(S, &G, load_effectors(S, na, eff));
            if (el < G.tol2 && ccd_offsets(S, &G, S->trial) < ccd_change) {
                e = el;
            } else {
                restore_kept(S, angle);
                forward(S, rx, ry);
                load_effectors(S, na, eff);
                e = ccd_e;
            }
            e = ccd_relax(S, &G, e);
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
    result->iterations = it;
    result->error = e;
    return CCD_OK;
}
