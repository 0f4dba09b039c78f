/* The CPython binding of compose.c: buffers in, buffers out; the numbers are compose.c's. */
#define PY_SSIZE_T_CLEAN
#include <Python.h> // the CPython API

#include <limits.h> // INT_MAX
#include <string.h> // strcmp, strchr

#include "compose.h" // compose_linear_xy, compose_linear_xy_at, compose_blend

/* ---- buffers ------------------------------------------------------------------------------- */

/* a C-contiguous buffer of count items of a format in formats ("d" float64, "lq" int64) */
static int
get_items(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t count, const char *formats,
          const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    const char *f = view->format;
    if (f != NULL && (*f == '=' || *f == '@')) f++;
    if (view->itemsize != 8 || f == NULL || strlen(f) != 1 || strchr(formats, *f) == NULL
        || (count >= 0 && view->len != count * 8) || view->len / 8 > INT_MAX) {
        if (count >= 0)
            PyErr_Format(PyExc_ValueError, "%s: expected %zd %s values", what, count,
                         *formats == 'd' ? "float64" : "int64");
        else
            PyErr_Format(PyExc_ValueError, "%s: expected %s values", what,
                         *formats == 'd' ? "float64" : "int64");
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

/* ---- LinearXY: a compiled linear-xy key set ------------------------------------------------- */

enum { A, B, AB, LEN2, AXIS, BASE, DELTA, HELD };

typedef struct {
    PyObject_HEAD
    compose_linear_xy model;
    Py_buffer held[HELD]; /* the caller's arrays, kept */
    int holding;
} LinearXY;

static void
LinearXY_dealloc(LinearXY *self)
{
    release(self->held, self->holding);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int
LinearXY_init(LinearXY *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"a", "b", "ab", "len2", "axis", "base", "delta", NULL};
    PyObject *o[HELD];
    if (self->holding) {
        PyErr_SetString(PyExc_TypeError, "LinearXY is initialised once");
        return -1;
    }
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOOOO", kwlist, &o[A], &o[B], &o[AB],
                                     &o[LEN2], &o[AXIS], &o[BASE], &o[DELTA]))
        return -1;
    Py_ssize_t segments = PyObject_Length(o[LEN2]);
    if (segments < 1) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "LinearXY: no segments");
        return -1;
    }
    Py_buffer probe;
    if (get_items(o[BASE], &probe, 0, -1, "d", "base") < 0) return -1;
    const Py_ssize_t channels = probe.len / 8 / segments;
    PyBuffer_Release(&probe);
    if (channels < 1) {
        PyErr_SetString(PyExc_ValueError, "LinearXY: no channels");
        return -1;
    }
    const Py_ssize_t counts[HELD] = {2 * segments, 2 * segments, 2 * segments, segments,
                                     segments, segments * channels, segments * channels};
    const char *what[HELD] = {"a", "b", "ab", "len2", "axis", "base", "delta"};
    for (int i = 0; i < HELD; i++) {
        if (get_items(o[i], &self->held[i], 0, counts[i], i == AXIS ? "lq" : "d", what[i]) < 0)
            return -1;
        self->holding = i + 1;
    }
    const int64_t *axis = self->held[AXIS].buf;
    for (Py_ssize_t s = 0; s < segments; s++)
        if (axis[s] < 0 || axis[s] > 2) {
            PyErr_SetString(PyExc_ValueError, "LinearXY: an axis is 0, 1 or 2");
            return -1;
        }
    self->model = (compose_linear_xy){
        .segments = (int)segments,
        .channels = (int)channels,
        .a = self->held[A].buf,
        .b = self->held[B].buf,
        .ab = self->held[AB].buf,
        .len2 = self->held[LEN2].buf,
        .axis = axis,
        .base = self->held[BASE].buf,
        .delta = self->held[DELTA].buf,
    };
    return 0;
}

