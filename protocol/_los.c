/* protocol.geometry.first_blocked compiled: the supercover walk of protocol.geometry.supercover,
 * step for step and in the same double arithmetic, stopping at the first occupied or
 * off-grid cell. The radio, the world and the planner ask it hundreds of thousands of times
 * a trial; the Python generator `supercover` stays the reference the tests hold it to.
 *
 * first_blocked(flat, ny, nx, x0, y0, res, ax, ay, bx, by) -> float | None, where `flat` is
 * the grid's cells row-major as bytes (nonzero = occupied).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

static inline int blocked(const char *occ, int64_t ny, int64_t nx, int64_t row, int64_t col) {
    return !(row >= 0 && row < ny && col >= 0 && col < nx) || occ[row * nx + col];
}

/* -1.0 for "none": a fraction is never negative. */
static double walk(const char *occ, int64_t ny, int64_t nx, double x0, double y0, double res,
                   double ax, double ay, double bx, double by) {
    double u0 = (ax - x0) / res, v0 = (ay - y0) / res;
    double u1 = (bx - x0) / res, v1 = (by - y0) / res;
    double du = u1 - u0, dv = v1 - v0;
    int64_t col = (int64_t)floor(u0), row = (int64_t)floor(v0);
    double t_max_c, t_delta_c, t_max_r, t_delta_r;
    if (du != 0.0) {
        double next_u = du > 0 ? (double)(col + 1) : (double)col;
        t_max_c = (next_u - u0) / du;
        t_delta_c = fabs(1.0 / du);
    } else {
        t_max_c = t_delta_c = INFINITY;
    }
    if (dv != 0.0) {
        double next_v = dv > 0 ? (double)(row + 1) : (double)row;
        t_max_r = (next_v - v0) / dv;
        t_delta_r = fabs(1.0 / dv);
    } else {
        t_max_r = t_delta_r = INFINITY;
    }
    int64_t step_c = du > 0 ? 1 : -1, step_r = dv > 0 ? 1 : -1;
    int64_t end_row = (int64_t)floor(v1), end_col = (int64_t)floor(u1);
    if (blocked(occ, ny, nx, row, col)) return 0.0;
    int64_t n = llabs(end_col - col) + llabs(end_row - row);
    while (n > 0) {
        double t;
        if (fabs(t_max_c - t_max_r) < 1e-9 && col != end_col && row != end_row) {
            t = t_max_c;
            if (t > 1.0 + 1e-9) return -1.0;
            /* exactly through a corner: both side cells are touched */
            if (blocked(occ, ny, nx, row, col + step_c)) return t;
            if (blocked(occ, ny, nx, row + step_r, col)) return t;
            col += step_c;
            row += step_r;
            t_max_c += t_delta_c;
            t_max_r += t_delta_r;
            n -= 2;
        } else if (row == end_row || (col != end_col && t_max_c < t_max_r)) {
            t = t_max_c;
            if (t > 1.0 + 1e-9) return -1.0;
            col += step_c;
            t_max_c += t_delta_c;
            n -= 1;
        } else {
            t = t_max_r;
            if (t > 1.0 + 1e-9) return -1.0;
            row += step_r;
            t_max_r += t_delta_r;
            n -= 1;
        }
        if (blocked(occ, ny, nx, row, col)) return t;
    }
    return -1.0;
}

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
