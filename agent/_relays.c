/* Alg. 1's relay placement along a chain path (agent.chain.relay_goals), compiled: from the
 * base, each next goal is the farthest sample of the path in range and in sight of the last,
 * or the exact point where the path leaves the range disc; the last goal is the path's end.
 * Step for step the Python rule (tests/test_planning.py keeps it as the reference), in the
 * same double arithmetic: numpy's hypot is the C library's, Python's math.hypot is asked for
 * where the rule uses it, and the line of sight is the walk every kernel shares.
 *
 * goals(occ, ny, nx, x0, y0, res, pos, arc, n, c_range, limit, hypot) ->
 *     (status, [(x, y), ...])   status 0: ok, 1: line of sight, 2: not enough agents
 * pos: the path's n samples as 2n doubles (x, y), arc: their n arc lengths (bytes).
 */
#include <Python.h>
#include <math.h>
#include <stdint.h>

#include "../protocol/_supercover.h"

typedef struct {
    const char *occ;
    int64_t ny, nx;
    double x0, y0, res;
    const double *pos, *arc;
    int64_t n;
    double c;
    PyObject *hypot; /* Python's math.hypot */
} Path;

static int sees(const Path *p, double ax, double ay, double bx, double by) {
    return walk(p->occ, p->ny, p->nx, p->x0, p->y0, p->res, ax, ay, bx, by) < 0.0;
}

/* math.hypot(b - a): -1.0 with an exception set on failure */
static double py_distance(const Path *p, double ax, double ay, double bx, double by) {
    PyObject *r = PyObject_CallFunction(p->hypot, "dd", bx - ax, by - ay);
    if (r == NULL) return -1.0;
    double d = PyFloat_AsDouble(r);
    Py_DECREF(r);
    return d;
}

/* _circle_exit: 1 with the point in (*ex, *ey), 0 for none, -1 on error */
static int circle_exit(const Path *p, double ax, double ay, double bx, double by, double cx, double cy,
                       double r, double *ex, double *ey) {
    double dx = bx - ax, dy = by - ay;
    double fx = ax - cx, fy = ay - cy;
    double qa = dx * dx + dy * dy;
    if (qa == 0) return 0;
    double qb = 2 * (fx * dx + fy * dy);
    double qc = fx * fx + fy * fy - r * r;
    double disc = qb * qb - 4 * qa * qc;
    if (disc < 0) return 0;
    double t = (-qb + sqrt(disc)) / (2 * qa);
    if (!(0.0 <= t && t <= 1.0)) return 0;
    for (int i = 0; i < 60; i++) {
        double px = ax + t * dx, py = ay + t * dy;
        double d = py_distance(p, cx, cy, px, py);
        if (d < 0) return -1;
        if (d <= r) {
            *ex = px;
            *ey = py;
            return 1;
        }
        t -= 1e-12 + 1e-9 * t;
    }
    return 0;
}

