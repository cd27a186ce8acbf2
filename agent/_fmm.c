/* The `fast` distance-field backend's kernel: a second-order fast marching method on a bucket
 * queue, as a CPython extension (agent.marcher wraps it).
 *
 * Compiled ahead of time by `pip install`, so an agent process neither compiles nor loads a
 * JIT: importing it costs a shared object of a few kB. The march runs with the GIL released,
 * so the fields of one plan march in parallel on threads.
 *
 * The front is a bucket queue (Yatziv, Bartesaghi and Sapiro 2006): cells binned by value in
 * slots of SLOT_CELLS cells, first in first out within a slot, in a ring of SLOTS. Cells enter
 * in a fixed order (seeds in cell order, then as they are reached), so every value is a
 * function of the map and the seeds alone, the same on every call and every thread; a march
 * stopped at a distance gives exactly the values the whole march gives the cells it accepted.
 *
 * Arrays cross as buffers (no numpy headers needed to build): the occupancy as bytes (nonzero
 * = occupied), row-major, and the output, float64, which the caller allocates.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#define FAR 0
#define TRIAL 1
#define KNOWN 2
#define BLOCKED 3
#define SLOTS 64        /* a new value is at most one cell (+ a slot) past the front */
#define SLOT_CELLS 0.1  /* a bucket's width, in cells */

/* The upwind neighbour of (r, c) along one axis: its value, and the second-order one or inf. */
static void axis(const double *t, const uint8_t *state, Py_ssize_t r, Py_ssize_t c, int dr, int dc,
                 Py_ssize_t ny, Py_ssize_t nx, double *best, double *second) {
    *best = INFINITY;
    *second = INFINITY;
    for (int s = -1; s <= 1; s += 2) {
        Py_ssize_t r1 = r + s * dr, c1 = c + s * dc;
        if (r1 >= 0 && r1 < ny && c1 >= 0 && c1 < nx && state[r1 * nx + c1] == KNOWN &&
            t[r1 * nx + c1] < *best) {
            *best = t[r1 * nx + c1];
            *second = INFINITY;
            Py_ssize_t r2 = r1 + s * dr, c2 = c1 + s * dc;
            if (r2 >= 0 && r2 < ny && c2 >= 0 && c2 < nx && state[r2 * nx + c2] == KNOWN &&
                t[r2 * nx + c2] <= *best)
                *second = t[r2 * nx + c2];
        }
    }
}

/* The value of (r, c) from its known neighbours: the quadratic of |grad T| = 1 with
 * second-order one-sided differences where two known cells line up, first-order ones
 * otherwise, dropping an axis whose neighbour the front has not passed. */
static double update(const double *t, const uint8_t *state, Py_ssize_t r, Py_ssize_t c,
                     Py_ssize_t ny, Py_ssize_t nx, double h) {
    double v[2][2];
    axis(t, state, r, c, 1, 0, ny, nx, &v[0][0], &v[0][1]);
    axis(t, state, r, c, 0, 1, ny, nx, &v[1][0], &v[1][1]);
    if (v[1][0] < v[0][0]) { /* the smaller axis first */
        double b1 = v[0][0], b2 = v[0][1];
        v[0][0] = v[1][0];
        v[0][1] = v[1][1];
        v[1][0] = b1;
        v[1][1] = b2;
    }
    for (int axes = 2; axes >= 1; axes--) { /* both axes, then the smaller alone */
        double qa = 0.0, qb = 0.0, qc = -h * h;
        for (int k = 0; k < axes; k++) {
            double v1 = v[k][0], v2 = v[k][1], w, m;
            if (v1 == INFINITY) continue;
            if (v2 != INFINITY) {
                w = 2.25;
                m = (4.0 * v1 - v2) / 3.0;
            } else {
                w = 1.0;
                m = v1;
            }
            qa += w;
            qb -= 2.0 * w * m;
            qc += w * m * m;
        }
        if (qa == 0.0) return INFINITY;
        double disc = qb * qb - 4.0 * qa * qc;
        if (disc >= 0.0) {
            double value = (-qb + sqrt(disc)) / (2.0 * qa);
            if (axes == 1 || value >= v[1][0]) return value;
        }
    }
    return v[0][0] + h;
}

typedef struct {
    int64_t *cell, *next;
    int64_t head[SLOTS], tail[SLOTS];
    Py_ssize_t used;
} Queue;

static void push(Queue *q, int64_t slot, int64_t cell) {
    Py_ssize_t e = q->used++;
    q->cell[e] = cell;
    q->next[e] = -1;
    if (q->head[slot] < 0)
        q->head[slot] = e;
    else
        q->next[q->tail[slot]] = e;
    q->tail[slot] = e;
}

