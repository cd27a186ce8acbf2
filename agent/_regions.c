/* agent.fields.regions compiled: the 4-connected free regions of a grid, labelled 1, 2, ... in
 * the raster order of each region's first cell (0: occupied), as scipy.ndimage.label numbers
 * them. An agent process would otherwise import scipy.ndimage for it.
 *
 * label(occupied, ny, nx, out) -> the number of regions; `occupied` bytes (nonzero =
 * occupied) row-major, `out` int32 per cell.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>

static Py_ssize_t label(const char *occ, Py_ssize_t ny, Py_ssize_t nx, int32_t *out, Py_ssize_t *queue) {
    Py_ssize_t n = ny * nx;
    int32_t next = 0;
    for (Py_ssize_t i = 0; i < n; i++) out[i] = 0;
    for (Py_ssize_t s = 0; s < n; s++) {
        if (occ[s] || out[s]) continue;
        out[s] = ++next;
        Py_ssize_t head = 0, tail = 0;
        queue[tail++] = s;
        while (head < tail) {
            Py_ssize_t cell = queue[head++], r = cell / nx, c = cell % nx;
            Py_ssize_t nb[4] = {r > 0 ? cell - nx : -1, r + 1 < ny ? cell + nx : -1, c > 0 ? cell - 1 : -1,
                                c + 1 < nx ? cell + 1 : -1};
            for (int k = 0; k < 4; k++) {
                if (nb[k] >= 0 && !occ[nb[k]] && !out[nb[k]]) {
                    out[nb[k]] = next;
                    queue[tail++] = nb[k];
                }
            }
        }
    }
    return next;
}

static PyObject *py_label(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer occ, out;
    Py_ssize_t ny, nx;
    if (!PyArg_ParseTuple(args, "y*nnw*", &occ, &ny, &nx, &out)) return NULL;
    PyObject *result = NULL;
    if (ny < 0 || nx < 0 || occ.len != ny * nx || out.len != ny * nx * (Py_ssize_t)sizeof(int32_t)) {
        PyErr_SetString(PyExc_ValueError, "label: the cells and the labels must be ny * nx");
        goto done;
    }
    Py_ssize_t *queue = malloc(sizeof(Py_ssize_t) * (size_t)(ny * nx + 1));
    if (queue == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t count;
    Py_BEGIN_ALLOW_THREADS
    count = label(occ.buf, ny, nx, out.buf, queue);
    Py_END_ALLOW_THREADS
    free(queue);
    result = PyLong_FromSsize_t(count);
done:
    PyBuffer_Release(&occ);
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"label", py_label, METH_VARARGS,
     "label(occupied, ny, nx, out): the 4-connected free regions labelled into out; their number."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_regions", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__regions(void) { return PyModule_Create(&module); }
