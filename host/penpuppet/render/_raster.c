/* The CPython binding of raster.c: a picture's planes as a float32 buffer, the shapes' numbers
 * as floats; each call returns the box it may have changed, or None. */
#define PY_SSIZE_T_CLEAN
#include <Python.h> // the CPython API

#include <string.h> // strcmp

#include "raster.h" // raster_picture, raster_box, the shapes

/* ---- arguments ----------------------------------------------------------------------------- */

/* A writable, C-contiguous float32 buffer of shape (3, height, width). */
static int
get_picture(PyObject *obj, Py_buffer *view, raster_picture *pic)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE;
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->itemsize != sizeof(float) || view->format == NULL || strcmp(view->format, "f") != 0
        || view->ndim != 3 || view->shape[0] != 3 || view->shape[1] > 65536
        || view->shape[2] > 65536) {
        PyErr_SetString(PyExc_ValueError,
                        "planes: expected a float32 array of shape (3, height, width)");
        PyBuffer_Release(view);
        return -1;
    }
    pic->planes = view->buf;
    pic->height = (int)view->shape[1];
    pic->width = (int)view->shape[2];
    return 0;
}

static PyObject *
box_or_none(int touched, const raster_box *box)
{
    if (!touched) Py_RETURN_NONE;
    return Py_BuildValue("(iiii)", box->left, box->top, box->right, box->bottom);
}

/* ---- capsule(planes, px, py, qx, qy, r, colour) -> box | None ------------------------------ */

static PyObject *
capsule_py(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *planes;
    double px, py, qx, qy, r;
    float colour[3];
    if (!PyArg_ParseTuple(args, "Oddddd(fff)", &planes, &px, &py, &qx, &qy, &r, &colour[0],
                          &colour[1], &colour[2]))
        return NULL;
    Py_buffer view;
    raster_picture pic;
    if (get_picture(planes, &view, &pic) < 0) return NULL;
    raster_box box;
    int touched = raster_capsule(&pic, px, py, qx, qy, r, colour, &box);
    PyBuffer_Release(&view);
    return box_or_none(touched, &box);
}

/* ---- disc(planes, x, y, r, ring, outline, fill) -> box | None ------------------------------ */

static PyObject *
disc_py(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *planes;
    double x, y, r, ring;
    float outline[3], fill[3];
    if (!PyArg_ParseTuple(args, "Odddd(fff)(fff)", &planes, &x, &y, &r, &ring, &outline[0],
                          &outline[1], &outline[2], &fill[0], &fill[1], &fill[2]))
        return NULL;
    Py_buffer view;
    raster_picture pic;
    if (get_picture(planes, &view, &pic) < 0) return NULL;
    raster_box box;
    int touched = raster_disc(&pic, x, y, r, ring, outline, fill, &box);
    PyBuffer_Release(&view);
    return box_or_none(touched, &box);
}

/* ---- square(planes, x, y, r, w, colour) -> box | None -------------------------------------- */

static PyObject *
square_py(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *planes;
    double x, y, r, w;
    float colour[3];
    if (!PyArg_ParseTuple(args, "Odddd(fff)", &planes, &x, &y, &r, &w, &colour[0], &colour[1],
                          &colour[2]))
        return NULL;
    Py_buffer view;
    raster_picture pic;
    if (get_picture(planes, &view, &pic) < 0) return NULL;
    raster_box box;
    int touched = raster_square(&pic, x, y, r, w, colour, &box);
    PyBuffer_Release(&view);
    return box_or_none(touched, &box);
}

/* ---- the module ---------------------------------------------------------------------------- */

static PyMethodDef module_methods[] = {
    {"capsule", capsule_py, METH_VARARGS,
     "capsule($module, planes, px, py, qx, qy, r, colour, /)\n--\n\n"
     "A line with round ends onto planes; the box changed, or None."},
    {"disc", disc_py, METH_VARARGS,
     "disc($module, planes, x, y, r, ring, outline, fill, /)\n--\n\n"
     "A ringed disc onto planes; the box changed, or None."},
    {"square", square_py, METH_VARARGS,
     "square($module, planes, x, y, r, w, colour, /)\n--\n\n"
     "A square's outline onto planes; the box changed, or None."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef raster_module = {
    PyModuleDef_HEAD_INIT, "_raster", "Antialiased shapes onto a picture's planes.", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__raster(void)
{
    return PyModule_Create(&raster_module);
}