/* _farthest_visible: 1 with the point and its arc length, 0 for none, -1 on error */
static int farthest_visible(const Path *p, double cx, double cy, double cur_s, double *gx, double *gy,
                            double *gs) {
    const double *pos = p->pos, *arc = p->arc;
    int64_t n = p->n;
    double key = cur_s + 1e-9;
    int64_t lo = 0, hi = n; /* searchsorted, side left: the first arc >= key */
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (arc[mid] < key)
            lo = mid + 1;
        else
            hi = mid;
    }
    int64_t start = lo;
    if (start >= n) return 0;
    int64_t stop = n;
    for (int64_t i = start; i < n; i++) {
        if (hypot(pos[2 * i] - cx, pos[2 * i + 1] - cy) > p->c) {
            stop = i;
            break;
        }
    }
    if (stop == start || !sees(p, cx, cy, pos[2 * start], pos[2 * start + 1])) return 0;
    int64_t ok = start, step = 1;
    while (ok + step < stop && sees(p, cx, cy, pos[2 * (ok + step)], pos[2 * (ok + step) + 1])) {
        ok += step;
        step *= 2;
    }
    hi = ok + step < stop ? ok + step : stop;
    while (hi - ok > 1) {
        int64_t mid = (ok + hi) / 2;
        if (sees(p, cx, cy, pos[2 * mid], pos[2 * mid + 1]))
            ok = mid;
        else
            hi = mid;
    }
    if (ok + 1 == stop && stop < n) {
        double ex, ey;
        int found = circle_exit(p, pos[2 * ok], pos[2 * ok + 1], pos[2 * stop], pos[2 * stop + 1], cx, cy,
                                p->c, &ex, &ey);
        if (found < 0) return -1;
        if (found && sees(p, cx, cy, ex, ey)) {
            double d = py_distance(p, pos[2 * ok], pos[2 * ok + 1], ex, ey);
            if (d < 0) return -1;
            *gx = ex;
            *gy = ey;
            *gs = arc[ok] + d;
            return 1;
        }
    }
    *gx = pos[2 * ok];
    *gy = pos[2 * ok + 1];
    *gs = arc[ok];
    return 1;
}

static int append(PyObject *list, double x, double y) {
    PyObject *pt = Py_BuildValue("(dd)", x, y);
    if (pt == NULL) return -1;
    int r = PyList_Append(list, pt);
    Py_DECREF(pt);
    return r;
}

static PyObject *py_goals(PyObject *self, PyObject *args) {
    Py_buffer occ, pos, arc;
    Path p;
    Py_ssize_t limit;
    if (!PyArg_ParseTuple(args, "y*LLdddy*y*LdnO", &occ, &p.ny, &p.nx, &p.x0, &p.y0, &p.res, &pos, &arc, &p.n,
                          &p.c, &limit, &p.hypot))
        return NULL;
    PyObject *goals = NULL;
    int status = -1;
    if (occ.len < p.ny * p.nx || p.n < 1 || pos.len < (Py_ssize_t)(2 * p.n * sizeof(double)) ||
        arc.len < (Py_ssize_t)(p.n * sizeof(double))) {
        PyErr_SetString(PyExc_ValueError, "buffers shorter than the grid or the path");
        goto done;
    }
    p.occ = occ.buf;
    p.pos = pos.buf;
    p.arc = arc.buf;
    goals = PyList_New(0);
    if (goals == NULL) goto done;
    double cx = p.pos[0], cy = p.pos[1], cur_s = 0.0;
    double ex = p.pos[2 * (p.n - 1)], ey = p.pos[2 * (p.n - 1) + 1];
    for (;;) {
        double d = py_distance(&p, cx, cy, ex, ey);
        if (d < 0 && PyErr_Occurred()) goto done;
        if (d <= p.c && sees(&p, cx, cy, ex, ey)) {
            if (append(goals, ex, ey) < 0) goto done;
            status = 0;
            break;
        }
        double gx, gy, gs;
        int found = farthest_visible(&p, cx, cy, cur_s, &gx, &gy, &gs);
        if (found < 0) goto done;
        if (!found) {
            status = 1;
            break;
        }
        cx = gx, cy = gy, cur_s = gs;
        if (append(goals, gx, gy) < 0) goto done;
        if (PyList_GET_SIZE(goals) >= limit) {
            status = 2;
            break;
        }
    }
done:
    PyBuffer_Release(&occ);
    PyBuffer_Release(&pos);
    PyBuffer_Release(&arc);
    if (status < 0) {
        Py_XDECREF(goals);
        return NULL;
    }
    PyObject *out = Py_BuildValue("(iN)", status, goals);
    return out;
}

static PyMethodDef methods[] = {
    {"goals", py_goals, METH_VARARGS, "Alg. 1's relay goals along a densified chain path."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_relays", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__relays(void) { return PyModule_Create(&module); }
