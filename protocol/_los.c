/* protocol.geometry.first_blocked compiled: the supercover walk of protocol.geometry.supercover
 * (protocol/_supercover.h), step for step and in the same double arithmetic, stopping at the
 * first occupied or off-grid cell. The radio, the world and the planner ask it hundreds of
 * thousands of times a trial; the Python generator `supercover` stays the reference the tests
 * hold it to.
 *
 * first_blocked(flat, ny, nx, x0, y0, res, ax, ay, bx, by) -> float | None, where `flat` is
 * the grid's cells row-major as bytes (nonzero = occupied).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

#include "_supercover.h"

static PyObject *py_first_blocked(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "first_blocked takes 10 arguments");
        return NULL;
    }
    if (!PyBytes_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "first_blocked: the cells must be bytes");
        return NULL;
    }
    int64_t ny = PyLong_AsLongLong(args[1]), nx = PyLong_AsLongLong(args[2]);
    double v[7];
    for (int i = 0; i < 7; i++) v[i] = PyFloat_AsDouble(args[3 + i]);
    if (PyErr_Occurred()) return NULL;
    if (ny < 0 || nx < 0 || PyBytes_GET_SIZE(args[0]) != ny * nx) {
        PyErr_SetString(PyExc_ValueError, "first_blocked: the cells are not ny * nx bytes");
        return NULL;
    }
    for (int i = 0; i < 7; i++) {
        if (!isfinite(v[i])) {
            PyErr_SetString(PyExc_ValueError, "first_blocked: a coordinate is not finite");
            return NULL;
        }
    }
    double t = walk(PyBytes_AS_STRING(args[0]), ny, nx, v[0], v[1], v[2], v[3], v[4], v[5], v[6]);
    if (t < 0.0) Py_RETURN_NONE;
    return PyFloat_FromDouble(t);
}

static PyMethodDef methods[] = {
    {"first_blocked", (PyCFunction)(void (*)(void))py_first_blocked, METH_FASTCALL,
     "first_blocked(flat, ny, nx, x0, y0, res, ax, ay, bx, by): the fraction of a->b at which "
     "the segment first enters an occupied or off-grid cell, or None."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_los", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__los(void) { return PyModule_Create(&module); }
