/* Spatial keyframing's radial basis functions: the fit, the hull, the evaluation (see rbf.h). */
#include "rbf.h"

#include <math.h>   // sqrt, fabs, copysign, sin, cos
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

/* row <- row - sum over l < count of coefs[l * stride] * rows[l * ld], over 4 nv values kept
 * in registers: one pass over the other rows for the whole block. A narrow block takes the rows
 * in turns into sets of sums (sets * nv <= 8), so that its sums do not wait on one another. */
INLINE void
eliminate_block(const int nv, double *row, int count, const double *coefs, size_t stride,
                const double *rows, size_t ld)
{
    enum { MAX = 8 };
    const int sets = nv >= 5 ? 1 : nv >= 3 ? 2 : 4;
    v4 acc[4][MAX];
    for (int t = 0; t < sets; t++)
        for (int v = 0; v < nv; v++) acc[t][v] = (v4){0.0, 0.0, 0.0, 0.0};
    int l = 0;
    for (; l + sets <= count; l += sets)
        for (int t = 0; t < sets; t++) {
            const double a = coefs[(size_t)(l + t) * stride];
            const double *other = rows + (size_t)(l + t) * ld;
            for (int v = 0; v < nv; v++) acc[t][v] += a * load4(other + 4 * v);
        }
    for (; l < count; l++) {
        const double a = coefs[(size_t)l * stride];
        const double *other = rows + (size_t)l * ld;
        for (int v = 0; v < nv; v++) acc[0][v] += a * load4(other + 4 * v);
    }
    for (int v = 0; v < nv; v++) {
        v4 sum = acc[0][v];
        for (int t = 1; t < sets; t++) sum += acc[t][v];
        store4(row + 4 * v, load4(row + 4 * v) - sum);
    }
}

/* The same over len values (a multiple of 4): the step of a row-by-row Cholesky factorisation
 * and of a triangular solve with many right-hand sides, 32 values a pass. */
INLINE void
eliminate(int len, double *row, int count, const double *coefs, size_t stride,
          const double *rows, size_t ld)
{
    int f = 0;
    for (; f + 32 <= len; f += 32) eliminate_block(8, row + f, count, coefs, stride, rows + f, ld);
    switch ((len - f) / 4) { /* each a block of registers the compiler can count */
    case 7: eliminate_block(7, row + f, count, coefs, stride, rows + f, ld); break;
    case 6: eliminate_block(6, row + f, count, coefs, stride, rows + f, ld); break;
    case 5: eliminate_block(5, row + f, count, coefs, stride, rows + f, ld); break;
    case 4: eliminate_block(4, row + f, count, coefs, stride, rows + f, ld); break;
    case 3: eliminate_block(3, row + f, count, coefs, stride, rows + f, ld); break;
    case 2: eliminate_block(2, row + f, count, coefs, stride, rows + f, ld); break;
    case 1: eliminate_block(1, row + f, count, coefs, stride, rows + f, ld); break;
    default: break;
    }
}

/* the sum of x y over len values, four partial sums at a time */
INLINE double
dot(int len, const double *x, const double *y)
{
    v4 acc = {0.0, 0.0, 0.0, 0.0};
    int i = 0;
    for (; i + 4 <= len; i += 4) acc += load4(x + i) * load4(y + i);
    double s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (; i < len; i++) s += x[i] * y[i];
    return s;
}

INLINE void
scale(int len, double *row, double by)
{
    int f = 0;
    for (; f + 4 <= len; f += 4) store4(row + f, by * load4(row + f));
    for (; f < len; f++) row[f] *= by;
}

/* Where the factor's arrays sit in its block: the Householder vectors as rows (Vt, m rows of
 * stride ld, row j zero before j and past n), T of Q = I - V T V^T (m x m, upper), R (m x m),
 * B12 (m x s) and the Cholesky factor U of -B22 (s rows of stride sp). Rows are padded past their
 * last column (with zeros) so that every row operation runs in whole vectors. */
typedef struct {
    double *Vt, *T, *R, *B12, *U;
    int m, s, sp, ld;
} factor_parts;

