// The pure CCD solver (host/penpuppet/rig/ccd.h) on its own, without Python: forward
// kinematics against hand-worked positions, bad trees and requests refused untouched, and over
// seeded random trees: reachable goals reached, limits never left, outputs finite, the error it
// reports true, never worse than the start, pins that share no link with a move left bit for
// bit, and the same answer every time. Built and run by tests/rig/test_ccd_c.py; prints a line per
// check group and exits 1 on any failure.
#include <math.h>   // cos, sin, sqrt, isfinite, fabs
#include <stdio.h>  // printf
#include <stdlib.h> // malloc, free
#include <string.h> // memcmp, memcpy

#include "ccd.h" // ccd_new, ccd_forward, ccd_solve

#define MAX_J 16
#define QUARTER 1.57079632679489661923 // a quarter turn (M_PI_2 is not C11)

static int failures;

#define CHECK(cond, ...)                                                                      \
    do {                                                                                      \
        if (!(cond)) {                                                                        \
            failures++;                                                                       \
            printf("FAIL %s:%d: ", __FILE__, __LINE__);                                       \
            printf(__VA_ARGS__);                                                              \
            printf("\n");                                                                     \
        }                                                                                     \
    } while (0)

/* ---------------------------------------------------------------- random trees */

static unsigned long long rng_state;

