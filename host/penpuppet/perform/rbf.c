/* Spatial keyframing's radial basis functions: the fit, the hull, the evaluation (see rbf.h). */
#include "rbf.h"

#include <math.h>   // sqrt, fabs, copysign
#include <stdlib.h> // qsort
#include <string.h> // memcpy

/* helpers are inlined into each clone of the functions below, so compiled for its machine */
#define INLINE static inline __attribute__((always_inline))

/* ---- the fit ------------------------------------------------------------------------------- */

/* The loops below run along contiguous rows (axpy form, no reductions), so the compiler
 * vectorises them; on x86-64 gcc also builds each public function for x86-64-v3 (AVX2, FMA) and
 * the loader picks it on a machine that has those (an "arch=CPU" clone would be picked only on
 * that very CPU model). */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__has_attribute)
#if __has_attribute(target_clones)
#define VECTOR_CLONES __attribute__((target_clones("default", "arch=x86-64-v3")))
#endif
#endif
#ifndef VECTOR_CLONES
#define VECTOR_CLONES
#endif

/* y += a x over len values that do not overlap */
INLINE void
axpy(int len, double a, const double *restrict x, double *restrict y)
{
    for (int i = 0; i < len; i++) y[i] += a * x[i];
}

/* features are kept in rows padded to a multiple of 4, so every row op is whole vectors */
static inline int
padded(int k)
{
    return (k + 3) & ~3;
}

/* Four doubles as one value: gcc and clang's vector extension, one AVX register where the
 * machine has it, two SSE2 ones where not. Loads and stores go through memcpy (no alignment). */
typedef double v4 __attribute__((vector_size(32)));

#if defined(__GNUC__) && !defined(__clang__)
/* the helpers below are inlined: no v4 crosses a call, so the ABI note gcc gives does not apply */
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

INLINE v4
load4(const double *p)
{
    v4 v;
    memcpy(&v, p, sizeof v);
    return v;
}

INLINE void
store4(double *p, v4 v)
{
    memcpy(p, &v, sizeof v);
}

/* row <- row - sum over l < count of coefs[l * stride] * rows[l * ld], over len values: the
 * step of a row-by-row Cholesky factorisation and of a triangular solve with many right-hand
 * sides. The row stays in registers, sixteen values at a time. */
INLINE void
eliminate(int len, double *row, int count, const double *coefs, size_t stride,
          const double *rows, size_t ld)
{
    int f = 0;
    for (; f + 16 <= len; f += 16) {
        v4 a0 = load4(row + f), a1 = load4(row + f + 4), a2 = load4(row + f + 8),
           a3 = load4(row + f + 12);
        for (int l = 0; l < count; l++) {
            const double a = coefs[(size_t)l * stride];
            const double *other = rows + (size_t)l * ld + f;
            a0 -= a * load4(other);
            a1 -= a * load4(other + 4);
            a2 -= a * load4(other + 8);
            a3 -= a * load4(other + 12);
        }
        store4(row + f, a0);
        store4(row + f + 4, a1);
        store4(row + f + 8, a2);
        store4(row + f + 12, a3);
    }
    for (; f + 8 <= len; f += 8) {
        v4 a0 = load4(row + f), a1 = load4(row + f + 4);
        for (int l = 0; l < count; l++) {
            const double a = coefs[(size_t)l * stride];
            const double *other = rows + (size_t)l * ld + f;
            a0 -= a * load4(other);
            a1 -= a * load4(other + 4);
        }
        store4(row + f, a0);
        store4(row + f + 4, a1);
    }
    for (; f + 4 <= len; f += 4) {
        v4 a0 = load4(row + f);
        for (int l = 0; l < count; l++)
            a0 -= coefs[(size_t)l * stride] * load4(rows + (size_t)l * ld + f);
        store4(row + f, a0);
    }
    for (; f < len; f++) {
        double a0 = row[f];
        for (int l = 0; l < count; l++) a0 -= coefs[(size_t)l * stride] * rows[(size_t)l * ld + f];
        row[f] = a0;
    }
}

/* y += a x + b z over len values; y overlaps neither */
INLINE void
rank2(int len, double a, const double *restrict x, double b, const double *restrict z,
      double *restrict y)
{
    for (int i = 0; i < len; i++) y[i] += a * x[i] + b * z[i];
}