INLINE factor_parts
parts(int n, int r, double *factor)
{
    factor_parts f;
    f.m = 1 + r;
    f.s = n - f.m;
    f.sp = padded(f.s + 4);
    f.ld = padded(n + 4);
    f.Vt = factor;
    f.T = f.Vt + (size_t)f.m * f.ld;
    f.R = f.T + (size_t)f.m * f.m;
    f.B12 = f.R + (size_t)f.m * f.m;
    f.U = f.B12 + (size_t)f.m * f.s;
    return f;
}

size_t
rbf_factor_size(int n, int m)
{
    const size_t s = (size_t)(n - m), sp = (size_t)padded(n - m + 4), ld = (size_t)padded(n + 4);
    return (size_t)m * ld + 2 * (size_t)m * m + (size_t)m * s + s * sp;
}

size_t
rbf_scratch_size(int n, int m, int k)
{
    /* the factorisation: A (n x n), P (n x m), Yt and Zt (m rows of ld each), the coordinates
     * (3 x n), M and W (m x m each); the solve: g (n x kp), three rows of m x kp */
    const size_t kp = (size_t)padded(k), ld = (size_t)padded(n + 4);
    const size_t factoring = (size_t)n * n + (size_t)n * m + 2 * (size_t)m * ld + 3 * (size_t)n
                             + 2 * (size_t)m * m;
    const size_t solving = (size_t)n * kp + 3 * (size_t)m * kp;
    return factoring > solving ? factoring : solving;
}

size_t
rbf_fit_work(int n, int m, int k)
{
    return rbf_factor_size(n, m) + rbf_scratch_size(n, m, k);
}

/* ---- the factorisation ---------------------------------------------------------------------- */

/* P = Q [R; 0] by Householder reflections, Q = H_0 ... H_{m-1} = I - V T V^T. Returns -1 when
 * P's columns are not independent. */
INLINE int
factor_polynomial(int n, int d, const double *points, int r, const double *origin,
                  const double *basis, double *P, factor_parts f)
{
    const int m = f.m;
    for (int i = 0; i < n; i++) {
        const double *pi = points + (size_t)i * d;
        P[(size_t)i * m] = 1.0;
        for (int b = 0; b < r; b++) {
            double s = 0.0;
            for (int a = 0; a < d; a++) s += (pi[a] - origin[a]) * basis[(size_t)a * r + b];
            P[(size_t)i * m + 1 + b] = s;
        }
    }
    double beta[4];
    for (int j = 0; j < m; j++) {
        double norm = 0.0;
        for (int i = j; i < n; i++) norm += P[(size_t)i * m + j] * P[(size_t)i * m + j];
        norm = sqrt(norm);
        if (norm < 1e-12) return -1; /* the polynomial's terms are not independent on the keys */
        double *v = f.Vt + (size_t)j * f.ld;
        const double x0 = P[(size_t)j * m + j];
        const double alpha = -copysign(norm, x0);
        for (int i = 0; i < j; i++) v[i] = 0.0;
        v[j] = x0 - alpha;
        for (int i = j + 1; i < n; i++) v[i] = P[(size_t)i * m + j];
        for (int i = n; i < f.ld; i++) v[i] = 0.0;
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
        for (int col = 0; col < m; col++)
            f.R[(size_t)j * m + col] = col < j ? 0.0 : P[(size_t)j * m + col];
    }
    /* T column by column: T[:j, j] = -beta_j T[:j, :j] V[:, :j]^T v_j */
    for (int j = 0; j < m; j++) {
        double vv[4];
        for (int l = 0; l < j; l++)
            vv[l] = dot(n, f.Vt + (size_t)l * f.ld, f.Vt + (size_t)j * f.ld);
        for (int i = 0; i < m; i++) {
            double t = 0.0;
            if (i < j)
                for (int l = i; l < j; l++) t -= beta[j] * f.T[(size_t)i * m + l] * vv[l];
            f.T[(size_t)i * m + j] = i == j ? beta[j] : t;
        }
    }
    return 0;
}

/* Row i of A's upper triangle (len values past the diagonal, at row) into Y = A V, for m (a
 * constant once inlined) columns of V: Y_i gets the row's dot products with V, each later Y_j
 * its term A_ij V_i. V and Y are rows of stride ld from the first value past the diagonal; vi
 * and yi are column i of V and Y. */
