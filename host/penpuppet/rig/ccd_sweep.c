/*
 * The paper's CCD (Yu & Wang 2010, section 1.2): which joints a solve may turn, the
 * iterations, and the nudges that bend a stalled straight chain.
 *
 * One CCD iteration ("sweep") visits every adjustable joint children-first. At
 * joint j it rotates the link into j about its pivot (the parent joint) by the
 * angle that best maps the effectors below j onto their goals, formula (2):
 *   phi = atan2(sum P_k x G_k, sum P_k . G_k)
 * which is the exact least-squares rotation, so the summed squared error never
 * grows. Steps at joints that are not ancestors of each other touch disjoint
 * effectors and pivots, so visiting them in reverse topological order is the
 * paper's order (each sub-chain tip to base, then the shared parent link).
 */
#include <math.h>   /* atan2, cos, sin, sqrt, hypot, fabs, INFINITY */
#include <string.h> /* memcpy, memset */

#include "ccd_internal.h" /* Solver, Goal, the tuning, forward, turn, ccd_least_squares_step */

/* ---------------------------------------------------------------- plan */

/* Marks the joints whose links the solve may rotate and lists, for each,
 * the active effectors below it. Returns the number of active effectors. */
int
ccd_plan(Solver *S, const int *eff, const unsigned char *moved, int m, int *n_adj, int *n_seg)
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

/* ---------------------------------------------------------------- the sweep */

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

/* ---------------------------------------------------------------- iterations */

/* The paper's CCD from the current rotations, with its least-squares assist and the nudges
 * that bend a stalled straight chain. Returns the summed squared error; adds the iterations
 * done to *iters. Leaves positions current. */
double
ccd_iterate(Solver *S, const Goal *G, int max_iter, int *iters)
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
            e = ccd_least_squares_step(S, angle, G->na, G->n_adj, G->eff, G->rx, G->ry, e, &mu, 0);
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