INLINE void
scale(int len, double *row, double by)
{
    for (int f = 0; f < len; f++) row[f] *= by;
}

size_t
rbf_fit_work(int n, int m, int k)
{
    /* A (n x n), P (n x m), beta (m), R (m x m), g (n x kp), c (m x kp), two vectors of n, one
     * of n or kp, U (n x (n + 8)) */
    const size_t kp = (size_t)padded(k);
    return (size_t)n * n + (size_t)n * m + m + (size_t)m * m + (size_t)(n + m) * kp
           + 2 * (size_t)n + ((size_t)n > kp ? (size_t)n : kp) + (size_t)n * (n + 8);
}

/* x <- (I - beta v v^T) x for x with rows j..n-1 of cols values (v is zero above row j);
 * dot is work space for cols values */
INLINE void
reflect_rows(int n, int j, const double *v, double beta, double *x, int cols, double *dot)
{
    for (int c = 0; c < cols; c++) dot[c] = 0.0;
    for (int i = j; i < n; i++) axpy(cols, v[i], x + (size_t)i * cols, dot);
    for (int c = 0; c < cols; c++) dot[c] *= beta;
    for (int i = j; i < n; i++) axpy(cols, -v[i], dot, x + (size_t)i * cols);
}

VECTOR_CLONES int
rbf_fit(int n, int d, const double *points, int r, const double *origin, const double *basis,
        int k, const double *features, double *work, double *w, double *c)
{
    const int m = 1 + r;
    if (n < m) return -1;
    double *A = work;
    double *P = A + (size_t)n * n;
    double *beta = P + (size_t)n * m;
    double *R = beta + m;
    const int kp = padded(k);
    double *g = R + (size_t)m * m;
    double *cp = g + (size_t)n * kp;
    double *v = cp + (size_t)m * kp;
    double *Av = v + n;
    double *coord = Av + n;
    double *U = coord + (n > kp ? n : kp);

    /* A, row by row over one coordinate at a time */
    for (int i = 0; i < n; i++) {
        double *row = A + (size_t)i * n;
        for (int j = 0; j < n; j++) row[j] = 0.0;
    }
    for (int a = 0; a < d; a++) {
        for (int j = 0; j < n; j++) coord[j] = points[(size_t)j * d + a];
        for (int i = 0; i < n; i++) {
            double *row = A + (size_t)i * n;
            const double x = coord[i];
            for (int j = 0; j < n; j++) row[j] += (x - coord[j]) * (x - coord[j]);
        }
    }
    for (size_t i = 0; i < (size_t)n * n; i++) A[i] = sqrt(A[i]);
    for (int i = 0; i < n; i++) {
        const double *pi = points + (size_t)i * d;
        P[(size_t)i * m] = 1.0;
        for (int b = 0; b < r; b++) {
            double s = 0.0;
            for (int a = 0; a < d; a++) s += (pi[a] - origin[a]) * basis[(size_t)a * r + b];
            P[(size_t)i * m + 1 + b] = s;
        }
    }
    for (int i = 0; i < n; i++)
        for (int f = 0; f < kp; f++) g[(size_t)i * kp + f] = f < k ? features[(size_t)i * k + f] : 0.0;

    /* Householder QR of P, column by column. Reflector j (H = I - beta v v^T, v zero above j)
     * goes at once to the rest of P, to A from both sides and to the features; v is kept in P's
     * column j, from the diagonal down. */
    for (int j = 0; j < m; j++) {
        double norm = 0.0;
        for (int i = j; i < n; i++) norm += P[(size_t)i * m + j] * P[(size_t)i * m + j];
        norm = sqrt(norm);
        if (norm < 1e-12) return -1; /* the polynomial's terms are not independent on the keys */
        const double x0 = P[(size_t)j * m + j];
        const double alpha = -copysign(norm, x0);
        for (int i = 0; i < j; i++) v[i] = 0.0;
        v[j] = x0 - alpha;
        for (int i = j + 1; i < n; i++) v[i] = P[(size_t)i * m + j];
        double vv = 0.0;
        for (int i = j; i < n; i++) vv += v[i] * v[i];
        const double b = 2.0 / vv;
        beta[j] = b;
        for (int col = j; col < m; col++) {
            double s = 0.0;
            for (int i = j; i < n; i++) s += v[i] * P[(size_t)i * m + col];
            s *= b;
            for (int i = j; i < n; i++) P[(size_t)i * m + col] -= s * v[i];
        }
        for (int col = j; col < m; col++) R[(size_t)j * m + col] = P[(size_t)j * m + col];
        /* H A H = A - v z^T - z v^T with z = b A v - (b^2/2)(v^T A v) v; A v as a sum of rows
         * (A is symmetric) */
        for (int l = 0; l < n; l++) Av[l] = 0.0;
        for (int i = j; i < n; i++) axpy(n, b * v[i], A + (size_t)i * n, Av);
        double vAv = 0.0;
        for (int i = j; i < n; i++) vAv += v[i] * Av[i];
        const double half = 0.5 * b * vAv;
        for (int i = j; i < n; i++) Av[i] -= half * v[i];
        for (int i = 0; i < n; i++) rank2(n, -v[i], Av, -Av[i], v, A + (size_t)i * n);
        reflect_rows(n, j, v, b, g, kp, coord);
        for (int i = j; i < n; i++) P[(size_t)i * m + j] = v[i];
    }

    /* -B22 = U^T U, U upper triangular, row by row: row i of U is (-B22's row i - the earlier
     * rows, each times its entry in column i) over U_ii. U's rows are padded (stride sp, at least
     * 3 past the last column) so each row's update runs in whole vectors. */
    const int s = n - m;
    const int sp = padded(s + 4);
    for (int i = 0; i < s; i++) {
        double *ui = U + (size_t)i * sp;
        const double *bi = A + (size_t)(m + i) * n + m;
        for (int l = 0; l < i; l++) ui[l] = 0.0;
        for (int l = i; l < s; l++) ui[l] = -bi[l];
        for (int l = s; l < sp; l++) ui[l] = 0.0;
    }
    for (int i = 0; i < s; i++) {
        double *ui = U + (size_t)i * sp + i; /* from the diagonal on */
        eliminate(padded(s - i), ui, i, U + i, (size_t)sp, U + i, (size_t)sp);
        if (!(ui[0] > 1e-14)) return -1; /* not definite: keys too close to tell apart */
        const double root = sqrt(ui[0]);
        ui[0] = root;
        scale(s - i - 1, ui + 1, 1.0 / root);
    }
    /* u2: U^T y = -g2, then U u2 = y (rows of kp features) */
    double *u = g + (size_t)m * kp;
    scale(s * kp, u, -1.0);
    for (int i = 0; i < s; i++) { /* column i of U above the diagonal */
        double *ui = u + (size_t)i * kp;
        eliminate(kp, ui, i, U + i, (size_t)sp, u, (size_t)kp);
        scale(kp, ui, 1.0 / U[(size_t)i * sp + i]);
    }
    for (int i = s - 1; i >= 0; i--) { /* row i of U right of the diagonal */
        const double *row = U + (size_t)i * sp;
        double *ui = u + (size_t)i * kp;
        eliminate(kp, ui, s - 1 - i, row + i + 1, 1, ui + kp, (size_t)kp);
        scale(kp, ui, 1.0 / row[i]);
    }
    /* c: R c = g1 - B12 u2, B12 = A[:m, m:] */
    for (int i = 0; i < m; i++) {
        double *ci = cp + (size_t)i * kp;
        for (int f = 0; f < kp; f++) ci[f] = g[(size_t)i * kp + f];
        const double *row = A + (size_t)i * n + m;
        for (int l = 0; l < s; l++) axpy(kp, -row[l], u + (size_t)l * kp, ci);
    }
    for (int i = m - 1; i >= 0; i--) {
        double *ci = cp + (size_t)i * kp;
        for (int l = i + 1; l < m; l++) axpy(kp, -R[(size_t)i * m + l], cp + (size_t)l * kp, ci);
        const double inv = 1.0 / R[(size_t)i * m + i];
        for (int f = 0; f < kp; f++) ci[f] *= inv;
    }
    /* w = H_0 H_1 ... H_{m-1} [0; u2], in place in g */
    for (size_t i = 0; i < (size_t)m * kp; i++) g[i] = 0.0;
    for (int j = m - 1; j >= 0; j--) {
        for (int i = 0; i < j; i++) v[i] = 0.0;
        for (int i = j; i < n; i++) v[i] = P[(size_t)i * m + j];
        reflect_rows(n, j, v, beta[j], g, kp, coord);
    }
    for (int i = 0; i < n; i++)
        for (int f = 0; f < k; f++) w[(size_t)i * k + f] = g[(size_t)i * kp + f];
    for (int i = 0; i < m; i++)
        for (int f = 0; f < k; f++) c[(size_t)i * k + f] = cp[(size_t)i * kp + f];
    return 0;
}

