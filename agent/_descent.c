/* agent.paths' steepest descent compiled: from a cell, step to the lowest of the 8 neighbours
 * (the first in the order below on a tie) while it is lower than the cell itself, never
 * cutting a wall corner diagonally. The same comparisons in the same order as the rule in
 * agent.paths states, so the same cells.
 *
 * descent(field, occupied, ny, nx, row, col) -> list of the flat indices stepped to, where
 * `field` is float64 row-major and `occupied` the grid's cells as bytes (nonzero = occupied).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>

static const int DR[8] = {-1, 1, 0, 0, -1, -1, 1, 1};
static const int DC[8] = {0, 0, -1, 1, -1, 1, -1, 1};

static PyObject *py_descent(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer fb;
    const char *occ;
    Py_ssize_t occ_len, ny, nx, row, col;
    if (!PyArg_ParseTuple(args, "y*y#nnnn", &fb, &occ, &occ_len, &ny, &nx, &row, &col)) return NULL;
    PyObject *out = NULL;
    int64_t *steps = NULL;
    if (ny < 1 || nx < 1 || fb.len != ny * nx * (Py_ssize_t)sizeof(double) || occ_len != ny * nx) {
        PyErr_SetString(PyExc_ValueError, "descent: the field and the cells must be ny * nx");
        goto done;
    }
    if (row < 0 || row >= ny || col < 0 || col >= nx) {
        PyErr_SetString(PyExc_ValueError, "descent: the start is off the grid");
        goto done;
    }
    const double *f = fb.buf;
    Py_ssize_t cap = 1024, n = 0;
    steps = malloc(sizeof(int64_t) * (size_t)cap);
    if (steps == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t k = 0; k < ny * nx; k++) {
        double best = f[row * nx + col];
        Py_ssize_t br = -1, bc = -1;
        for (int i = 0; i < 8; i++) {
            Py_ssize_t r = row + DR[i], c = col + DC[i];
            if (r < 0 || r >= ny || c < 0 || c >= nx || occ[r * nx + c]) continue;
            if (DR[i] && DC[i] && (occ[(row + DR[i]) * nx + col] || occ[row * nx + col + DC[i]])) continue;
            if (f[r * nx + c] < best) {
                best = f[r * nx + c];
                br = r;
                bc = c;
            }
        }
        if (br < 0) break;
        row = br;
        col = bc;
        if (n == cap) {
            cap *= 2;
            int64_t *grown = realloc(steps, sizeof(int64_t) * (size_t)cap);
            if (grown == NULL) {
                PyErr_NoMemory();
                goto done;
            }
            steps = grown;
        }
        steps[n++] = row * nx + col;
    }
    out = PyList_New(n);
    if (out == NULL) goto done;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *v = PyLong_FromLongLong(steps[i]);
        if (v == NULL) {
            Py_CLEAR(out);
            goto done;
        }
        PyList_SET_ITEM(out, i, v);
    }
done:
    free(steps);
    PyBuffer_Release(&fb);
    return out;
}

static PyMethodDef methods[] = {
    {"descent", py_descent, METH_VARARGS,
     "descent(field, occupied, ny, nx, row, col): the flat indices of the cells the steepest "
     "descent from (row, col) steps to, in order."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_descent", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__descent(void) { return PyModule_Create(&module); }