INLINE void
upper_row_times_v(const int m, int len, const double *row, const double *V, size_t ld,
                  const double *vi, const double *Y, double *yi)
{
    v4 acc[4] = {{0.0}};
    double *Yw = (double *)Y;
    int j = 0;
    for (; j + 4 <= len; j += 4) {
        const v4 a = load4(row + j);
        for (int c = 0; c < m; c++) {
            acc[c] += a * load4(V + (size_t)c * ld + j);
            store4(Yw + (size_t)c * ld + j, load4(Yw + (size_t)c * ld + j) + vi[c] * a);
        }
    }
    for (int c = 0; c < m; c++) {
        double s = (acc[c][0] + acc[c][1]) + (acc[c][2] + acc[c][3]);
        for (int t = j; t < len; t++) {
            s += row[t] * V[(size_t)c * ld + t];
            Yw[(size_t)c * ld + t] += vi[c] * row[t];
        }
        yi[c] += s;
    }
}

VECTOR_CLONES int
rbf_factor(int n, int d, const double *points, int r, const double *origin, const double *basis,
           double *factor, double *scratch)
{
    const int m = 1 + r;
    if (n < m || m > 4 || d < 2 || d > 3) return -1;
    const factor_parts f = parts(n, r, factor);
    const size_t ld = (size_t)f.ld;
    double *A = scratch; /* upper triangle only: A is symmetric with a zero diagonal */
    double *P = A + (size_t)n * n;
    double *Yt = P + (size_t)n * m;
    double *Zt = Yt + (size_t)m * ld;
    double *coord = Zt + (size_t)m * ld;
    double *M = coord + 3 * (size_t)n;
    double *W = M + (size_t)m * m;
    if (factor_polynomial(n, d, points, r, origin, basis, P, f) < 0) return -1;

    /* A's upper triangle, one coordinate at a time along each row */
    for (int a = 0; a < d; a++)
        for (int j = 0; j < n; j++) coord[(size_t)a * n + j] = points[(size_t)j * d + a];
    for (int i = 0; i < n; i++) {
        double *restrict row = A + (size_t)i * n;
        const double *restrict cx = coord, *restrict cy = coord + n;
        const double x = cx[i], y = cy[i];
        for (int j = i + 1; j < n; j++) row[j] = (x - cx[j]) * (x - cx[j]) + (y - cy[j]) * (y - cy[j]);
        if (d == 3) {
            const double *restrict cz = coord + 2 * (size_t)n;
            const double z = cz[i];
            for (int j = i + 1; j < n; j++) row[j] += (z - cz[j]) * (z - cz[j]);
        }
        for (int j = i + 1; j < n; j++) row[j] = sqrt(row[j]);
    }
    /* Q^T A Q = A - Z V^T - V Z^T with Z = Y T - (1/2) V T^T M T, Y = A V, M = V^T A V: one pass
     * over A for Y, one for the rows of B the solve needs */
    for (size_t i = 0; i < (size_t)m * ld; i++) Yt[i] = 0.0;
    for (int i = 0; i < n; i++) {
        double vi[4], yi[4] = {0.0, 0.0, 0.0, 0.0};
        for (int c = 0; c < m; c++) vi[c] = f.Vt[(size_t)c * ld + i];
        const double *row = A + (size_t)i * n + i + 1;
        const int len = n - i - 1;
        switch (m) { /* the column count a constant in each */
        case 1: upper_row_times_v(1, len, row, f.Vt + i + 1, ld, vi, Yt + i + 1, yi); break;
        case 2: upper_row_times_v(2, len, row, f.Vt + i + 1, ld, vi, Yt + i + 1, yi); break;
        case 3: upper_row_times_v(3, len, row, f.Vt + i + 1, ld, vi, Yt + i + 1, yi); break;
        default: upper_row_times_v(4, len, row, f.Vt + i + 1, ld, vi, Yt + i + 1, yi); break;
        }
        for (int c = 0; c < m; c++) Yt[(size_t)c * ld + i] += yi[c];
    }
    for (int a = 0; a < m; a++)
        for (int b = 0; b < m; b++)
            M[(size_t)a * m + b] = dot(n, f.Vt + (size_t)a * ld, Yt + (size_t)b * ld);
    for (int a = 0; a < m; a++) /* W = T^T M T, row a: sum over i, j of T[i][a] M[i][j] T[j][b] */
        for (int b = 0; b < m; b++) {
            double s = 0.0;
            for (int i = 0; i <= a; i++)
                for (int j = 0; j <= b; j++)
                    s += f.T[(size_t)i * m + a] * M[(size_t)i * m + j] * f.T[(size_t)j * m + b];
            W[(size_t)a * m + b] = s;
        }
    for (int c = 0; c < m; c++) { /* Zt = T^T Yt - (1/2) W Vt, zero past n */
        double *zc = Zt + (size_t)c * ld;
        for (size_t i = 0; i < ld; i++) zc[i] = 0.0;
        for (int b = 0; b <= c; b++) axpy(n, f.T[(size_t)b * m + c], Yt + (size_t)b * ld, zc);
        for (int b = 0; b < m; b++) axpy(n, -0.5 * W[(size_t)c * m + b], f.Vt + (size_t)b * ld, zc);
    }
    /* B12 = rows 0..m-1 of Q^T A Q past column m; -B22's upper triangle into U's rows */
    const int s = f.s, sp = f.sp;
    for (int a = 0; a < m; a++) {
        double *out = f.B12 + (size_t)a * s;
        const double *row = A + (size_t)a * n + m;
        for (int j = 0; j < s; j++) out[j] = row[j];
        for (int c = 0; c < m; c++) {
            axpy(s, -Zt[(size_t)c * ld + a], f.Vt + (size_t)c * ld + m, out);
            axpy(s, -f.Vt[(size_t)c * ld + a], Zt + (size_t)c * ld + m, out);
        }
    }
    for (int i = 0; i < s; i++) {
        const int gi = m + i;
        double *restrict ui = f.U + (size_t)i * sp;
        const double *restrict row = A + (size_t)gi * n + m;
        for (int l = 0; l <= i; l++) ui[l] = 0.0;
        memcpy(ui + i + 1, row + i + 1, sizeof(double) * (size_t)(s - i - 1));
        for (int l = s; l < sp; l++) ui[l] = 0.0;
        /* B22's row: A's minus Z_i V^T and V_i Z^T (the rows past n are zero) */
        const int len = padded(s - i);
        eliminate(len, ui + i, m, Zt + gi, ld, f.Vt + gi, ld);
        eliminate(len, ui + i, m, f.Vt + gi, ld, Zt + gi, ld);
        scale(s - i, ui + i, -1.0);
    }
    /* -B22 = U^T U, U upper triangular, row by row: row i of U is (-B22's row i - the earlier
     * rows, each times its entry in column i) over U_ii */
    for (int i = 0; i < s; i++) {
        double *ui = f.U + (size_t)i * sp + i; /* from the diagonal on */
        eliminate(padded(s - i), ui, i, f.U + i, (size_t)sp, f.U + i, (size_t)sp);
        if (!(ui[0] > 1e-14)) return -1; /* not definite: keys too close to tell apart */
        const double root = sqrt(ui[0]);
        ui[0] = root;
        scale(s - i - 1, ui + 1, 1.0 / root);
    }
    return 0;
}