/* ---- the hull ------------------------------------------------------------------------------ */

static const double *hull_points;

static int
by_x_then_y(const void *a, const void *b)
{
    const double *p = hull_points + 2 * *(const int *)a, *q = hull_points + 2 * *(const int *)b;
    if (p[0] != q[0]) return p[0] < q[0] ? -1 : 1;
    if (p[1] != q[1]) return p[1] < q[1] ? -1 : 1;
    return 0;
}

static double
turn(const double *o, const double *a, const double *b)
{
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
}

int
rbf_hull(int n, const double *points, int *order, double *hull)
{
    for (int i = 0; i < n; i++) order[i] = i;
    hull_points = points;
    qsort(order, n, sizeof(int), by_x_then_y);
    hull_points = NULL;
    int h = 0;
    for (int pass = 0; pass < 2; pass++) {
        const int start = h;
        for (int t = 0; t < n; t++) {
            const double *q = points + 2 * order[pass ? n - 1 - t : t];
            while (h - start >= 2 && !(turn(hull + 2 * (h - 2), hull + 2 * (h - 1), q) > 1e-15))
                h--;
            hull[2 * h] = q[0];
            hull[2 * h + 1] = q[1];
            h++;
        }
        h--; /* each half's last point starts the other */
    }
    return h;
}

