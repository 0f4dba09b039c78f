/* The CPython binding of limit.c: float64 buffers of one length in, position, velocity and out
 * written in place; the numbers are limit.c's. */
#define PY_SSIZE_T_CLEAN
#include <Python.h> // the CPython API

#include <limits.h> // INT_MAX
#include <string.h> // strcmp

#include "limit.h" // limit_step

enum { LO, HI, VMAX, AMAX, POSITION, VELOCITY, TARGET, OUT, COUNT };

static const char *const names[COUNT] = {
    "lo", "hi", "vmax", "amax", "position", "velocity", "target", "out",
};

/* step(dt, lo, hi, vmax, amax, position, velocity, target, out) -> None */
static PyObject *
step_py(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 1 + COUNT) {
        PyErr_SetString(PyExc_TypeError, "step takes dt and eight arrays");
        return NULL;
    }
    const double dt = PyFloat_AsDouble(args[0]);
    if (dt == -1.0 && PyErr_Occurred()) return NULL;
    if (!(dt > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "step: dt must be positive");
        return NULL;
    }
    Py_buffer views[COUNT];
    int held = 0;
    Py_ssize_t length = -1;
    for (; held < COUNT; held++) {
        const int writable = held == POSITION || held == VELOCITY || held == OUT;
        Py_buffer *v = &views[held];
        if (PyObject_GetBuffer(args[1 + held], v,
                               PyBUF_C_CONTIGUOUS | PyBUF_FORMAT
                                   | (writable ? PyBUF_WRITABLE : 0))
            < 0)
            break;
        const Py_ssize_t count = v->len / (Py_ssize_t)sizeof(double);
        if (v->itemsize != sizeof(double) || v->format == NULL || strcmp(v->format, "d") != 0
            || (length >= 0 && count != length) || count > INT_MAX) {
            PyErr_Format(PyExc_ValueError, "step: %s: expected %zd float64 values", names[held],
                         length >= 0 ? length : count);
            PyBuffer_Release(v);
            break;
        }
        length = count;
    }
    if (held == COUNT) {
        limit_step((int)length, dt, views[LO].buf, views[HI].buf, views[VMAX].buf,
                   views[AMAX].buf, views[POSITION].buf, views[VELOCITY].buf, views[TARGET].buf,
                   views[OUT].buf);
    }
    for (int i = 0; i < held; i++) PyBuffer_Release(&views[i]);
    if (held < COUNT) return NULL;
    Py_RETURN_NONE;
}

static PyMethodDef module_methods[] = {
    {"step", (PyCFunction)(void (*)(void))step_py, METH_FASTCALL,
     "step($module, dt, lo, hi, vmax, amax, position, velocity, target, out, /)\n--\n\n"
     "The next command into out; position and velocity updated in place."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef limit_module = {
    PyModuleDef_HEAD_INIT, "_limit", "The safety limiter's step.", -1, module_methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__limit(void)
{
    return PyModule_Create(&limit_module);
}
