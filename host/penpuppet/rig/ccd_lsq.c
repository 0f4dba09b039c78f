/*
 * Damped least squares for the CCD solver: the step that helps CCD where it crawls, the
 * projected polish after CCD stalls short of a goal (the limits as an active set), and the
 * relaxation toward the start pose in the goals' null space after a big move.
 */
#include <math.h>   /* atan2, fabs, sqrt */
#include <stdlib.h> /* realloc */
#include <string.h> /* memcpy, memset */

#include "ccd_internal.h" /* Solver, Goal, the tuning, forward, turn, load_effectors */

/* ---------------------------------------------------------------- linear algebra */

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

/* ---------------------------------------------------------------- steps */

/* One damped least-squares (Levenberg-Marquardt) step on every adjustable joint at once:
 * dtheta = J^T (J J^T + mu I)^-1 (G - E). CCD alone crawls where sub-chains trade error
 * through a shared link or a chain nears full reach; this step is taken only then, and kept
 * only if it lowers the error. Expects positions current. Returns the new error. */
double
ccd_least_squares_step(Solver *S, double *angle, int na, int n_adj, const int *eff, double rx,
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

/* Projected least squares (Levenberg-Marquardt with the limits as an active set) from where
 * CCD stopped: where a joint rests on a limit, the rest of the chain takes the rotation that
 * CCD's joint-by-joint clamp keeps refusing. Returns the new error; positions current. */
double
ccd_polish(Solver *S, const Goal *G, double e)
{
    double mu = 0.0;
    for (int k = 0; k < POLISH_STEPS && e >= G->tol2; k++) {
        double before = e;
        e = ccd_least_squares_step(S, G->angle, G->na, G->n_adj, G->eff, G->rx, G->ry, e, &mu, 1);
        if (!(before - e > STALL_REL * before)) break;
    }
    return e;
}

/* How far each adjustable joint is from the start pose (radians), into out; returns
 * the sum of squares. */
double
ccd_offsets(Solver *S, const Goal *G, double *out)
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
double
ccd_relax(Solver *S, const Goal *G, double e)
{
    int rows = 2 * G->na, n = G->n_adj;
    if (rows == 0 || n == 0) return e;
    if (grow(&S->jac, &S->jac_cap, (size_t)rows * (size_t)n) < 0
        || grow(&S->gram, &S->gram_cap, 2 * (size_t)rows * (size_t)rows + 2 * (size_t)rows) < 0)
        return e;
    double *off = S->trial; /* each adjustable joint's offset from the start */
    double change = ccd_offsets(S, G, off);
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
            trial = ccd_least_squares_step(S, G->angle, G->na, n, G->eff, G->rx, G->ry, trial,
                                           &mu, 1);
            if (!(trial < before)) break;
        }
        double trial_change = ccd_offsets(S, G, off);
        if (trial < G->tol2 && trial_change < change * (1.0 - 1e-6)) {
            e = trial;
            if (change - trial_change < 1e-6 * change) break;
            change = trial_change;
            kappa = kappa * 1.5 > 0.9 ? 0.9 : kappa * 1.5;
        } else {
            restore_kept(S, G->angle);
            forward(S, G->rx, G->ry);
            e = load_effectors(S, G->na, G->eff);
            change = ccd_offsets(S, G, off);
            kappa *= 0.5;
        }
    }
    return e;
}
