/*
 * Forward kinematics and the paper's multi-constraint CCD inverse kinematics
 * (Yu & Wang 2010, section 1.2) for a 2D joint tree, in plain C: no Python, no
 * globals, every buffer the caller's or the solver's own. The CPython binding
 * (_ccd.c), the C tests and the fuzz target (tests/ccd/) all use this interface.
 *
 * The Python side (ik.py) owns the rig, the names and the validation; the solver
 * only does the arithmetic, on flat arrays indexed by joint:
 *   parent[j]  parent joint of j, -1 for the root
 *   order[]    topological order, order[0] is the root
 *   length[j]  length of the link parent[j] -> j
 *   angle[j]   rotation of that link relative to its parent link (the root's
 *              entry is the character's world orientation)
 */
#ifndef PENPUPPET_CCD_H
#define PENPUPPET_CCD_H

/* A joint tree; ccd_new copies it. */
typedef struct {
    int n;                        /* joints */
    const int *parent;            /* n entries */
    const int *order;             /* n entries */
    const double *length;         /* n entries */
    const double *lo, *hi;        /* n entries: a limited joint's range, radians */
    const unsigned char *limited; /* n entries: 1 where the joint has limits */
} ccd_tree;

/* What one solve should reach. */
typedef struct {
    int count;                  /* m effectors, at most the tree's joints */
    const int *effector;        /* m joint indices (not the root) */
    const double *point;        /* 2m: the goal points as x0, y0, x1, y1, ... */
    const unsigned char *moved; /* m: 1 for a dragged effector, 0 for a pinned one */
    double tolerance;           /* stop when the summed squared distance is below its square */
    int max_iterations;         /* CCD iterations, at most; 0 asks for the start pose back */
} ccd_goals;

/* What a solve reached. */
typedef struct {
    int iterations;
    double error; /* the summed squared distance of the effectors to their goals */
} ccd_result;

typedef enum {
    CCD_OK = 0,
    CCD_NOT_A_TREE,         /* parent/order do not describe a tree */
    CCD_NO_MEMORY,
    CCD_TOO_MANY_EFFECTORS, /* more effectors than joints */
    CCD_BAD_EFFECTOR,       /* an effector index out of range or the root */
} ccd_status;

typedef struct ccd_solver ccd_solver;

/* A solver for one tree, or NULL with *status saying why. */
ccd_solver *ccd_new(const ccd_tree *tree, ccd_status *status);
void ccd_free(ccd_solver *S);
int ccd_joints(const ccd_solver *S);
/* One line of English for a status, as the binding reports it. */
const char *ccd_status_text(ccd_status status);

/* World positions of every joint: out[2j], out[2j+1] for joint j (2n entries). */
void ccd_forward(ccd_solver *S, const double *angle, double root_x, double root_y,
                 double *out);

/* Multi-constraint CCD. angle (n entries) is the warm start and receives the result;
 * limited joints never leave their limits. Leaves angle untouched unless it returns CCD_OK. */
ccd_status ccd_solve(ccd_solver *S, double *angle, double root_x, double root_y,
                     const ccd_goals *goals, ccd_result *result);

#endif
