/*
 * The CPython binding of the CCD solver (ccd.h): the Solver type, whose methods check the
 * buffers they are given, hand them to the solver as plain arrays and structs, and turn its
 * results and statuses into Python values and exceptions. The arithmetic is in ccd.c.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h> /* PyObject, buffers, argument parsing */

#include "ccd.h" /* ccd_solver, ccd_new, ccd_forward, ccd_solve */

typedef struct {
    PyObject_HEAD
    ccd_solver *ccd;
} Solver;

/* ---------------------------------------------------------------- helpers */

static int
get_buffer(PyObject *obj, Py_buffer *view, int writable, size_t itemsize,
           Py_ssize_t expected, const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if ((size_t)view->itemsize != itemsize
        || (expected >= 0 && view->len != expected * (Py_ssize_t)itemsize)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of %zu bytes",
                     what, expected, itemsize);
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

/* Gets count buffers; on failure releases the ones already taken. */
static int
get_buffers(PyObject **objs, Py_buffer *views, const int *writable, const size_t *itemsize,
            const Py_ssize_t *expected, const char **what, int count)
{
    for (int i = 0; i < count; i++)
        if (get_buffer(objs[i], &views[i], writable[i], itemsize[i], expected[i], what[i]) < 0) {
            release(views, i);
            return -1;
        }
    return 0;
}

/* Sets the exception for a status the solver returned. */
static void
raise_status(ccd_status status)
{
    if (status == CCD_NO_MEMORY)
        PyErr_NoMemory();
    else
        PyErr_SetString(PyExc_ValueError, ccd_status_text(status));
}

static int
initialised(Solver *S)
{
    if (S->ccd) return 1;
    PyErr_SetString(PyExc_RuntimeError, "Solver is not initialised");
    return 0;
}

/* ---------------------------------------------------------------- type */

static void
Solver_dealloc(Solver *S)
{
    ccd_free(S->ccd);
    Py_TYPE(S)->tp_free((PyObject *)S);
}

static int
Solver_init(Solver *S, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"parent", "order", "length", "lo", "hi", "limited", NULL};
    PyObject *o_parent, *o_order, *o_length, *o_lo, *o_hi, *o_limited;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOOO", kwlist, &o_parent, &o_order,
                                     &o_length, &o_lo, &o_hi, &o_limited))
        return -1;
    if (S->ccd) {
        PyErr_SetString(PyExc_RuntimeError, "Solver is already initialised");
        return -1;
    }
    Py_buffer b_parent;
    if (get_buffer(o_parent, &b_parent, 0, sizeof(int), -1, "parent") < 0) return -1;
    int n = (int)(b_parent.len / (Py_ssize_t)sizeof(int));
    /* order, length, lo, hi, limited */
    Py_buffer v[5];
    PyObject *objs[5] = {o_order, o_length, o_lo, o_hi, o_limited};
    const int writable[5] = {0, 0, 0, 0, 0};
    const size_t itemsize[5] = {sizeof(int), sizeof(double), sizeof(double), sizeof(double), 1};
    const Py_ssize_t expected[5] = {n, n, n, n, n};
    const char *what[5] = {"order", "length", "lo", "hi", "limited"};
    if (get_buffers(objs, v, writable, itemsize, expected, what, 5) < 0) {
        PyBuffer_Release(&b_parent);
        return -1;
    }
    ccd_tree tree = {n, b_parent.buf, v[0].buf, v[1].buf, v[2].buf, v[3].buf, v[4].buf};
    ccd_status status;
    S->ccd = ccd_new(&tree, &status);
    PyBuffer_Release(&b_parent);
    release(v, 5);
    if (!S->ccd) {
        raise_status(status);
        return -1;
    }
    return 0;
}

/* ---------------------------------------------------------------- FK */

PyDoc_STRVAR(forward_doc,
"forward($self, angles, root_x, root_y, out, /)\n--\n\n"
"World positions of every joint: out[2j], out[2j+1] for joint j.");