/* The march itself, on plain arrays; 0 on success, -1 when out of memory. */
static int march(const uint8_t *occupied, Py_ssize_t ny, Py_ssize_t nx, const int64_t *seed_rows,
                 const int64_t *seed_cols, const double *seed_values, Py_ssize_t n_seeds, double h,
                 double limit, double *t) {
    Py_ssize_t n = ny * nx;
    uint8_t *state = malloc((size_t)n);
    Queue q;
    Py_ssize_t cap = 4 * n + n_seeds + 16; /* each cell enters at most once per neighbour */
    q.cell = malloc(sizeof(int64_t) * (size_t)cap);
    q.next = malloc(sizeof(int64_t) * (size_t)cap);
    if (state == NULL || q.cell == NULL || q.next == NULL) {
        free(state);
        free(q.cell);
        free(q.next);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        t[i] = INFINITY;
        state[i] = occupied[i] ? BLOCKED : FAR;
    }
    for (int s = 0; s < SLOTS; s++) q.head[s] = q.tail[s] = -1;
    q.used = 0;
    const double delta = SLOT_CELLS * h;
    int64_t cur = -1;
    Py_ssize_t live = 0;
    for (Py_ssize_t i = 0; i < n_seeds; i++) {
        int64_t cell = seed_rows[i] * nx + seed_cols[i];
        if (state[cell] != BLOCKED && seed_values[i] < t[cell]) {
            t[cell] = seed_values[i];
            state[cell] = TRIAL;
        }
    }
    for (Py_ssize_t i = 0; i < n; i++) { /* seeds enter in cell order, each once */
        if (state[i] == TRIAL) {
            int64_t b = (int64_t)(t[i] / delta);
            if (cur < 0 || b < cur) cur = b;
        }
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        if (state[i] == TRIAL) {
            push(&q, ((int64_t)(t[i] / delta)) % SLOTS, i);
            live++;
        }
    }
    static const int dr[4] = {-1, 1, 0, 0}, dc[4] = {0, 0, -1, 1};
    while (live > 0 && !(cur * delta > limit)) {
        int64_t slot = cur % SLOTS;
        while (q.head[slot] >= 0) {
            int64_t e = q.head[slot];
            q.head[slot] = q.next[e];
            if (q.head[slot] < 0) q.tail[slot] = -1;
            live--;
            int64_t cell = q.cell[e];
            if (state[cell] == KNOWN) continue;
            if ((int64_t)(t[cell] / delta) > cur) continue; /* stale: a newer entry is in its own slot */
            state[cell] = KNOWN;
            Py_ssize_t r = cell / nx, c = cell % nx;
            for (int k = 0; k < 4; k++) {
                Py_ssize_t r1 = r + dr[k], c1 = c + dc[k];
                if (r1 < 0 || r1 >= ny || c1 < 0 || c1 >= nx) continue;
                int64_t nb = r1 * nx + c1;
                if (state[nb] == KNOWN || state[nb] == BLOCKED) continue;
                double v = update(t, state, r1, c1, ny, nx, h);
                if (v < t[nb]) {
                    t[nb] = v;
                    state[nb] = TRIAL;
                    int64_t b = (int64_t)(v / delta);
                    push(&q, (b > cur ? b : cur) % SLOTS, nb);
                    live++;
                }
            }
        }
        cur++;
    }
    for (Py_ssize_t i = 0; i < n; i++)
        if (state[i] != KNOWN) t[i] = INFINITY;
    free(state);
    free(q.cell);
    free(q.next);
    return 0;
}

static int need(Py_buffer *b, Py_ssize_t bytes, const char *what) {
    if (b->len != bytes) {
        PyErr_Format(PyExc_ValueError, "%s: %zd bytes given, %zd expected", what, b->len, bytes);
        return -1;
    }
    return 0;
}

static PyObject *py_march(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer occ, rows, cols, values, out;
    Py_ssize_t ny, nx;
    double h, limit;
    if (!PyArg_ParseTuple(args, "y*nny*y*y*ddw*", &occ, &ny, &nx, &rows, &cols, &values, &h, &limit,
                          &out))
        return NULL;
    PyObject *result = NULL;
    Py_ssize_t n_seeds = values.len / (Py_ssize_t)sizeof(double);
    if (ny < 1 || nx < 1) {
        PyErr_SetString(PyExc_ValueError, "the grid has no cells");
        goto done;
    }
    if (need(&occ, ny * nx, "occupied") || need(&rows, n_seeds * 8, "seed rows") ||
        need(&cols, n_seeds * 8, "seed columns") || need(&out, ny * nx * 8, "out"))
        goto done;
    const int64_t *r = rows.buf, *c = cols.buf;
    for (Py_ssize_t i = 0; i < n_seeds; i++) {
        if (r[i] < 0 || r[i] >= ny || c[i] < 0 || c[i] >= nx) {
            PyErr_Format(PyExc_ValueError, "seed %zd at cell (%lld, %lld) is off the grid", i,
                         (long long)r[i], (long long)c[i]);
            goto done;
        }
    }
    int rc;
    Py_BEGIN_ALLOW_THREADS
    rc = march(occ.buf, ny, nx, r, c, values.buf, n_seeds, h, limit, out.buf);
    Py_END_ALLOW_THREADS
    if (rc != 0) {
        PyErr_NoMemory();
        goto done;
    }
    result = Py_None;
    Py_INCREF(result);
done:
    PyBuffer_Release(&occ);
    PyBuffer_Release(&rows);
    PyBuffer_Release(&cols);
    PyBuffer_Release(&values);
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"march", py_march, METH_VARARGS,
     "march(occupied, ny, nx, seed_rows, seed_cols, seed_values, h, limit, out): distances from "
     "the seed cells into `out` (float64, ny * nx), inf where the front does not reach by `limit`."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fmm", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__fmm(void) { return PyModule_Create(&module); }