static double
uniform(void) // splitmix64, to [0, 1)
{
    unsigned long long z = (rng_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

static double
between(double lo, double hi)
{
    return lo + (hi - lo) * uniform();
}

static int
below(int n)
{
    return (int)(uniform() * n);
}

typedef struct {
    int n;
    int parent[MAX_J], order[MAX_J];
    double length[MAX_J], lo[MAX_J], hi[MAX_J];
    unsigned char limited[MAX_J];
    int leaf[MAX_J], leaves; // the effectors
} tree_t;

static ccd_tree
view(const tree_t *t)
{
    ccd_tree v = {t->n, t->parent, t->order, t->length, t->lo, t->hi, t->limited};
    return v;
}

// A random tree of n joints under random indices (so order is not 0..n-1); a chain when
// chain is set. Limits (when asked) on about half the joints, around 0.
static void
random_tree(tree_t *t, int n, int chain, int limits)
{
    int perm[MAX_J];
    for (int i = 0; i < n; i++) perm[i] = i;
    for (int i = n - 1; i > 0; i--) {
        int k = below(i + 1), x = perm[i];
        perm[i] = perm[k];
        perm[k] = x;
    }
    t->n = n;
    int children[MAX_J] = {0};
    for (int i = 0; i < n; i++) {
        int j = perm[i];
        t->order[i] = j;
        t->parent[j] = i == 0 ? -1 : perm[chain ? i - 1 : below(i)];
        if (i > 0) children[t->parent[j]]++;
        t->length[j] = i == 0 ? 0.0 : between(0.5, 3.0);
        t->limited[j] = limits && i > 0 && uniform() < 0.5;
        t->lo[j] = t->limited[j] ? between(-2.0, -0.1) : 0.0;
        t->hi[j] = t->limited[j] ? between(0.1, 2.0) : 0.0;
    }
    t->leaves = 0;
    for (int i = 1; i < n; i++)
        if (!children[t->order[i]]) t->leaf[t->leaves++] = t->order[i];
}

static void
random_angles(const tree_t *t, double *angle)
{
    for (int j = 0; j < t->n; j++)
        angle[j] = t->limited[j] ? between(t->lo[j], t->hi[j]) : between(-3.1, 3.1);
}

static double
error_of(ccd_solver *S, const double *angle, const ccd_goals *g)
{
    double xy[2 * MAX_J], e = 0.0;
    ccd_forward(S, angle, 0.0, 0.0, xy);
    for (int k = 0; k < g->count; k++) {
        double dx = xy[2 * g->effector[k]] - g->point[2 * k];
        double dy = xy[2 * g->effector[k] + 1] - g->point[2 * k + 1];
        e += dx * dx + dy * dy;
    }
    return e;
}

/* ---------------------------------------------------------------- checks */

static void
test_forward(void)
{
    // root at (1, 2) facing +y; then a link of 2 straight on, then 3 turned right a quarter
    int parent[] = {-1, 0, 1}, order[] = {0, 1, 2};
    double length[] = {0.0, 2.0, 3.0}, zero[3] = {0};
    unsigned char limited[3] = {0};
    ccd_tree t = {3, parent, order, length, zero, zero, limited};
    ccd_status st;
    ccd_solver *S = ccd_new(&t, &st);
    CHECK(S && st == CCD_OK, "a chain of three is a tree");
    double angle[] = {QUARTER, 0.0, -QUARTER}, xy[6];
    ccd_forward(S, angle, 1.0, 2.0, xy);
    double want[] = {1.0, 2.0, 1.0, 4.0, 4.0, 4.0};
    for (int i = 0; i < 6; i++)
        CHECK(fabs(xy[i] - want[i]) < 1e-12, "fk[%d] %g, not %g", i, xy[i], want[i]);
    CHECK(ccd_joints(S) == 3, "three joints");
    ccd_free(S);
    printf("forward kinematics: checked\n");
}

static void
test_bad_trees_are_refused(void)
{
    struct {
        int n, parent[3], order[3];
    } bad[] = {
        {0, {0}, {0}},                  // no joint
        {2, {-1, 0}, {1, 0}},           // the first in order has a parent
        {3, {-1, 2, 1}, {0, 1, 2}},     // a cycle: 1 before its parent 2
        {3, {-1, 0, 0}, {0, 1, 1}},     // a joint twice
        {3, {-1, 0, 7}, {0, 1, 2}},     // a parent out of range
        {2, {-1, 0}, {0, 5}},           // an index out of range
        {2, {-1, -1}, {0, 1}},          // two roots
    };
    double length[3] = {1, 1, 1}, zero[3] = {0};
    unsigned char limited[3] = {0};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        ccd_tree t = {bad[i].n, bad[i].parent, bad[i].order, length, zero, zero, limited};
        ccd_status st = CCD_OK;
        ccd_solver *S = ccd_new(&t, &st);
        CHECK(!S && st == CCD_NOT_A_TREE, "bad tree %zu refused (%s)", i, ccd_status_text(st));
        ccd_free(S);
    }
    printf("bad trees: %zu refused\n", sizeof bad / sizeof bad[0]);
}

static void
test_bad_requests_are_refused_untouched(void)
{
    tree_t t;
    random_tree(&t, 5, 1, 1);
    ccd_tree v = view(&t);
    ccd_status st;
    ccd_solver *S = ccd_new(&v, &st);
    double angle[MAX_J], before[MAX_J], goal[2 * (MAX_J + 1)] = {0};
    unsigned char moved[MAX_J + 1] = {1};
    for (int j = 0; j < t.n; j++) angle[j] = before[j] = 100.0; // far outside every limit
    int root[] = {t.order[0]}, outside[] = {t.n}, negative[] = {-1}, many[MAX_J + 1] = {0};
    for (int k = 0; k <= t.n; k++) many[k] = t.leaf[0];
    struct {
        int count;
        const int *eff;
        ccd_status want;
    } cases[] = {
        {1, root, CCD_BAD_EFFECTOR},
        {1, outside, CCD_BAD_EFFECTOR},
        {1, negative, CCD_BAD_EFFECTOR},
        {t.n + 1, many, CCD_TOO_MANY_EFFECTORS},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        ccd_goals g = {cases[i].count, cases[i].eff, goal, moved, 1e-3, 100};
        ccd_result r = {-1, -1.0};
        st = ccd_solve(S, angle, 0.0, 0.0, &g, &r);
        CHECK(st == cases[i].want, "request %zu: %s", i, ccd_status_text(st));
        CHECK(!memcmp(angle, before, sizeof(double) * (size_t)t.n), "request %zu: angles kept", i);
        CHECK(r.iterations == -1, "request %zu: no result", i);
    }
    ccd_free(S);
    printf("bad requests: %zu refused\n", sizeof cases / sizeof cases[0]);
}

// A goal the chain's tip reaches in some pose within the limits, kept off the rim of its
// reach (where CCD crawls): always reached, to the tolerance, within the limits.
static void
test_reachable_goals_are_reached(int limits, int count)
{
    int reached = 0, tried = 0;
    while (tried < count) {
        tree_t t;
        random_tree(&t, 2 + below(9), 1, limits);
        int tip = t.order[t.n - 1];
        double start[MAX_J], target[MAX_J], xy[2 * MAX_J];
        random_angles(&t, start);
        random_angles(&t, target);
        target[t.order[0]] = start[t.order[0]]; // the root's orientation is not the solver's
        ccd_tree v = view(&t);
        ccd_status st;
        ccd_solver *S = ccd_new(&v, &st);
        ccd_forward(S, target, 0.0, 0.0, xy);
        double far = 0.0, longest = 0.0;
        for (int i = 1; i < t.n; i++) {
            far += t.length[t.order[i]];
            if (t.length[t.order[i]] > longest) longest = t.length[t.order[i]];
        }
        double near = 2 * longest - far > 0 ? 2 * longest - far : 0.0;
        double d = hypot(xy[2 * tip], xy[2 * tip + 1]);
        if (t.n > 2 && !(near + 0.02 * far < d && d < 0.98 * far)) {
            ccd_free(S);
            continue;
        }
        tried++;
        double goal[2] = {xy[2 * tip], xy[2 * tip + 1]}, tol = 1e-3;
        unsigned char moved[1] = {1};
        ccd_goals g = {1, &tip, goal, moved, tol, 2000};
        ccd_result r;
        st = ccd_solve(S, start, 0.0, 0.0, &g, &r);
        CHECK(st == CCD_OK, "solve: %s", ccd_status_text(st));
        if (r.error < tol * tol && error_of(S, start, &g) < tol * tol) reached++;
        for (int j = 0; j < t.n; j++)
            if (t.limited[j])
                CHECK(t.lo[j] <= start[j] && start[j] <= t.hi[j], "limit of %d left: %.17g", j,
                      start[j]);
        ccd_free(S);
    }
    // unlimited chains: every one; limited ones: the bench's target, 995 in 1000
    int need = limits ? count - count / 200 : count;
    CHECK(reached >= need, "%s chains: %d of %d reached", limits ? "limited" : "free", reached,
          count);
    printf("reachable goals on %s chains: %d of %d reached\n", limits ? "limited" : "free",
           reached, count);
}

// Any goals, any pins, any cap: the answer is finite, inside the limits, no worse than the
// start, its error is the one its pose has, and the same again from a second solver.
static void
test_any_goals_keep_limits_and_finite(int count)
{
    int converged = 0;
    for (int c = 0; c < count; c++) {
        tree_t t;
        random_tree(&t, 2 + below(MAX_J - 1), uniform() < 0.3, 1);
        ccd_tree v = view(&t);
        ccd_status st;
        ccd_solver *S = ccd_new(&v, &st), *again = ccd_new(&v, &st);
        double angle[MAX_J], start[MAX_J], second[MAX_J], xy[2 * MAX_J], goal[2 * MAX_J];
        random_angles(&t, angle);
        for (int j = 0; j < t.n; j++) // now and then a start outside the limits: clamped
            if (t.limited[j] && uniform() < 0.1) angle[j] += between(-3.0, 3.0);
        for (int j = 0; j < t.n; j++) { // the start the solver takes: limited joints clamped
            start[j] = t.limited[j] && angle[j] < t.lo[j]   ? t.lo[j]
                       : t.limited[j] && angle[j] > t.hi[j] ? t.hi[j]
                                                             : angle[j];
            second[j] = angle[j];
        }
        int eff[MAX_J], m = 0;
        unsigned char moved[MAX_J];
        ccd_forward(S, start, 0.0, 0.0, xy); // pins hold their effectors where they start
        for (int k = 0; k < t.leaves; k++) {
            if (k > 0 && uniform() < 0.3) continue; // released
            eff[m] = t.leaf[k];
            moved[m] = k == 0 || uniform() < 0.3;
            goal[2 * m] = moved[m] ? between(-30.0, 30.0) : xy[2 * eff[m]];
            goal[2 * m + 1] = moved[m] ? between(-30.0, 30.0) : xy[2 * eff[m] + 1];
            m++;
        }
        ccd_goals g = {m, eff, goal, moved, between(1e-4, 0.1), below(4) ? below(300) : 0};
        double start_error = error_of(S, start, &g);
        ccd_result r, r2;
        st = ccd_solve(S, angle, 0.0, 0.0, &g, &r);
        CHECK(st == CCD_OK, "case %d: %s", c, ccd_status_text(st));
        for (int j = 0; j < t.n; j++) {
            CHECK(isfinite(angle[j]), "case %d: angle %d is %g", c, j, angle[j]);
            if (t.limited[j])
                CHECK(t.lo[j] <= angle[j] && angle[j] <= t.hi[j],
                      "case %d: joint %d at %.17g outside [%.17g, %.17g]", c, j, angle[j], t.lo[j],
                      t.hi[j]);
        }
        CHECK(isfinite(r.error) && r.error >= 0.0, "case %d: error %g", c, r.error);
        CHECK(r.iterations >= 0, "case %d: %d iterations", c, r.iterations);
        CHECK(r.error <= start_error + 1e-9, "case %d: worse, %g after %g", c, r.error,
              start_error);
        double true_error = error_of(S, angle, &g);
        CHECK(fabs(true_error - r.error) <= 1e-9 * (1.0 + r.error), "case %d: said %.17g, is %.17g",
              c, r.error, true_error);
        if (g.max_iterations == 0)
            CHECK(!memcmp(angle, start, sizeof(double) * (size_t)t.n),
                  "case %d: a cap of 0 gives the start back", c);
        // pins sharing no link with a moved effector: not a bit moved
        double after[2 * MAX_J];
        ccd_forward(S, angle, 0.0, 0.0, after);
        for (int k = 0; k < m; k++) {
            if (moved[k]) continue;
            int coupled = 0;
            for (int q = 0; q < m && !coupled; q++) {
                if (!moved[q]) continue;
                for (int a = eff[k]; a != t.order[0] && !coupled; a = t.parent[a])
                    for (int b = eff[q]; b != t.order[0] && !coupled; b = t.parent[b])
                        coupled = a == b;
            }
            if (!coupled) {
                double before[2 * MAX_J];
                ccd_forward(S, start, 0.0, 0.0, before);
                CHECK(after[2 * eff[k]] == before[2 * eff[k]]
                          && after[2 * eff[k] + 1] == before[2 * eff[k] + 1],
                      "case %d: uncoupled pin %d moved", c, eff[k]);
            }
        }
        // the same answer from another solver, and from this one again
        st = ccd_solve(again, second, 0.0, 0.0, &g, &r2);
        CHECK(st == CCD_OK && !memcmp(angle, second, sizeof(double) * (size_t)t.n)
                  && r.error == r2.error && r.iterations == r2.iterations,
              "case %d: a second solver gives another answer", c);
        for (int j = 0; j < t.n; j++) second[j] = start[j];
        ccd_solve(S, second, 0.0, 0.0, &g, &r2);
        CHECK(!memcmp(angle, second, sizeof(double) * (size_t)t.n) && r.error == r2.error,
              "case %d: solving again gives another answer", c);
        converged += r.error < g.tolerance * g.tolerance;
        ccd_free(S);
        ccd_free(again);
    }
    printf("any goals: %d cases finite, inside the limits, no worse, repeatable (%d converged)\n",
           count, converged);
}

int
main(void)
{
    rng_state = 14;
    test_forward();
    test_bad_trees_are_refused();
    test_bad_requests_are_refused_untouched();
    test_reachable_goals_are_reached(0, 300);
    test_reachable_goals_are_reached(1, 300);
    test_any_goals_keep_limits_and_finite(600);
    if (failures) {
        printf("%d checks failed\n", failures);
        return 1;
    }
    printf("ok\n");
    return 0;
}
