/* protocol.lidar.cast's inner loop compiled: each beam's samples in order until the first one
 * in an occupied or off-grid cell. The cell of a sample is computed as lidar.cast states it,
 * in the same double arithmetic and order (offset + position, minus the origin where it is
 * not zero, divided by the resolution where it is not a power of two, floored), so the same
 * cells to the last bit. The GIL is released: scans of several robots may run on threads.
 *
 * first_hits(occupied, ny, nx, ox, oy, n_beams, n_samples, x, y, x0, y0, res, divide, out):
 * `ox`, `oy` the template's offsets (float64, beams x samples, row-major, already scaled),
 * `out` int64 per beam: the index of its first blocked sample, or -1.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

/* One beam's first blocked sample: the cell is floor(p), and for p >= 0 that is the integer
 * part (a conversion, not a call to floor); p < 0, whose floor is negative, is off the grid. The
 * variants by origin and division are separate loops (the conditions hoisted out by hand). */
#define FIRST_HIT(SHIFT_X, SHIFT_Y, DIVIDE)                                                       \
    for (int64_t s = 0; s < n_samples; s++) {                                                   \
        double c = bx[s] + x, r = by[s] + y;                                                    \
        if (SHIFT_X) c -= x0;                                                                   \
        if (SHIFT_Y) r -= y0;                                                                   \
        if (DIVIDE) {                                                                           \
            c /= res;                                                                           \
            r /= res;                                                                           \
        }                                                                                       \
        if (!(r >= 0.0 && c >= 0.0 && r < fny && c < fnx) || occ[(int64_t)r * nx + (int64_t)c]) { \
            out[b] = s;                                                                         \
            break;                                                                              \
        }                                                                                       \
    }

static void first_hits(const char *occ, int64_t ny, int64_t nx, const double *ox, const double *oy,
                       int64_t n_beams, int64_t n_samples, double x, double y, double x0, double y0,
                       double res, int divide, int64_t *out) {
    const double fny = (double)ny, fnx = (double)nx;
    const int shifted = x0 != 0.0 || y0 != 0.0;
    for (int64_t b = 0; b < n_beams; b++) {
        const double *bx = ox + b * n_samples, *by = oy + b * n_samples;
        out[b] = -1;
        if (!shifted && !divide) {
            FIRST_HIT(0, 0, 0)
        } else {
            FIRST_HIT(x0 != 0.0, y0 != 0.0, divide)
        }
    }
}

static PyObject *py_first_hits(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer occ, ox, oy, out;
    Py_ssize_t ny, nx, n_beams, n_samples;
    double x, y, x0, y0, res;
    int divide;
    if (!PyArg_ParseTuple(args, "y*nny*y*nndddddpw*", &occ, &ny, &nx, &ox, &oy, &n_beams, &n_samples,
                          &x, &y, &x0, &y0, &res, &divide, &out))
        return NULL;
    PyObject *result = NULL;
    Py_ssize_t cells = n_beams * n_samples * (Py_ssize_t)sizeof(double);
    if (ny < 0 || nx < 0 || n_beams < 0 || n_samples < 0 || occ.len != ny * nx || ox.len != cells ||
        oy.len != cells || out.len != n_beams * (Py_ssize_t)sizeof(int64_t)) {
        PyErr_SetString(PyExc_ValueError, "first_hits: the arrays do not have the sizes given");
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    first_hits(occ.buf, ny, nx, ox.buf, oy.buf, n_beams, n_samples, x, y, x0, y0, res, divide, out.buf);
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    PyBuffer_Release(&occ);
    PyBuffer_Release(&ox);
    PyBuffer_Release(&oy);
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"first_hits", py_first_hits, METH_VARARGS,
     "first_hits(occupied, ny, nx, ox, oy, n_beams, n_samples, x, y, x0, y0, res, divide, out): "
     "per beam, the index of its first sample in an occupied or off-grid cell, or -1, into out."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_lidar", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__lidar(void) { return PyModule_Create(&module); }
