/* The CPython binding of rbf.c: buffers in, buffers out; the numbers are rbf.c's. */
#define PY_SSIZE_T_CLEAN
#include <Python.h> // the CPython API
#include <structmember.h> // PyMemberDef, T_INT, T_PYSSIZET

#include <limits.h> // INT_MAX
#include <stdlib.h> // qsort

#include <math.h>   // atan2, floor
#include <string.h> // memcpy, memcmp, memset

#include "rbf.h" // rbf_fit, rbf_factor, rbf_solve, rbf_features, rbf_hull, rbf_eval, rbf_model

/* ---- buffers ------------------------------------------------------------------------------- */

static int
get_doubles(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t count, const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->itemsize != sizeof(double) || view->format == NULL || strcmp(view->format, "d") != 0
        || view->len != count * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd float64 values", what, count);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static void
release(Py_buffer *views, int count)
{
    for (int i = 0; i < count; i++) PyBuffer_Release(&views[i]);
}

static int
check_shape(int n, int d, int r, int k)
{
    if (n < 1 || (d != 2 && d != 3) || r < 0 || r > d || k < 1) {
        PyErr_SetString(PyExc_ValueError, "rbf: bad sizes");
        return -1;
    }
    return 0;
}

/* ---- fit(n, d, r, k, points, origin, basis, features, w, c) -> bool ------------------------ */

static PyObject *
rbf_fit_py(PyObject *self, PyObject *args)
{
    (void)self;
    int n, d, r, k;
    PyObject *o[6];
    if (!PyArg_ParseTuple(args, "iiiiOOOOOO", &n, &d, &r, &k, &o[0], &o[1], &o[2], &o[3], &o[4],
                          &o[5]))
        return NULL;
    if (check_shape(n, d, r, k) < 0) return NULL;
    const int m = 1 + r;
    const Py_ssize_t counts[6] = {(Py_ssize_t)n * d, d, (Py_ssize_t)d * r, (Py_ssize_t)n * k,
                                  (Py_ssize_t)n * k, (Py_ssize_t)m * k};
    const char *what[6] = {"points", "origin", "basis", "features", "w", "c"};
    Py_buffer v[6];
    for (int i = 0; i < 6; i++)
        if (get_doubles(o[i], &v[i], i >= 4, counts[i], what[i]) < 0) {
            release(v, i);
            return NULL;
        }
    double *work = PyMem_Malloc(sizeof(double) * rbf_fit_work(n, m, k));
    if (work == NULL) {
        release(v, 6);
        return PyErr_NoMemory();
    }
    int status;
    Py_BEGIN_ALLOW_THREADS
    status = rbf_fit(n, d, v[0].buf, r, v[1].buf, v[2].buf, k, v[3].buf, work, v[4].buf,
                     v[5].buf);
    Py_END_ALLOW_THREADS
    PyMem_Free(work);
    release(v, 6);
    return PyBool_FromLong(status == 0);
}

/* ---- hull(n, points, out) -> corners ------------------------------------------------------- */

static PyObject *
rbf_hull_py(PyObject *self, PyObject *args)
{
    (void)self;
    int n;
    PyObject *o_points, *o_out;
    if (!PyArg_ParseTuple(args, "iOO", &n, &o_points, &o_out)) return NULL;
    if (n < 1) {
        PyErr_SetString(PyExc_ValueError, "hull: no points");
        return NULL;
    }
    Py_buffer v[2];
    if (get_doubles(o_points, &v[0], 0, 2 * (Py_ssize_t)n, "points") < 0) return NULL;
    if (get_doubles(o_out, &v[1], 1, 4 * (Py_ssize_t)n, "out") < 0) {
        release(v, 1);
        return NULL;
    }
    int *order = PyMem_Malloc(sizeof(int) * n);
    if (order == NULL) {
        release(v, 2);
        return PyErr_NoMemory();
    }
    int corners = rbf_hull(n, v[0].buf, order, v[1].buf);
    PyMem_Free(order);
    release(v, 2);
    return PyLong_FromLong(corners);
}

/* ---- Factor: the part of a fit that depends on the points only ------------------------------ */

typedef struct {
    PyObject_HEAD
    int n, d, r;
    Py_ssize_t size; /* doubles held */
    double *points;  /* n x d, then origin (d), basis (d x r), the factor */
    double *origin, *basis, *data;
} Factor;

static void
Factor_dealloc(Factor *self)
{
    PyMem_Free(self->points);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyMemberDef Factor_members[] = {
    {"n", T_INT, offsetof(Factor, n), READONLY, "keys"},
    {"size", T_PYSSIZET, offsetof(Factor, size), READONLY, "doubles held"},
    {NULL, 0, 0, 0, NULL},
};

static PyTypeObject FactorType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "penpuppet.perform._rbf.Factor",
    .tp_doc = "The factorised system of a set of key points, shared by the fits on those points.",
    .tp_basicsize = sizeof(Factor),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_dealloc = (destructor)Factor_dealloc,
    .tp_members = Factor_members,
};

/* ---- Model: a fitted interpolant ----------------------------------------------------------- */

enum { POINTS, W, C, ORIGIN, BASIS, LO, HI, HULL, REF, RAW_POINTS, RAW_VALUES, HELD };

typedef struct {
    PyObject_HEAD
    rbf_model model;
    int ready;
    int roots;   /* channels taken as they are (root translation); the rest are angles */
    int angles;  /* angle channels, fitted as cos then sin */
    int raw_n;   /* the keys as given (before coincident ones merge), for angles with no direction */
    const double *raw_points, *raw_values, *ref;
    Py_buffer held[HELD]; /* Model(...): the caller's arrays */
    int holding;          /* buffers taken so far */
    double *owned;        /* fit_keys: one block for every array */
    PyObject *factor;     /* fit_keys: the Factor the fit used */
    double at[3];
    double *features;
} Model;

static void
Model_dealloc(Model *self)
{
    release(self->held, self->holding);
    if (self->owned == NULL) PyMem_Free(self->features); /* in the owned block otherwise */
    PyMem_Free(self->owned);
    Py_XDECREF(self->factor);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int
Model_init(Model *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"n",     "d",  "r",  "roots", "angles", "points", "w",
                             "c",     "origin", "basis", "lo", "hi", "hull", "ref",
                             "raw_points", "raw_values", NULL};
    int n, d, r, roots, angles;
    PyObject *o[HELD];
    if (self->ready || self->holding) {
        PyErr_SetString(PyExc_TypeError, "Model is initialised once");
        return -1;
    }
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "iiiiiOOOOOOOOOOO", kwlist, &n, &d, &r, &roots,
                                     &angles, &o[POINTS], &o[W], &o[C], &o[ORIGIN], &o[BASIS],
                                     &o[LO], &o[HI], &o[HULL], &o[REF], &o[RAW_POINTS],
                                     &o[RAW_VALUES]))
        return -1;
    const int k = roots + 2 * angles;
    if (check_shape(n, d, r, k) < 0 || roots < 0 || angles < 0) return -1;
    Py_ssize_t hull_len = PyObject_Length(o[HULL]);
    Py_ssize_t raw_len = PyObject_Length(o[RAW_POINTS]);
    if (hull_len < 0 || hull_len % 2 || raw_len < 0) {
        PyErr_SetString(PyExc_ValueError, "hull: expected pairs of float64 values");
        return -1;
    }
    /* raw_points is (raw_n, d) or flat */
    Py_buffer probe;
    if (PyObject_GetBuffer(o[RAW_POINTS], &probe, PyBUF_C_CONTIGUOUS) < 0) return -1;
    const Py_ssize_t raw_n = probe.len / (Py_ssize_t)sizeof(double) / d;
    PyBuffer_Release(&probe);
    if (raw_n < 1) {
        PyErr_SetString(PyExc_ValueError, "raw_points: no keys");
        return -1;
    }
    const Py_ssize_t counts[HELD] = {(Py_ssize_t)n * d, (Py_ssize_t)n * k,
                                     (Py_ssize_t)(1 + r) * k, d, (Py_ssize_t)d * r, d, d,
                                     hull_len, angles, raw_n * d, raw_n * (roots + angles)};
    const char *what[HELD] = {"points", "w", "c", "origin", "basis", "lo", "hi", "hull", "ref",
                              "raw_points", "raw_values"};
    for (int i = 0; i < HELD; i++) {
        if (get_doubles(o[i], &self->held[i], 0, counts[i], what[i]) < 0) return -1;
        self->holding = i + 1;
    }
    self->features = PyMem_Malloc(sizeof(double) * k);
    if (self->features == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    self->roots = roots;
    self->angles = angles;
    self->raw_n = (int)raw_n;
    self->raw_points = self->held[RAW_POINTS].buf;
    self->raw_values = self->held[RAW_VALUES].buf;
    self->ref = self->held[REF].buf;
    self->model = (rbf_model){
        .n = n,
        .d = d,
        .r = r,
        .k = k,
        .points = self->held[POINTS].buf,
        .w = self->held[W].buf,
        .c = self->held[C].buf,
        .origin = self->held[ORIGIN].buf,
        .basis = self->held[BASIS].buf,
        .lo = self->held[LO].buf,
        .hi = self->held[HI].buf,
        .hull_n = (int)(hull_len / 2),
        .hull = self->held[HULL].buf,
    };
    self->ready = 1;
    return 0;
}

