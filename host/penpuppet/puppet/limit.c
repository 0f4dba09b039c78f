/* The safety limiter's step, written expression for expression as safety.py documents it (a
 * test holds it to a numpy transcription bit for bit): clamp the target, cap the speed so the
 * channel can brake to a stop on it, cap the change of speed, clamp the command. */
#include "limit.h"

#include <math.h> // floor, isfinite, sqrt

static double
clip(double x, double lo, double hi)
{
    x = x < lo ? lo : x;
    return x > hi ? hi : x;
}

/* The fastest speed from which slowing by dv a step still stops within distance. From speed
 * v = (n + f) dv (n whole, 0 <= f < 1) the steps until standing cover dt * dv * (n + 1) *
 * (n / 2 + f), so the speed allowed after each step is again within the bound one step of
 * braking can reach: the limit and the acceleration cap never conflict. */
static double
braking_speed(double distance, double dv, double dt)
{
    const double steps = distance / (dv * dt); /* the distance in units of dv * dt */
    const double n = floor((sqrt(1.0 + 8.0 * steps) - 1.0) / 2.0);
    const double f = clip((steps - n * (n + 1.0) / 2.0) / (n + 1.0), 0.0, 1.0 - 1e-12);
    return (n + f) * dv;
}

void
limit_step(int n, double dt, const double *lo, const double *hi, const double *vmax,
           const double *amax, double *position, double *velocity, const double *target,
           double *out)
{
    for (int i = 0; i < n; i++) {
        const double p = position[i];
        const double t = clip(isfinite(target[i]) ? target[i] : p, lo[i], hi[i]);
        const double err = t - p;
        const double dv = amax[i] * dt;
        const double brake = braking_speed(fabs(err), dv, dt);
        double v = clip(err / dt, -vmax[i], vmax[i]);
        v = clip(v, -brake, brake);
        v = clip(v, velocity[i] - dv, velocity[i] + dv);
        v = clip(v, -vmax[i], vmax[i]);
        const double next = clip(p + v * dt, lo[i], hi[i]);
        velocity[i] = (next - p) / dt;
        position[i] = next;
        out[i] = next;
    }
}
