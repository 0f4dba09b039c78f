/* Spatial keyframing's radial basis functions in plain C: phi(r) = r plus a degree-1 polynomial.
 *
 * The fit solves the interpolation system [A P; P^T 0][w; c] = [f; 0] (A_ij = |p_i - p_j|, P the
 * polynomial's terms at the keys) by the null-space method: Householder reflections that bring P
 * to triangular form turn the system into one of size n - m whose matrix is negative definite for
 * distinct keys (the linear kernel is conditionally negative definite of order 1), solved by
 * Cholesky. That is half the work of the LU a general solver does, with no pivoting.
 *
 * No Python, no allocation: the caller owns every array (row-major doubles).
 */
#ifndef PENPUPPET_RBF_H
#define PENPUPPET_RBF_H

#include <stddef.h> // size_t

/* The fit is two steps, so that a key set whose values change on the same points reuses the
 * first: rbf_factor depends on the points only (the reflections, B12 and the Cholesky factor),
 * rbf_solve on the factor and the features. */

/* doubles the factor of n keys with m polynomial terms keeps */
size_t rbf_factor_size(int n, int m);

/* doubles of scratch rbf_factor and rbf_solve need (for k features) */
size_t rbf_scratch_size(int n, int m, int k);

/* doubles of work space rbf_fit needs: a factor and its scratch */
size_t rbf_fit_work(int n, int m, int k);

/* Factors the system of n keys at points (n x d, d 2 or 3). The polynomial is 1 and the r
 * coordinates (p - origin) . basis[:, j] (basis is d x r), so m = 1 + r (at most 4). Returns 0,
 * or -1 when the system is not definite (keys that coincide, or a basis that does not span
 * them): the caller solves it another way. */
int rbf_factor(int n, int d, const double *points, int r, const double *origin, const double *basis,
               double *factor, double *scratch);

/* The kernel weights w (n x k) and the polynomial's coefficients c (m x k) of features (n x k)
 * from a factor of the keys' system. */
void rbf_solve(int n, int r, const double *factor, int k, const double *features, double *scratch,
               double *w, double *c);

/* Both steps, the factor kept at the start of work. Returns 0 or -1 as rbf_factor does. */
int rbf_fit(int n, int d, const double *points, int r, const double *origin, const double *basis,
            int k, const double *features, double *work, double *w, double *c);

/* The features of n keys from their channel values (n x (roots + angles)): each row's roots as
 * they are, then the cosines of its angles, then their sines (n x (roots + 2 angles)). */
void rbf_features(int n, int roots, int angles, const double *values, double *features);

/* The corners of the convex hull of n 2D points (n x 2), anticlockwise from the lowest-leftmost,
 * collinear points dropped (Andrew's monotone chain). Writes them to hull (room for 2n rows of 2)
 * and returns their count. order is work space for n ints. */
int rbf_hull(int n, const double *points, int *order, double *hull);

/* The same for points already in that order (order NULL) or taken in the given order. */
int rbf_hull_sorted(int n, const double *points, const int *order, double *hull);

/* A fitted interpolant, ready to evaluate. Arrays are the caller's and outlive the model. */
typedef struct {
    int n, d, r, k;        /* keys, dimensions (2 or 3), polynomial terms past 1, features */
    const double *points;  /* n x d */
    const double *w;       /* n x k */
    const double *c;       /* (1 + r) x k */
    const double *origin;  /* d */
    const double *basis;   /* d x r */
    const double *lo, *hi; /* d: the keys' bounding box */
    int hull_n;            /* corners of the keys' convex hull on the panel, 0 for none */
    const double *hull;    /* hull_n x 2, anticlockwise */
} rbf_model;

/* The interpolant's k features at point p (d values), with p first clamped onto the keys'
 * bounding box and, with a hull, projected onto its nearest edge when outside it. Writes the
 * point used to at (d values). */
void rbf_eval(const rbf_model *model, const double *p, double *at, double *features);

#endif
