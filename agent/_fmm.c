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
#include <string.h>

#define FAR 0
#define TRIAL 1
#define KNOWN 2
#define BLOCKED 3
#define SLOTS 64        /* a new value is at most one cell (+ a slot) past the front */
#define SLOT_CELLS 0.1  /* a bucket's width, in cells */

/* The march works on a copy of the grid with a border of PAD blocked cells, so that no
 * neighbour or second neighbour of a free cell is off the copy: no bounds to check. */
#define PAD 2

/* The upwind neighbour of cell i along the axis of stride d: its value, and the
 * second-order one (the next cell on, known and no larger) or inf. */
static inline void axis(const double *t, const uint8_t *state, int64_t i, int64_t d, double *best,
                        double *second) {
    *best = INFINITY;
    *second = INFINITY;
    for (int s = -1; s <= 1; s += 2) {
        int64_t i1 = i + s * d;
        if (state[i1] == KNOWN && t[i1] < *best) {
            *best = t[i1];
            *second = INFINITY;
            int64_t i2 = i1 + s * d;
            if (state[i2] == KNOWN && t[i2] <= *best) *second = t[i2];
        }
    }
}

/* The value of cell i from its known neighbours: the quadratic of |grad T| = 1 with
 * second-order one-sided differences where two known cells line up, first-order ones
 * otherwise, dropping an axis whose neighbour the front has not passed. */
static double update(const double *t, const uint8_t *state, int64_t i, int64_t w, double h) {
    double v[2][2];
    axis(t, state, i, w, &v[0][0], &v[0][1]);
    axis(t, state, i, 1, &v[1][0], &v[1][1]);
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
            double v1 = v[k][0], v2 = v[k][1], wt, m;
            if (v1 == INFINITY) continue;
            if (v2 != INFINITY) {
                wt = 2.25;
                m = (4.0 * v1 - v2) / 3.0;
            } else {
                wt = 1.0;
                m = v1;
            }
            qa += wt;
            qb -= 2.0 * wt * m;
            qc += wt * m * m;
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

/* A slot of the ring: its cells in the order they came, from `next` on. */
typedef struct {
    int32_t *cell;
    Py_ssize_t len, cap, next;
} Slot;

static int push(Slot *slot, int32_t cell) {
    if (slot->len == slot->cap) {
        Py_ssize_t cap = slot->cap ? 2 * slot->cap : 256;
        int32_t *grown = realloc(slot->cell, sizeof(int32_t) * (size_t)cap);
        if (grown == NULL) return -1;
        slot->cell = grown;
        slot->cap = cap;
    }
    slot->cell[slot->len++] = cell;
    return 0;
}

/* The march itself, on plain arrays; 0 on success, -1 when out of memory. */
static int march(const uint8_t *occupied, Py_ssize_t ny, Py_ssize_t nx, const int64_t *seed_rows,
                 const int64_t *seed_cols, const double *seed_values, Py_ssize_t n_seeds, double h,
                 double limit, double *out) {
    const int64_t w = nx + 2 * PAD, n = (ny + 2 * PAD) * w;
    uint8_t *state = malloc((size_t)n);
    double *t = malloc(sizeof(double) * (size_t)n);
    int32_t *bucket = malloc(sizeof(int32_t) * (size_t)n); /* the slot of a cell's last entry */
    Slot ring[SLOTS] = {{0}};
    int rc = -1;
    if (state == NULL || t == NULL || bucket == NULL) goto done;
    memset(state, BLOCKED, (size_t)n);
    for (int64_t i = 0; i < n; i++) t[i] = INFINITY;
    for (Py_ssize_t r = 0; r < ny; r++) {
        const uint8_t *row = occupied + r * nx;
        uint8_t *srow = state + (r + PAD) * w + PAD;
        for (Py_ssize_t c = 0; c < nx; c++) srow[c] = row[c] ? BLOCKED : FAR;
    }
    const double delta = SLOT_CELLS * h;
    int64_t cur = -1;
    Py_ssize_t live = 0;
    for (Py_ssize_t k = 0; k < n_seeds; k++) {
        int64_t cell = (seed_rows[k] + PAD) * w + seed_cols[k] + PAD;
        if (state[cell] != BLOCKED && seed_values[k] < t[cell]) {
            t[cell] = seed_values[k];
            state[cell] = TRIAL;
        }
    }
    for (int64_t i = 0; i < n; i++) { /* seeds enter in cell order, each once */
        if (state[i] == TRIAL) {
            int64_t b = (int64_t)(t[i] / delta);
            if (cur < 0 || b < cur) cur = b;
            bucket[i] = (int32_t)b;
        }
    }
    for (int64_t i = 0; i < n; i++) {
        if (state[i] == TRIAL) {
            if (push(&ring[bucket[i] % SLOTS], (int32_t)i)) goto done;
            live++;
        }
    }
    const int64_t step[4] = {-w, w, -1, 1};
    while (live > 0 && !(cur * delta > limit)) {
        Slot *slot = &ring[cur % SLOTS];
        while (slot->next < slot->len) {
            int32_t cell = slot->cell[slot->next++];
            live--;
            if (state[cell] == KNOWN) continue;
            if (bucket[cell] > cur) continue; /* stale: a newer entry is in its own slot */
            state[cell] = KNOWN;
            for (int k = 0; k < 4; k++) {
                int64_t nb = cell + step[k];
                if (state[nb] == KNOWN || state[nb] == BLOCKED) continue;
                double v = update(t, state, nb, w, h);
                if (v < t[nb]) {
                    t[nb] = v;
                    state[nb] = TRIAL;
                    int64_t b = (int64_t)(v / delta);
                    if (b < cur) b = cur;
                    bucket[nb] = (int32_t)b;
                    if (push(&ring[b % SLOTS], (int32_t)nb)) goto done;
                    live++;
                }
            }
        }
        slot->len = slot->next = 0;
        cur++;
    }
    for (Py_ssize_t r = 0; r < ny; r++) {
        const uint8_t *srow = state + (r + PAD) * w + PAD;
        const double *trow = t + (r + PAD) * w + PAD;
        double *orow = out + r * nx;
        for (Py_ssize_t c = 0; c < nx; c++) orow[c] = srow[c] == KNOWN ? trow[c] : INFINITY;
    }
    rc = 0;
done:
    for (int s = 0; s < SLOTS; s++) free(ring[s].cell);
    free(state);
    free(t);
    free(bucket);
    return rc;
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
