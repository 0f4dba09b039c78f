/*
 * What the solver's own files share (ccd.c: the tree and the solve; ccd_sweep.c: CCD;
 * ccd_lsq.c: the least-squares polish and relaxation): the solver's state, one solve's goal,
 * the tuning, and the small steps every part takes. Not an interface: callers use ccd.h.
 *
 * Rotations are kept as unit complex numbers (cos, sin) so that a step costs no
 * trigonometry; only limited joints track their angle exactly every step.
 */
#ifndef PENPUPPET_CCD_INTERNAL_H
#define PENPUPPET_CCD_INTERNAL_H

#include <math.h>   /* cos, sin */
#include <stddef.h> /* size_t */
#include <string.h> /* memcpy */

#include "ccd.h" /* ccd_solver */

#define NUDGE_RAD 0.15    /* bend given to a stalled straight chain */
#define MAX_NUDGES 2      /* nudges per solve before accepting the best reach */
#define STALL_REL 1e-12   /* relative error decrease that counts as no progress */
#define INNER_PASSES 8    /* passes over one segment per iteration, at most */
#define INNER_GAIN 0.01   /* a pass must cut a segment's error by this share to go on */
#define SLOW_RATE 0.5     /* a sweep keeping more than this share of the error is slow */
#define DLS_TRIES 4       /* damping increases per least-squares step before giving up */
#define DLS_MAX_STEP 0.5  /* radians: the largest joint change of one least-squares step */
#define POLISH_STEPS 60   /* projected least-squares steps after CCD stalls short of the goal */
#define RESTARTS 16       /* fresh starts tried when a goal that may be reachable is missed */
#define RESTART_ITER 60   /* CCD iterations of one fresh start */
#define RELAX_FROM 0.35   /* radians: a solve that moved a joint this far relaxes toward the start */
#define RELAX_STEPS 40    /* null-space steps toward the start pose, at most */
#define AT_LIMIT 1e-9     /* radians: this close to a limit, a joint counts as resting on it */

struct ccd_solver {
    int n;
    int root;
    int *parent;
    int *order;
    double *length;
    double *lo, *hi;
    unsigned char *limited;
    /* scratch, one entry per joint */
    double *px, *py;         /* world positions */
    double *dc, *ds;         /* world link directions */
    double *rc, *rs;         /* relative rotations */
    double *c0, *s0;         /* relative rotations at the start of a solve */
    double *best_a, *best_rc, *best_rs;
    double *keep_a, *keep_rc, *keep_rs; /* the best of several starts */
    double *a0;              /* angles at the start of a solve (limited joints clamped) */
    unsigned char *frozen;   /* per adjustable joint: held at its limit in a least-squares step */
    unsigned long long rng;  /* the fresh starts' generator, seeded the same for every solve */
    int *mark;               /* per joint flags, see MARK_* */
    int *first, *count;      /* CSR of the active effectors below each joint */
    int *members;            /* capacity n * depth */
    int *adj;                /* adjustable joints, children first */
    int *seg_bottom, *seg_top; /* segments: chains of joints with the same effectors below */
    int *seg_of;             /* segment a joint was assigned to, or -1 */
    int *stack;              /* scratch for walking a segment top-down */
    int depth;
    /* damped least squares scratch, grown on demand */
    double *jac, *gram, *delta, *trial;
    size_t jac_cap, gram_cap;
    /* scratch, one entry per effector (capacity n) */
    double *ex, *ey, *gx, *gy;
    int *active;             /* indices into the caller's effector list */
};

typedef struct ccd_solver Solver;

enum { MARK_MOVED_PATH = 1, MARK_ADJUSTABLE = 2 };

/* Everything one solve needs besides the solver's scratch. */
typedef struct {
    double *angle;
    const int *eff;
    const unsigned char *moved;
    int na, n_adj, n_seg;
    double rx, ry, tol, tol2;
} Goal;

/* ---------------------------------------------------------------- shared steps */

/* Joint j's world direction and position from its parent's and its own rotation. */
static inline void
place(Solver *S, int j)
{
    int p = S->parent[j];
    double c = S->dc[p] * S->rc[j] - S->ds[p] * S->rs[j];
    double s = S->ds[p] * S->rc[j] + S->dc[p] * S->rs[j];
    S->dc[j] = c;
    S->ds[j] = s;
    S->px[j] = S->px[p] + S->length[j] * c;
    S->py[j] = S->py[p] + S->length[j] * s;
}

static inline void
forward(Solver *S, double rx, double ry)
{
    int r = S->root;
    S->dc[r] = S->rc[r];
    S->ds[r] = S->rs[r];
    S->px[r] = rx;
    S->py[r] = ry;
    for (int i = 1; i < S->n; i++) place(S, S->order[i]);
}

static inline double
clamp(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

static inline void
set_rotation(Solver *S, int j, double a)
{
    S->rc[j] = cos(a);
    S->rs[j] = sin(a);
}

/* Turns joint j by d radians, stopping at its limits. */
static inline void
turn(Solver *S, double *angle, int j, double d)
{
    if (S->limited[j]) {
        angle[j] = clamp(angle[j] + d, S->lo[j], S->hi[j]);
        set_rotation(S, j, angle[j]);
    } else {
        double c = cos(d), s = sin(d);
        double t = S->rc[j] * c - S->rs[j] * s;
        S->rs[j] = S->rs[j] * c + S->rc[j] * s;
        S->rc[j] = t;
    }
}

static inline double
load_effectors(Solver *S, int na, const int *eff)
{
    double e = 0.0;
    for (int a = 0; a < na; a++) {
        int j = eff[S->active[a]];
        S->ex[a] = S->px[j];
        S->ey[a] = S->py[j];
        double dx = S->ex[a] - S->gx[a], dy = S->ey[a] - S->gy[a];
        e += dx * dx + dy * dy;
    }
    return e;
}

static inline void
keep_current(Solver *S, const double *angle)
{
    size_t N = (size_t)S->n * sizeof(double);
    memcpy(S->keep_a, angle, N);
    memcpy(S->keep_rc, S->rc, N);
    memcpy(S->keep_rs, S->rs, N);
}

static inline void
restore_kept(Solver *S, double *angle)
{
    size_t N = (size_t)S->n * sizeof(double);
    memcpy(angle, S->keep_a, N);
    memcpy(S->rc, S->keep_rc, N);
    memcpy(S->rs, S->keep_rs, N);
}

/* ---------------------------------------------------------------- ccd_sweep.c */

/* The joints a solve may turn and the effectors below each; returns the active effectors. */
int ccd_plan(Solver *S, const int *eff, const unsigned char *moved, int m, int *n_adj,
             int *n_seg);
/* CCD from the current rotations; returns the summed squared error, positions current. */
double ccd_iterate(Solver *S, const Goal *G, int max_iter, int *iters);

/* ---------------------------------------------------------------- ccd_lsq.c */

/* One damped least-squares step on every adjustable joint at once; returns the new error. */
double ccd_least_squares_step(Solver *S, double *angle, int na, int n_adj, const int *eff,
                              double rx, double ry, double e, double *mu, int active_set);
/* Projected least squares from where CCD stopped; returns the new error, positions current. */
double ccd_polish(Solver *S, const Goal *G, double e);
/* Each adjustable joint's offset from the start pose into out; returns their sum of squares. */
double ccd_offsets(Solver *S, const Goal *G, double *out);
/* Toward the start pose in the goals' null space; returns the error, positions current. */
double ccd_relax(Solver *S, const Goal *G, double e);

#endif