/* ---- the solve ------------------------------------------------------------------------------ */

/* x <- x - V T' V^T x over n rows of kp values, T' = T^T (transposed) or T; X, X2 are m x kp */
INLINE void
reflect_block(int n, factor_parts f, int transposed, double *x, int kp, double *X, double *X2)
{
    const int m = f.m;
    for (int c = 0; c < m; c++) { /* X = -V^T x (eliminate subtracts) */
        double *xc = X + (size_t)c * kp;
        for (int j = 0; j < kp; j++) xc[j] = 0.0;
        eliminate(kp, xc, n - c, f.Vt + (size_t)c * f.ld + c, 1, x + (size_t)c * kp, (size_t)kp);
    }
    for (int c = 0; c < m; c++) { /* X2 = -T' X */
        double *out = X2 + (size_t)c * kp;
        for (int j = 0; j < kp; j++) out[j] = 0.0;
        for (int b = 0; b < m; b++) {
            const double t = transposed ? f.T[(size_t)b * m + c] : f.T[(size_t)c * m + b];
            if (t != 0.0) axpy(kp, -t, X + (size_t)b * kp, out);
        }
    }
    for (int i = 0; i < n; i++) /* x_i += sum over c of V_ic X2_c, i.e. x - V T' V^T x */
        eliminate(kp, x + (size_t)i * kp, m, f.Vt + i, (size_t)f.ld, X2, (size_t)kp);
}