static PyObject *
Solver_forward(Solver *S, PyObject *args)
{
    PyObject *o_angles, *o_out;
    double rx, ry;
    if (!PyArg_ParseTuple(args, "OddO", &o_angles, &rx, &ry, &o_out)) return NULL;
    if (!initialised(S)) return NULL;
    Py_ssize_t n = ccd_joints(S->ccd);
    Py_buffer v[2];
    PyObject *objs[2] = {o_angles, o_out};
    const int writable[2] = {0, 1};
    const size_t itemsize[2] = {sizeof(double), sizeof(double)};
    const Py_ssize_t expected[2] = {n, 2 * n};
    const char *what[2] = {"angles", "out"};
    if (get_buffers(objs, v, writable, itemsize, expected, what, 2) < 0) return NULL;
    ccd_forward(S->ccd, v[0].buf, rx, ry, v[1].buf);
    release(v, 2);
    Py_RETURN_NONE;
}

/* ---------------------------------------------------------------- IK */

PyDoc_STRVAR(solve_doc,
"solve($self, angles, root_x, root_y, effectors, goals, moved, tolerance, max_iterations, /)\n"
"--\n\n"
"Multi-constraint CCD. angles (float64, writable) is the warm start and receives\n"
"the result. effectors (int32) are joint indices, goals (float64) their goal\n"
"points as x0, y0, x1, y1, ..., moved (uint8) 1 for a dragged effector and 0 for\n"
"a pinned one. Stops when the summed squared distance is below tolerance**2.\n"
"Returns (iterations, summed squared distance).");

static PyObject *
Solver_solve(Solver *S, PyObject *args)
{
    PyObject *o_angles, *o_eff, *o_goals, *o_moved;
    double rx, ry, tol;
    int max_iter;
    if (!PyArg_ParseTuple(args, "OddOOOdi", &o_angles, &rx, &ry, &o_eff, &o_goals,
                          &o_moved, &tol, &max_iter))
        return NULL;
    if (!initialised(S)) return NULL;
    Py_ssize_t n = ccd_joints(S->ccd);
    Py_buffer b_eff;
    if (get_buffer(o_eff, &b_eff, 0, sizeof(int), -1, "effectors") < 0) return NULL;
    Py_ssize_t m = b_eff.len / (Py_ssize_t)sizeof(int);
    PyBuffer_Release(&b_eff);
    if (m > n) {
        raise_status(CCD_TOO_MANY_EFFECTORS);
        return NULL;
    }
    /* angles, effectors, goals, moved */
    Py_buffer v[4];
    PyObject *objs[4] = {o_angles, o_eff, o_goals, o_moved};
    const int writable[4] = {1, 0, 0, 0};
    const size_t itemsize[4] = {sizeof(double), sizeof(int), sizeof(double), 1};
    const Py_ssize_t expected[4] = {n, m, 2 * m, m};
    const char *what[4] = {"angles", "effectors", "goals", "moved"};
    if (get_buffers(objs, v, writable, itemsize, expected, what, 4) < 0) return NULL;
    ccd_goals goals = {(int)m, v[1].buf, v[2].buf, v[3].buf, tol, max_iter};
    ccd_result result;
    ccd_status status = ccd_solve(S->ccd, v[0].buf, rx, ry, &goals, &result);
    release(v, 4);
    if (status != CCD_OK) {
        raise_status(status);
        return NULL;
    }
    return Py_BuildValue("id", result.iterations, result.error);
}

/* ---------------------------------------------------------------- module */

static PyMethodDef Solver_methods[] = {
    {"forward", (PyCFunction)Solver_forward, METH_VARARGS, forward_doc},
    {"solve", (PyCFunction)Solver_solve, METH_VARARGS, solve_doc},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject SolverType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "penpuppet.rig._ccd.Solver",
    .tp_basicsize = sizeof(Solver),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Solver(parent, order, length, lo, hi, limited): FK and CCD for one joint tree.",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Solver_init,
    .tp_dealloc = (destructor)Solver_dealloc,
    .tp_methods = Solver_methods,
};

static struct PyModuleDef ccd_module = {
    PyModuleDef_HEAD_INIT, "_ccd", "FK and multi-constraint CCD IK for 2D joint trees.", -1,
    NULL, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__ccd(void)
{
    if (PyType_Ready(&SolverType) < 0) return NULL;
    PyObject *m = PyModule_Create(&ccd_module);
    if (!m) return NULL;
    Py_INCREF(&SolverType);
    if (PyModule_AddObject(m, "Solver", (PyObject *)&SolverType) < 0) {
        Py_DECREF(&SolverType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