/* pose(x, y, pressure, out) -> weak: root values, then each angle as atan2 of its fitted sine
 * and cosine, within half a turn of ref. An angle whose cosine and sine both vanish (keys
 * pulling opposite ways: no direction) is the nearest key's, and counted. */
static PyObject *
Model_pose(Model *self, PyObject *args)
{
    double p[3];
    PyObject *o_out;
    Py_buffer out;
    if (!self->ready) {
        PyErr_SetString(PyExc_TypeError, "Model is not initialised");
        return NULL;
    }
    const int roots = self->roots, na = self->angles, d = self->model.d;
    if (!PyArg_ParseTuple(args, "dddO", &p[0], &p[1], &p[2], &o_out)) return NULL;
    if (get_doubles(o_out, &out, 1, roots + na, "out") < 0) return NULL;
    rbf_eval(&self->model, p, self->at, self->features);
    double *o = out.buf;
    const double *f = self->features, *ref = self->ref;
    for (int i = 0; i < roots; i++) o[i] = f[i];
    long weak = 0;
    int nearest = -1;
    for (int i = 0; i < na; i++) {
        const double c = f[roots + i], s = f[roots + na + i];
        if (c * c + s * s < 1e-12) {
            if (nearest < 0) { /* the key nearest to the point used, the first of equals */
                double best = INFINITY;
                for (int j = 0; j < self->raw_n; j++) {
                    const double *q = self->raw_points + (size_t)j * d;
                    double dist = 0.0;
                    for (int a = 0; a < d; a++) dist += (q[a] - self->at[a]) * (q[a] - self->at[a]);
                    if (dist < best) best = dist, nearest = j;
                }
            }
            o[roots + i] = self->raw_values[(size_t)nearest * (roots + na) + roots + i];
            weak++;
            continue;
        }
        double turn = atan2(s, c) - ref[i] + M_PI;
        turn -= 2.0 * M_PI * floor(turn / (2.0 * M_PI));
        o[roots + i] = ref[i] + turn - M_PI;
    }
    PyBuffer_Release(&out);
    return PyLong_FromLong(weak);
}