VECTOR_CLONES void
rbf_solve(int n, int r, const double *factor, int k, const double *features, double *scratch,
          double *w, double *c)
{
    const factor_parts f = parts(n, r, (double *)factor);
    const int m = f.m, s = f.s, sp = f.sp, kp = padded(k);
    double *g = scratch;
    double *X = g + (size_t)n * kp;
    double *X2 = X + (size_t)m * kp;
    double *cp = X2 + (size_t)m * kp;
    for (int i = 0; i < n; i++) {
        double *gi = g + (size_t)i * kp;
        memcpy(gi, features + (size_t)i * k, sizeof(double) * k);
        for (int j = k; j < kp; j++) gi[j] = 0.0;
    }
    reflect_block(n, f, 1, g, kp, X, X2); /* g = Q^T features */
    /* u2: U^T y = -g2, then U u2 = y (rows of kp features) */
    double *u = g + (size_t)m * kp;
    scale(s * kp, u, -1.0);
    for (int i = 0; i < s; i++) { /* column i of U above the diagonal */
        double *ui = u + (size_t)i * kp;
        eliminate(kp, ui, i, f.U + i, (size_t)sp, u, (size_t)kp);
        scale(kp, ui, 1.0 / f.U[(size_t)i * sp + i]);
    }
    for (int i = s - 1; i >= 0; i--) { /* row i of U right of the diagonal */
        const double *row = f.U + (size_t)i * sp;
        double *ui = u + (size_t)i * kp;
        eliminate(kp, ui, s - 1 - i, row + i + 1, 1, ui + kp, (size_t)kp);
        scale(kp, ui, 1.0 / row[i]);
    }
    /* c: R c = g1 - B12 u2 */
    for (int i = 0; i < m; i++) {
        double *ci = cp + (size_t)i * kp;
        memcpy(ci, g + (size_t)i * kp, sizeof(double) * kp);
        eliminate(kp, ci, s, f.B12 + (size_t)i * s, 1, u, (size_t)kp);
    }
    for (int i = m - 1; i >= 0; i--) {
        double *ci = cp + (size_t)i * kp;
        for (int l = i + 1; l < m; l++) axpy(kp, -f.R[(size_t)i * m + l], cp + (size_t)l * kp, ci);
        scale(kp, ci, 1.0 / f.R[(size_t)i * m + i]);
    }
    /* w = Q [0; u2], in place in g */
    for (size_t i = 0; i < (size_t)m * kp; i++) g[i] = 0.0;
    reflect_block(n, f, 0, g, kp, X, X2);
    for (int i = 0; i < n; i++) memcpy(w + (size_t)i * k, g + (size_t)i * kp, sizeof(double) * k);
    for (int i = 0; i < m; i++) memcpy(c + (size_t)i * k, cp + (size_t)i * kp, sizeof(double) * k);
}

VECTOR_CLONES int
rbf_fit(int n, int d, const double *points, int r, const double *origin, const double *basis,
        int k, const double *features, double *work, double *w, double *c)
{
    double *scratch = work + rbf_factor_size(n, 1 + r);
    if (rbf_factor(n, d, points, r, origin, basis, work, scratch) < 0) return -1;
    rbf_solve(n, r, work, k, features, scratch, w, c);
    return 0;
}

/* ---- the features -------------------------------------------------------------------------- */

typedef long long v4i __attribute__((vector_size(32)));

INLINE v4i
bits4(v4 x)
{
    v4i b;
    memcpy(&b, &x, sizeof b);
    return b;
}