/* ---- the evaluation ------------------------------------------------------------------------ */

VECTOR_CLONES void
rbf_eval(const rbf_model *model, const double *p_in, double *at, double *features)
{
    const int n = model->n, d = model->d, r = model->r, k = model->k;
    double p[3];
    for (int a = 0; a < d; a++) {
        double x = p_in[a];
        if (x < model->lo[a]) x = model->lo[a];
        if (x > model->hi[a]) x = model->hi[a];
        p[a] = x;
    }
    if (model->hull_n > 0) {
        const double *hull = model->hull;
        const int h = model->hull_n;
        int outside = 0;
        for (int e = 0; e < h && !outside; e++) {
            const double *a = hull + 2 * e, *b = hull + 2 * ((e + 1) % h);
            const double cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
            outside = cross < -1e-12;
        }
        if (outside) { /* onto the nearest point of the hull's boundary */
            double best = INFINITY, bx = p[0], by = p[1];
            for (int e = 0; e < h; e++) {
                const double *a = hull + 2 * e, *b = hull + 2 * ((e + 1) % h);
                const double dx = b[0] - a[0], dy = b[1] - a[1];
                const double len2 = dx * dx + dy * dy;
                double t = len2 > 0 ? ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2 : 0.0;
                t = t < 0 ? 0 : t > 1 ? 1 : t;
                const double nx = a[0] + t * dx, ny = a[1] + t * dy;
                const double dist = (nx - p[0]) * (nx - p[0]) + (ny - p[1]) * (ny - p[1]);
                if (dist < best) best = dist, bx = nx, by = ny;
            }
            p[0] = bx;
            p[1] = by;
        }
    }
    for (int a = 0; a < d; a++) at[a] = p[a];
    /* constant and linear terms */
    const double *c = model->c;
    for (int f = 0; f < k; f++) features[f] = c[f];
    for (int b = 0; b < r; b++) {
        double q = 0.0;
        for (int a = 0; a < d; a++) q += (p[a] - model->origin[a]) * model->basis[a * r + b];
        const double *cb = c + (size_t)(1 + b) * k;
        for (int f = 0; f < k; f++) features[f] += q * cb[f];
    }
    /* the kernel: every key's weight row times its distance */
    const double *pts = model->points, *w = model->w;
    for (int i = 0; i < n; i++) {
        const double *pi = pts + (size_t)i * d;
        double s = 0.0;
        for (int a = 0; a < d; a++) s += (p[a] - pi[a]) * (p[a] - pi[a]);
        const double dist = sqrt(s);
        const double *wi = w + (size_t)i * k;
        for (int f = 0; f < k; f++) features[f] += dist * wi[f];
    }
}
