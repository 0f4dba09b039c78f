/* One step of the safety limiter: the contract of safety.py, in C so that a tick's limiting
 * costs microseconds rather than a hundred numpy calls' worth on a cold cache. */
#ifndef PENPUPPET_LIMIT_H
#define PENPUPPET_LIMIT_H

/* The next command of n channels toward target, within every limit. lo, hi, vmax (the speed
 * limit, already scaled by a soft start) and amax are per channel; position and velocity are
 * the last command and its speed, updated in place; out receives the new command. dt > 0, and
 * lo < hi, vmax > 0, amax > 0 (Safety checks them once). A target that is not finite holds the
 * channel where it is. */
void limit_step(int n, double dt, const double *lo, const double *hi, const double *vmax,
                const double *amax, double *position, double *velocity, const double *target,
                double *out);

#endif