INLINE v4
doubles4(v4i b)
{
    v4 x;
    memcpy(&x, &b, sizeof x);
    return x;
}

/* sine and cosine of four values below 1e6 in size, to about an ulp: x = q pi/2 + t with
 * |t| <= pi/4 (Cody and Waite's reduction with fdlibm's split of pi/2, whose first part times
 * q < 2^20 is exact), fdlibm's kernel polynomials for t, then q mod 4 swaps and signs them. */
INLINE void
sincos4(v4 x, v4 *sine, v4 *cosine)
{
    const double shift = 6755399441055744.0; /* 1.5 * 2^52: adding it rounds to an integer */
    const v4 big = x * 0.63661977236758134308 + shift;
    const v4 q = big - shift;
    const v4 t = (x - q * 1.57079632673412561417e+00) - q * 6.07710050650619224932e-11;
    const v4 z = t * t;
    const v4 sp = -1.66666666666666324348e-01
                  + z * (8.33333333332248946124e-03
                         + z * (-1.98412698298579493134e-04
                                + z * (2.75573137070700676789e-06
                                       + z * (-2.50507602534068634195e-08
                                              + z * 1.58969099521155010221e-10))));
    const v4 cp = 4.16666666666666019037e-02
                  + z * (-1.38888888888741095749e-03
                         + z * (2.48015872894767294178e-05
                                + z * (-2.75573143513906633035e-07
                                       + z * (2.08757232129817482790e-09
                                              + z * -1.13596475577881948265e-11))));
    const v4i st = bits4(t + t * z * sp), ct = bits4((1.0 - 0.5 * z) + z * z * cp);
    const v4i quadrant = bits4(big) & 3; /* the low bits of q (two's complement below 0) */
    const v4i odd = (quadrant & 1) != 0, sign = (v4i){0, 0, 0, 0} + (long long)(1ULL << 63);
    const v4i s = (odd & ct) | (~odd & st), c = (odd & st) | (~odd & ct);
    *sine = doubles4(s ^ (((quadrant & 2) != 0) & sign));
    *cosine = doubles4(c ^ ((((quadrant + 1) & 2) != 0) & sign));
}

VECTOR_CLONES void
rbf_features(int n, int roots, int angles, const double *values, double *features)
{
    const int size = roots + angles, k = roots + 2 * angles;
    for (int i = 0; i < n; i++) {
        const double *v = values + (size_t)i * size + roots;
        double *f = features + (size_t)i * k;
        double *cosines = f + roots, *sines = f + roots + angles;
        for (int j = 0; j < roots; j++) f[j] = v[j - roots];
        for (int j = 0; j < angles; j += 4) {
            const int len = angles - j < 4 ? angles - j : 4;
            double x[4] = {0.0, 0.0, 0.0, 0.0};
            int near = 1;
            for (int t = 0; t < len; t++) {
                x[t] = v[j + t];
                near &= fabs(x[t]) < 1e6;
            }
            if (!near) { /* far turns (or NaN): the library's own reduction */
                for (int t = 0; t < len; t++) {
                    sines[j + t] = sin(x[t]);
                    cosines[j + t] = cos(x[t]);
                }
                continue;
            }
            v4 s4, c4;
            sincos4(load4(x), &s4, &c4);
            if (len == 4) {
                store4(sines + j, s4);
                store4(cosines + j, c4);
            } else {
                for (int t = 0; t < len; t++) sines[j + t] = s4[t], cosines[j + t] = c4[t];
            }
        }
    }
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
rbf_hull_sorted(int n, const double *points, const int *order, double *hull)
{
    int h = 0;
    for (int pass = 0; pass < 2; pass++) {
        const int start = h;
        for (int t = 0; t < n; t++) {
            const int i = pass ? n - 1 - t : t;
            const double *q = points + 2 * (order ? order[i] : i);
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

int
rbf_hull(int n, const double *points, int *order, double *hull)
{
    for (int i = 0; i < n; i++) order[i] = i;
    hull_points = points;
    qsort(order, n, sizeof(int), by_x_then_y);
    hull_points = NULL;
    return rbf_hull_sorted(n, points, order, hull);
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