/* at(x, y, out) -> None */
static PyObject *
LinearXY_at(LinearXY *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (self->holding != HELD) {
        PyErr_SetString(PyExc_TypeError, "LinearXY is not initialised");
        return NULL;
    }
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "at takes x, y and out");
        return NULL;
    }
    const double x = PyFloat_AsDouble(args[0]);
    if (x == -1.0 && PyErr_Occurred()) return NULL;
    const double y = PyFloat_AsDouble(args[1]);
    if (y == -1.0 && PyErr_Occurred()) return NULL;
    Py_buffer out;
    if (get_items(args[2], &out, 1, self->model.channels, "d", "out") < 0) return NULL;
    compose_linear_xy_at(&self->model, x, y, out.buf);
    PyBuffer_Release(&out);
    Py_RETURN_NONE;
}

static PyMethodDef LinearXY_methods[] = {
    {"at", (PyCFunction)(void (*)(void))LinearXY_at, METH_FASTCALL,
     "at($self, x, y, out, /)\n--\n\nThe channels at pen point (x, y) into out."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject LinearXYType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "penpuppet.perform._compose.LinearXY",
    .tp_doc = "LinearXY(a, b, ab, len2, axis, base, delta)\n--\n\n"
              "A linear-xy key set's segments over arrays it keeps.",
    .tp_basicsize = sizeof(LinearXY),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)LinearXY_init,
    .tp_dealloc = (destructor)LinearXY_dealloc,
    .tp_methods = LinearXY_methods,
};

/* ---- blend(out, value, rest, linear, angular, w, additive) -> None -------------------------- */

enum { OUT, VALUE, REST, LINEAR, ANGULAR, ARRAYS };

static PyObject *
blend_py(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != ARRAYS + 2) {
        PyErr_SetString(PyExc_TypeError, "blend takes out, value, rest, linear, angular, w, "
                                         "additive");
        return NULL;
    }
    const double w = PyFloat_AsDouble(args[ARRAYS]);
    if (w == -1.0 && PyErr_Occurred()) return NULL;
    const int additive = PyObject_IsTrue(args[ARRAYS + 1]);
    if (additive < 0) return NULL;
    static const char *const what[ARRAYS] = {"out", "value", "rest", "linear", "angular"};
    Py_buffer v[ARRAYS];
    Py_ssize_t n = -1;
    for (int i = 0; i < ARRAYS; i++) {
        const int indices = i == LINEAR || i == ANGULAR;
        if (get_items(args[i], &v[i], i == OUT, indices ? -1 : n, indices ? "lq" : "d", what[i])
            < 0) {
            release(v, i);
            return NULL;
        }
        if (i == OUT) n = v[i].len / 8;
    }
    const Py_ssize_t n_linear = v[LINEAR].len / 8, n_angular = v[ANGULAR].len / 8;
    const ptrdiff_t *linear = v[LINEAR].buf, *angular = v[ANGULAR].buf;
    for (Py_ssize_t k = 0; k < n_linear + n_angular; k++) {
        const ptrdiff_t i = k < n_linear ? linear[k] : angular[k - n_linear];
        if (i < 0 || i >= n) {
            PyErr_Format(PyExc_IndexError, "blend: channel %zd of a pose of %zd", (Py_ssize_t)i,
                         n);
            release(v, ARRAYS);
            return NULL;
        }
    }
    compose_blend((int)n_linear, linear, (int)n_angular, angular, v[REST].buf, v[VALUE].buf, w,
                  additive, v[OUT].buf);
    release(v, ARRAYS);
    Py_RETURN_NONE;
}

/* ---- the module ---------------------------------------------------------------------------- */

static PyMethodDef module_methods[] = {
    {"blend", (PyCFunction)(void (*)(void))blend_py, METH_FASTCALL,
     "blend($module, out, value, rest, linear, angular, w, additive, /)\n--\n\n"
     "One layer's value blended into out at its linear and angular channels."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef compose_module = {
    PyModuleDef_HEAD_INIT, "_compose", "The live pose's arithmetic: linear-xy and layer blends.",
    -1, module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__compose(void)
{
    if (PyType_Ready(&LinearXYType) < 0) return NULL;
    PyObject *m = PyModule_Create(&compose_module);
    if (m == NULL) return NULL;
    if (PyModule_AddObjectRef(m, "LinearXY", (PyObject *)&LinearXYType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