static PyObject *
Model_get_factor(Model *self, void *closure)
{
    (void)closure;
    if (self->factor == NULL) Py_RETURN_NONE;
    Py_INCREF(self->factor);
    return self->factor;
}

static PyMethodDef Model_methods[] = {
    {"pose", (PyCFunction)Model_pose, METH_VARARGS,
     "pose($self, x, y, pressure, out, /)\n--\n\n"
     "The channels into out; returns how many angles had no direction."},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef Model_getset[] = {
    {"factor", (getter)Model_get_factor, NULL, "The Factor a fit_keys model was fitted on, or None.",
     NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "penpuppet.perform._rbf.Model",
    .tp_doc = "Model(n, d, r, roots, angles, points, w, c, origin, basis, lo, hi, hull, ref, "
              "raw_points, raw_values)\n"
              "--\n\n"
              "A fitted RBF interpolant over arrays it keeps.",
    .tp_basicsize = sizeof(Model),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Model_init,
    .tp_dealloc = (destructor)Model_dealloc,
    .tp_methods = Model_methods,
    .tp_getset = Model_getset,
};

/* ---- fit_keys(keys, cols, rows, d, roots, factors) -> Model | None -------------------------- */

/* The common fit in one call, from the Key objects themselves: keys at distinct blocks of the
 * panel, spread over it (a hull of three corners or more). The points are the blocks' centres,
 * the features each pose's root values then the cosines and sines of its angles, the polynomial
 * over the panel's own axes. A Factor in factors with the same points is used again. None for
 * anything else (the caller fits those its own way). */

static PyObject *s_block, *s_pose, *s_values;

static int
by_cell(const void *a, const void *b)
{
    const long long p = *(const long long *)a, q = *(const long long *)b;
    return (p > q) - (p < q);
}

/* order: the keys by column, then row, of their blocks (so their points by x, then y); 1 when
 * two keys share a block. cell[i] is key i's column * rows + row. */
static int
order_by_block(int n, const long long *cell, long long cells, int *order)
{
    if (cells <= 16 * (long long)n + 4096) { /* a panel of ordinary size: one bucket a block */
        int *bucket = PyMem_Malloc(sizeof(int) * (size_t)cells);
        if (bucket == NULL) {
            PyErr_NoMemory();
            return -1;
        }
        for (long long b = 0; b < cells; b++) bucket[b] = -1;
        int status = 0;
        for (int i = 0; i < n; i++) {
            if (bucket[cell[i]] >= 0) status = 1;
            bucket[cell[i]] = i;
        }
        int t = 0;
        for (long long b = 0; b < cells && status == 0; b++)
            if (bucket[b] >= 0) order[t++] = bucket[b];
        PyMem_Free(bucket);
        return status;
    }
    long long *packed = PyMem_Malloc(sizeof(long long) * (size_t)n);
    if (packed == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (int i = 0; i < n; i++) packed[i] = cell[i] * (1LL << 31) + i;
    qsort(packed, (size_t)n, sizeof(long long), by_cell);
    int status = 0;
    for (int t = 0; t < n; t++) {
        order[t] = (int)(packed[t] % (1LL << 31));
        if (t > 0 && packed[t] / (1LL << 31) == packed[t - 1] / (1LL << 31)) status = 1;
    }
    PyMem_Free(packed);
    return status;
}

/* points (n x 2), values (n x size) and blocks' cells from the keys, in their order; 1 when not
 * the common case (a block off the panel) */
static int
gather(PyObject *keys, int n, int cols, int rows, int size, double *points, double *values,
       long long *cell)
{
    int status = 0;
    for (int i = 0; i < n && status == 0; i++) {
        PyObject *key = PyTuple_GET_ITEM(keys, i);
        PyObject *block = PyObject_GetAttr(key, s_block);
        PyObject *pose = block ? PyObject_GetAttr(key, s_pose) : NULL;
        PyObject *vals = pose ? PyObject_GetAttr(pose, s_values) : NULL;
        if (vals == NULL) {
            status = -1;
        } else if (!PyTuple_Check(block) || PyTuple_GET_SIZE(block) != 2) {
            status = 1;
        } else {
            const long c = PyLong_AsLong(PyTuple_GET_ITEM(block, 0));
            const long r = PyLong_AsLong(PyTuple_GET_ITEM(block, 1));
            Py_buffer view;
            if (PyErr_Occurred()) {
                status = -1;
            } else if (c < 0 || c >= cols || r < 0 || r >= rows) {
                status = 1;
            } else if (get_doubles(vals, &view, 0, size, "a key's pose") < 0) {
                status = -1;
            } else {
                memcpy(values + (size_t)i * size, view.buf, sizeof(double) * size);
                PyBuffer_Release(&view);
                cell[i] = (long long)c * rows + r;
                points[2 * (size_t)i] = ((double)c + 0.5) / cols;
                points[2 * (size_t)i + 1] = ((double)r + 0.5) / rows;
            }
        }
        Py_XDECREF(vals);
        Py_XDECREF(pose);
        Py_XDECREF(block);
    }
    return status;
}

/* a Factor of these points for r polynomial terms past 1, from factors or new; NULL with no
 * error set when the system is not definite */
static Factor *
factor_for(PyObject *factors, int n, int d, int r, const double *points, const double *origin,
           const double *basis, double *scratch)
{
    const Py_ssize_t count = PyList_GET_SIZE(factors);
    for (Py_ssize_t i = 0; i < count; i++) {
        Factor *f = (Factor *)PyList_GET_ITEM(factors, i);
        if (Py_TYPE(f) == &FactorType && f->n == n && f->d == d && f->r == r
            && memcmp(f->points, points, sizeof(double) * n * d) == 0) {
            Py_INCREF(f);
            return f;
        }
    }
    const int m = 1 + r;
    const size_t size = (size_t)n * d + d + (size_t)d * r + rbf_factor_size(n, m);
    Factor *f = PyObject_New(Factor, &FactorType);
    if (f == NULL) return NULL;
    f->points = PyMem_Malloc(sizeof(double) * size);
    if (f->points == NULL) {
        f->points = NULL;
        Py_DECREF(f);
        PyErr_NoMemory();
        return NULL;
    }
    f->n = n, f->d = d, f->r = r, f->size = (Py_ssize_t)size;
    f->origin = f->points + (size_t)n * d;
    f->basis = f->origin + d;
    f->data = f->basis + (size_t)d * r;
    memcpy(f->points, points, sizeof(double) * n * d);
    memcpy(f->origin, origin, sizeof(double) * d);
    memcpy(f->basis, basis, sizeof(double) * d * r);
    int status;
    Py_BEGIN_ALLOW_THREADS
    status = rbf_factor(n, d, f->points, r, f->origin, f->basis, f->data, scratch);
    Py_END_ALLOW_THREADS
    if (status < 0) {
        Py_DECREF(f);
        return NULL;
    }
    return f;
}

static PyObject *
fit_keys_py(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *keys, *factors;
    int cols, rows, d, roots;
    if (!PyArg_ParseTuple(args, "O!iiiiO!", &PyTuple_Type, &keys, &cols, &rows, &d, &roots,
                          &PyList_Type, &factors))
        return NULL;
    const Py_ssize_t count = PyTuple_GET_SIZE(keys);
    if (d != 2 || count < 3 || count > INT_MAX / 4 || cols < 1 || rows < 1 || roots < 0)
        Py_RETURN_NONE;
    const int n = (int)count, r = 2, m = 1 + r;
    /* the channel count from the first key; every other key must match it */
    PyObject *pose = PyObject_GetAttr(PyTuple_GET_ITEM(keys, 0), s_pose);
    PyObject *vals = pose ? PyObject_GetAttr(pose, s_values) : NULL;
    Py_XDECREF(pose);
    if (vals == NULL) return NULL;
    const Py_ssize_t channels = PyObject_Length(vals);
    Py_DECREF(vals);
    if (channels < 0) return NULL;
    if (channels <= roots) Py_RETURN_NONE;
    const int size = (int)channels, angles = size - roots, k = roots + 2 * angles;

    /* the model's block: the keys' points and values (in their order, for the nearest key),
     * w, c, the hull, lo, hi, the features at a point; then scratch the fit needs only while it
     * runs: the points and values by block, the features, the fit's own, the cells and order */
    const size_t held = (size_t)n * d + (size_t)n * size + (size_t)n * k + (size_t)m * k
                        + 4 * (size_t)n + 2 * (size_t)d + k;
    const size_t fit_scratch_size = rbf_scratch_size(n, m, k);
    double *block = PyMem_Malloc(sizeof(double) * held);
    double *scratch = PyMem_Malloc(
        sizeof(double) * ((size_t)n * d + (size_t)n * size + (size_t)n * k + fit_scratch_size)
        + sizeof(long long) * (size_t)n + sizeof(int) * (size_t)n);
    if (block == NULL || scratch == NULL) {
        PyMem_Free(block);
        PyMem_Free(scratch);
        return PyErr_NoMemory();
    }
    double *points = block, *values = points + (size_t)n * d, *w = values + (size_t)n * size;
    double *c = w + (size_t)n * k, *hull = c + (size_t)m * k, *lo = hull + 4 * (size_t)n;
    double *hi = lo + d, *at_features = hi + d;
    double *sorted_points = scratch, *sorted_values = sorted_points + (size_t)n * d;
    double *features = sorted_values + (size_t)n * size;
    double *fit_scratch = features + (size_t)n * k;
    long long *cell = (long long *)(fit_scratch + fit_scratch_size);
    int *order = (int *)(cell + n);

    PyObject *result = NULL;
    Factor *factor = NULL;
    if (gather(keys, n, cols, rows, size, points, values, cell) != 0) goto done;
    if (order_by_block(n, cell, (long long)cols * rows, order) != 0) goto done; /* or shared */
    /* fitted by block, whatever order they were bound in: the same points, the same factor */
    for (int t = 0; t < n; t++) {
        memcpy(sorted_points + (size_t)t * d, points + (size_t)order[t] * d, sizeof(double) * d);
        memcpy(sorted_values + (size_t)t * size, values + (size_t)order[t] * size,
               sizeof(double) * size);
    }
    const int corners = rbf_hull_sorted(n, sorted_points, NULL, hull);
    if (corners < 3) goto done; /* on a line: the caller finds their span */
    double origin[2] = {0.0, 0.0};
    const double basis[4] = {1.0, 0.0, 0.0, 1.0};
    for (int a = 0; a < d; a++) lo[a] = hi[a] = sorted_points[a];
    for (int i = 0; i < n; i++)
        for (int a = 0; a < d; a++) {
            const double x = sorted_points[(size_t)i * d + a];
            origin[a] += x;
            if (x < lo[a]) lo[a] = x;
            if (x > hi[a]) hi[a] = x;
        }
    for (int a = 0; a < d; a++) origin[a] /= n;
    rbf_features(n, roots, angles, sorted_values, features);
    factor = factor_for(factors, n, d, r, sorted_points, origin, basis, fit_scratch);
    if (factor == NULL) goto done; /* an error, or not definite: the caller's dense solve */
    Py_BEGIN_ALLOW_THREADS
    rbf_solve(n, r, factor->data, k, features, fit_scratch, w, c);
    Py_END_ALLOW_THREADS
    Model *model = PyObject_New(Model, &ModelType);
    if (model == NULL) goto done;
    memset((char *)model + sizeof(PyObject), 0, sizeof(Model) - sizeof(PyObject));
    model->roots = roots;
    model->angles = angles;
    model->raw_n = n;
    model->raw_points = points;
    model->raw_values = values;
    model->ref = values + roots; /* the first key's angles */
    model->owned = block;
    model->factor = (PyObject *)factor;
    Py_INCREF(factor);
    model->features = at_features;
    model->model = (rbf_model){
        .n = n,
        .d = d,
        .r = r,
        .k = k,
        .points = factor->points,
        .w = w,
        .c = c,
        .origin = factor->origin,
        .basis = factor->basis,
        .lo = lo,
        .hi = hi,
        .hull_n = corners,
        .hull = hull,
    };
    model->ready = 1;
    block = NULL; /* the model's now */
    result = (PyObject *)model;
done:
    Py_XDECREF(factor);
    PyMem_Free(block);
    PyMem_Free(scratch);
    if (result == NULL && !PyErr_Occurred()) Py_RETURN_NONE;
    return result;
}

/* ---- the module ---------------------------------------------------------------------------- */

static PyMethodDef module_methods[] = {
    {"fit", rbf_fit_py, METH_VARARGS,
     "fit($module, n, d, r, k, points, origin, basis, features, w, c, /)\n--\n\n"
     "The weights into w and c; False if not definite."},
    {"hull", rbf_hull_py, METH_VARARGS,
     "hull($module, n, points, out, /)\n--\n\nThe hull's corners into out; returns their count."},
    {"fit_keys", fit_keys_py, METH_VARARGS,
     "fit_keys($module, keys, cols, rows, d, roots, factors, /)\n--\n\n"
     "The fitted Model of keys at distinct blocks spread over the panel, or None."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef rbf_module = {
    PyModuleDef_HEAD_INIT, "_rbf", "Radial basis functions for spatial keyframing.", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__rbf(void)
{
    if (PyType_Ready(&ModelType) < 0 || PyType_Ready(&FactorType) < 0) return NULL;
    s_block = PyUnicode_InternFromString("block");
    s_pose = PyUnicode_InternFromString("pose");
    s_values = PyUnicode_InternFromString("values");
    if (s_block == NULL || s_pose == NULL || s_values == NULL) return NULL;
    PyObject *m = PyModule_Create(&rbf_module);
    if (m == NULL) return NULL;
    if (PyModule_AddObjectRef(m, "Model", (PyObject *)&ModelType) < 0
        || PyModule_AddObjectRef(m, "Factor", (PyObject *)&FactorType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
