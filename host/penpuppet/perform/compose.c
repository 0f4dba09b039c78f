/* The live pose's arithmetic (compose.h): each expression is the one numpy evaluates in
 * keys.py's LinearXY and layers.py's Composer, in the same order, so the numbers agree bit for
 * bit (built without contraction into fused multiply-adds). */
#include "compose.h" // compose_linear_xy, compose_linear_xy_at, compose_wrap, compose_blend

#include <math.h> // fmod, copysign, isnan

#define PI 3.14159265358979323846 /* the double nearest pi, numpy's np.pi */

/* ---- linear-xy ------------------------------------------------------------------------------ */

/* np.clip(v, 0, 1): NaN stays NaN */
static double
clip01(double v)
{
    if (isnan(v)) return v;
    v = v > 0.0 ? v : 0.0;
    return v < 1.0 ? v : 1.0;
}

void
compose_linear_xy_at(const compose_linear_xy *m, double x, double y, double *out)
{
    int best = 0;
    double best_d = 0.0, best_along = 0.0;
    for (int s = 0; s < m->segments; s++) {
        const double *a = m->a + 2 * s, *ab = m->ab + 2 * s;
        const double along = clip01(((x - a[0]) * ab[0] + (y - a[1]) * ab[1]) / m->len2[s]);
        const double ex = (a[0] + along * ab[0]) - x, ey = (a[1] + along * ab[1]) - y;
        const double d = ex * ex + ey * ey;
        if (s == 0 || d < best_d || (isnan(d) && !isnan(best_d))) { /* np.argmin: NaN first */
            best = s, best_d = d, best_along = along;
        }
        if (isnan(best_d)) break;
    }
    double t = best_along; /* a diagonal pair: along the line between them */
    const int64_t axis = m->axis[best];
    if (axis != 2) { /* (3) along x on a horizontal line, (4) along y on a vertical one */
        const double lo = m->a[2 * best + axis], hi = m->b[2 * best + axis];
        const double v = ((axis == 0 ? x : y) - lo) / (hi - lo);
        const double above = v > 0.0 ? v : 0.0; /* Python's max(0.0, v) */
        t = above < 1.0 ? above : 1.0;          /* and min(1.0, ...) */
    }
    const double *base = m->base + (ptrdiff_t)best * m->channels;
    const double *delta = m->delta + (ptrdiff_t)best * m->channels;
    for (int c = 0; c < m->channels; c++) out[c] = base[c] + t * delta[c];
}

/* ---- layers ------------------------------------------------------------------------------- */

/* numpy's npy_remainder: fmod, then the divisor's sign */
static double
numpy_remainder(double a, double b)
{
    double mod = fmod(a, b);
    if (!b) return mod;
    if (mod) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

double
compose_wrap(double a)
{
    return numpy_remainder(a + PI, 2.0 * PI) - PI;
}

void
compose_blend(int n_linear, const ptrdiff_t *linear, int n_angular, const ptrdiff_t *angular,
              const double *rest, const double *value, double w, int additive, double *out)
{
    const double *ref = additive ? rest : out;
    for (int k = 0; k < n_linear; k++) {
        const ptrdiff_t i = linear[k];
        out[i] = out[i] + w * (value[i] - ref[i]);
    }
    for (int k = 0; k < n_angular; k++) {
        const ptrdiff_t i = angular[k];
        out[i] = out[i] + w * compose_wrap(value[i] - ref[i]);
    }
}
