// libFuzzer target for the pure CCD solver (host/penpuppet/rig/ccd.h), with AddressSanitizer
// and UBSan watching for anything out of bounds or undefined. The first byte picks the mode:
// - raw (odd): parent, order and every number straight from the bytes (any tree, cycles and
//   indices out of range, NaN, infinities): a refusal or an answer, never a crash;
// - shaped (even): a tree, numbers in the ranges a rig has, any effectors and pins: the answer
//   must be finite, inside every limit and no worse than the start, or a bad effector refused
//   with the angles untouched.
// Built and run for a fixed number of runs by tests/rig/test_ccd_c.py.
#include <math.h>   // isfinite
#include <stddef.h> // size_t
#include <stdint.h> // uint8_t
#include <stdlib.h> // abort
#include <string.h> // memcpy, memcmp

#include "ccd.h" // ccd_new, ccd_forward, ccd_solve

#define MAX_J 12
#define MAX_EFF 4
#define MAX_ITER 40

typedef struct {
    const uint8_t *data;
    size_t size;
} bytes_t;

static uint8_t
take(bytes_t *b)
{
    if (!b->size) return 0;
    b->size--;
    return *b->data++;
}

static double
unit(bytes_t *b) // [0, 1]
{
    uint16_t v = (uint16_t)(take(b) | take(b) << 8);
    return v / 65535.0;
}

static double
number(bytes_t *b, int raw, double lo, double hi)
{
    if (!raw) return lo + (hi - lo) * unit(b);
    uint8_t v[8];
    for (int i = 0; i < 8; i++) v[i] = take(b);
    double d;
    memcpy(&d, v, sizeof d);
    return d;
}

static double
clamped(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

static double
error_of(ccd_solver *S, const double *angle, int m, const int *eff, const double *goal)
{
    double xy[2 * MAX_J], e = 0.0;
    ccd_forward(S, angle, 0.0, 0.0, xy);
    for (int k = 0; k < m; k++) {
        double dx = xy[2 * eff[k]] - goal[2 * k], dy = xy[2 * eff[k] + 1] - goal[2 * k + 1];
        e += dx * dx + dy * dy;
    }
    return e;
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    bytes_t b = {data, size};
    int raw = take(&b) & 1;
    int n = 1 + take(&b) % MAX_J;
    int parent[MAX_J], order[MAX_J], perm[MAX_J];
    double length[MAX_J], lo[MAX_J], hi[MAX_J];
    unsigned char limited[MAX_J];
    for (int i = 0; i < n; i++) perm[i] = i;
    for (int i = n - 1; i > 0; i--) { // the joints under shuffled indices
        int k = take(&b) % (i + 1), x = perm[i];
        perm[i] = perm[k];
        perm[k] = x;
    }
    for (int i = 0; i < n; i++) {
        if (raw) {
            parent[i] = (int8_t)take(&b) % (n + 2);
            order[i] = (int8_t)take(&b) % (n + 2);
        } else {
            order[i] = perm[i];
            parent[perm[i]] = i == 0 ? -1 : perm[take(&b) % i];
        }
    }
    for (int j = 0; j < n; j++) {
        length[j] = take(&b) % 8 ? number(&b, raw, 0.0, 10.0) : 0.0;
        limited[j] = take(&b) & 1;
        lo[j] = number(&b, raw, -6.3, 0.0);
        hi[j] = raw ? number(&b, raw, 0.0, 0.0) : lo[j] + number(&b, raw, 0.0, 12.6);
    }
    ccd_tree tree = {n, parent, order, length, lo, hi, limited};
    ccd_status status;
    ccd_solver *S = ccd_new(&tree, &status);
    if (!S) {
        if (status != CCD_NOT_A_TREE && status != CCD_NO_MEMORY) abort();
        if (!raw) abort(); // a shaped tree is always a tree
        return 0;
    }
    if (ccd_joints(S) != n) abort();

    double angle[MAX_J], start[MAX_J], goal[2 * MAX_EFF];
    int eff[MAX_EFF], has_root = 0, out_of_range = 0;
    unsigned char moved[MAX_EFF];
    for (int j = 0; j < n; j++) {
        angle[j] = number(&b, raw, -8.0, 8.0);
        start[j] = limited[j] ? clamped(angle[j], lo[j], hi[j]) : angle[j];
    }
    int m = take(&b) % (MAX_EFF + 1);
    if (m > n) m = n;
    for (int k = 0; k < m; k++) {
        eff[k] = raw ? (int8_t)take(&b) % (n + 1) : take(&b) % n;
        has_root |= eff[k] == order[0];
        out_of_range |= eff[k] < 0 || eff[k] >= n;
        moved[k] = take(&b) & 1;
        goal[2 * k] = number(&b, raw, -100.0, 100.0);
        goal[2 * k + 1] = number(&b, raw, -100.0, 100.0);
    }
    ccd_goals goals = {m, eff, goal, moved, number(&b, raw, 1e-6, 1.0), take(&b) % (MAX_ITER + 1)};
    double before[MAX_J];
    memcpy(before, angle, sizeof angle);
    ccd_result r = {-1, -1.0};
    status = ccd_solve(S, angle, 0.0, 0.0, &goals, &r);
    if (has_root || out_of_range) {
        if (status != CCD_BAD_EFFECTOR) abort();
        if (memcmp(before, angle, sizeof(double) * (size_t)n)) abort(); // untouched
    } else if (status != CCD_OK) {
        abort();
    } else if (!raw) {
        for (int j = 0; j < n; j++) {
            if (!isfinite(angle[j])) abort();
            if (limited[j] && (angle[j] < lo[j] || angle[j] > hi[j])) abort();
        }
        if (!isfinite(r.error) || r.error < 0.0 || r.iterations < 0) abort();
        double start_error = error_of(S, start, m, eff, goal);
        if (r.error > start_error + 1e-9 * (1.0 + start_error)) abort(); // never worse
    }
    ccd_free(S);
    return 0;
}
