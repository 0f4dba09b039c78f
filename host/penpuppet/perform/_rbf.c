/* The CPython binding of rbf.c: buffers in, buffers out; the numbers are rbf.c's. */
#define PY_SSIZE_T_CLEAN
#include <Python.h> // the CPython API

#include <math.h>   // atan2, floor
#include <string.h> // memset

#include "rbf.h" // rbf_fit, rbf_hull, rbf_eval, rbf_model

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

/* ---- Model: a fitted interpolant ----------------------------------------------------------- */

enum { POINTS, W, C, ORIGIN, BASIS, LO, HI, HULL, REF, HELD };

typedef struct {
    PyObject_HEAD
    rbf_model model;
    int roots;   /* channels taken as they are (root translation); the rest are angles */
    int angles;  /* angle channels, fitted as cos then sin */
    Py_buffer held[HELD];
    int holding; /* buffers taken so far */
    double at[3];
    double *features;
} Model;

static void
Model_dealloc(Model *self)
{
    release(self->held, self->holding);
    PyMem_Free(self->features);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int
Model_init(Model *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"n",     "d",  "r",  "roots", "angles", "points", "w",
                             "c",     "origin", "basis", "lo", "hi", "hull", "ref", NULL};
    int n, d, r, roots, angles;
    PyObject *o[HELD];
    if (self->holding) {
        PyErr_SetString(PyExc_TypeError, "Model is initialised once");
        return -1;
    }
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "iiiiiOOOOOOOOO", kwlist, &n, &d, &r, &roots,
                                     &angles, &o[POINTS], &o[W], &o[C], &o[ORIGIN], &o[BASIS],
                                     &o[LO], &o[HI], &o[HULL], &o[REF]))
        return -1;
    const int k = roots + 2 * angles;
    if (check_shape(n, d, r, k) < 0 || roots < 0 || angles < 0) return -1;
    Py_ssize_t hull_len = PyObject_Length(o[HULL]);
    if (hull_len < 0 || hull_len % 2) {
        PyErr_SetString(PyExc_ValueError, "hull: expected pairs of float64 values");
        return -1;
    }
    const Py_ssize_t counts[HELD] = {(Py_ssize_t)n * d, (Py_ssize_t)n * k,
                                     (Py_ssize_t)(1 + r) * k, d, (Py_ssize_t)d * r, d, d,
                                     hull_len, angles};
    const char *what[HELD] = {"points", "w", "c", "origin", "basis", "lo", "hi", "hull", "ref"};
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
    return 0;
}

static int
evaluate(Model *self, PyObject *args, Py_buffer *out, Py_ssize_t count)
{
    double p[3];
    PyObject *o_out;
    if (self->holding != HELD) {
        PyErr_SetString(PyExc_TypeError, "Model is not initialised");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "dddO", &p[0], &p[1], &p[2], &o_out)) return -1;
    if (get_doubles(o_out, out, 1, count, "out") < 0) return -1;
    rbf_eval(&self->model, p, self->at, self->features);
    return 0;
}

/* pose(x, y, pressure, out) -> channels with no direction: root values, then each angle as
 * atan2 of its fitted sine and cosine, within half a turn of ref; an angle whose cosine and sine
 * both vanish (keys pulling opposite ways) is written as NaN and counted. */
static PyObject *
Model_pose(Model *self, PyObject *args)
{
    Py_buffer out;
    const int roots = self->roots, na = self->angles;
    if (evaluate(self, args, &out, roots + na) < 0) return NULL;
    double *o = out.buf;
    const double *f = self->features, *ref = self->held[REF].buf;
    for (int i = 0; i < roots; i++) o[i] = f[i];
    long weak = 0;
    for (int i = 0; i < na; i++) {
        const double c = f[roots + i], s = f[roots + na + i];
        if (c * c + s * s < 1e-12) {
            o[roots + i] = NAN;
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

/* features(x, y, pressure, out) -> (x, y, pressure) of the point used (clamped, projected);
 * out gets the fitted features there. */
static PyObject *
Model_features(Model *self, PyObject *args)
{
    Py_buffer out;
    if (evaluate(self, args, &out, self->model.k) < 0) return NULL;
    memcpy(out.buf, self->features, sizeof(double) * self->model.k);
    PyBuffer_Release(&out);
    const double z = self->model.d > 2 ? self->at[2] : 0.0;
    return Py_BuildValue("ddd", self->at[0], self->at[1], z);
}

static PyMethodDef Model_methods[] = {
    {"pose", (PyCFunction)Model_pose, METH_VARARGS,
     "pose($self, x, y, pressure, out, /)\n--\n\nThe channels into out; returns the weak angles."},
    {"features", (PyCFunction)Model_features, METH_VARARGS,
     "features($self, x, y, pressure, out, /)\n--\n\n"
     "The features into out; returns the point used."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "penpuppet.perform._rbf.Model",
    .tp_doc = "Model(n, d, r, roots, angles, points, w, c, origin, basis, lo, hi, hull, ref)\n"
              "--\n\n"
              "A fitted RBF interpolant over arrays it keeps.",
    .tp_basicsize = sizeof(Model),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Model_init,
    .tp_dealloc = (destructor)Model_dealloc,
    .tp_methods = Model_methods,
};

/* ---- the module ---------------------------------------------------------------------------- */

static PyMethodDef module_methods[] = {
    {"fit", rbf_fit_py, METH_VARARGS,
     "fit($module, n, d, r, k, points, origin, basis, features, w, c, /)\n--\n\n"
     "The weights into w and c; False if not definite."},
    {"hull", rbf_hull_py, METH_VARARGS,
     "hull($module, n, points, out, /)\n--\n\nThe hull's corners into out; returns their count."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef rbf_module = {
    PyModuleDef_HEAD_INIT, "_rbf", "Radial basis functions for spatial keyframing.", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__rbf(void)
{
    if (PyType_Ready(&ModelType) < 0) return NULL;
    PyObject *m = PyModule_Create(&rbf_module);
    if (m == NULL) return NULL;
    Py_INCREF(&ModelType);
    if (PyModule_AddObject(m, "Model", (PyObject *)&ModelType) < 0) {
        Py_DECREF(&ModelType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
