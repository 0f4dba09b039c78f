/* The live pose's arithmetic in plain C, number for number as keys.py's and layers.py's numpy
 * does it (no fused multiply-add, the same order of operations): the paper's linear-xy lookup
 * and one layer's blend over the pose below it.
 *
 * No Python, no allocation: the caller owns every array (row-major doubles).
 */
#ifndef PENPUPPET_COMPOSE_H
#define PENPUPPET_COMPOSE_H

#include <stddef.h> // ptrdiff_t
#include <stdint.h> // int64_t

/* A linear-xy key set compiled (keys.py's LinearXY): segments between two keys each. */
typedef struct {
    int segments, channels;
    const double *a, *b;        /* segments x 2: each segment's ends */
    const double *ab;           /* segments x 2: b - a */
    const double *len2;         /* segments: |b - a|^2, at least the nearness of one point */
    const int64_t *axis;        /* segments: 0 a row (along x), 1 a column (along y), 2 neither */
    const double *base, *delta; /* segments x channels: the values at a, and b's less a's */
} compose_linear_xy;

/* The channels at pen point (x, y) into out: the segment nearest the point (the first of
 * equals), interpolated along its own axis (formulas 3 and 4) or along itself. */
void compose_linear_xy_at(const compose_linear_xy *m, double x, double y, double *out);

/* An angle difference brought into [-pi, pi) as numpy's remainder(a + pi, 2 pi) - pi does. */
double compose_wrap(double a);

/* One layer over out: at the linear channels out += w (value - ref), at the angular ones
 * out += w wrap(value - ref), ref being out itself (override) or the rest pose (additive). */
void compose_blend(int n_linear, const ptrdiff_t *linear, int n_angular, const ptrdiff_t *angular,
                   const double *rest, const double *value, double w, int additive, double *out);

#endif
