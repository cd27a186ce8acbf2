/* The `skfmm` backend's kernel: scikit-fmm's distance march (`skfmm.distance`, order 2, 2-D,
 * not periodic) ported to C, operation for operation, so that it gives scikit-fmm's values to
 * the last bit (tests/test_fields.py holds it to scikit-fmm on random grids) while it releases
 * the GIL and spends nothing on N-dimensional indexing.
 *
 * What is scikit-fmm's, kept as it is (skfmm/base_marcher.cpp, distance_marcher.cpp,
 * heap.cpp): the frozen set from phi's zero level set, the narrow band in cell order, the
 * binary heap (its sift rules decide the order of ties), points of equal value frozen
 * together, the second-order update with its first-order fall-back, the "jump" update of the
 * second neighbour, the narrow-band stop, and every arithmetic expression in its order. What
 * is not: a neighbour found from the row and column instead of a division per lookup.
 *
 * distance(phi, mask, ny, nx, dx, narrow, out) -> bool. `phi` float64 and `mask` bytes
 * (nonzero: masked), row-major; `out` float64, written: the signed distance where the march
 * froze a cell, DBL_MAX elsewhere (scikit-fmm's marker of a masked result). False where phi
 * has no zero contour (scikit-fmm raises ValueError there).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#define FAR 0
#define NARROW 1
#define FROZEN 2
#define MASK 3

/* ---- the heap: skfmm/heap.cpp ------------------------------------------------------------ */

typedef struct {
    int length, list;
    double *distance;
    int *heap, *address, *back;
} Heap;

static void sift_down(Heap *h, int start, int pos) {
    int item = h->heap[pos];
    while (pos > start) {
        int parent_pos = (pos - 1) >> 1;
        int parent = h->heap[parent_pos];
        if (h->distance[item] < h->distance[parent]) {
            h->heap[pos] = parent;
            h->back[parent] = pos;
            pos = parent_pos;
            continue;
        }
        break;
    }
    h->heap[pos] = item;
    h->back[item] = pos;
}

static void sift_up(Heap *h, int pos) {
    int end = h->length, start = pos, item = h->heap[pos], child = 2 * pos + 1;
    while (child < end) {
        int right = child + 1;
        if (right < end && !(h->distance[h->heap[child]] < h->distance[h->heap[right]])) child = right;
        h->heap[pos] = h->heap[child];
        h->back[h->heap[child]] = pos;
        pos = child;
        child = 2 * pos + 1;
    }
    h->heap[pos] = item;
    sift_down(h, start, pos);
}

static int push(Heap *h, int address, double value) {
    h->heap[h->length] = h->list;
    h->address[h->list] = address;
    h->distance[h->list] = value;
    h->back[h->list] = h->length;
    h->list++;
    h->length++;
    sift_down(h, 0, h->length - 1);
    return h->list - 1;
}

static void pop(Heap *h, int *address, double *value) {
    int loc = h->heap[0];
    *value = h->distance[loc];
    *address = h->address[h->heap[0]];
    h->heap[0] = h->heap[h->length - 1];
    h->back[h->heap[0]] = 0;
    h->length--;
    sift_up(h, 0);
}

static void set(Heap *h, int index, double value) {
    double old = h->distance[index];
    int pos = h->back[index];
    h->distance[index] = value;
    if (value > old) sift_up(h, pos);
    if (h->distance[h->heap[pos]] != value) return;
    sift_down(h, 0, pos);
}

/* ---- the marcher: skfmm/base_marcher.cpp and distance_marcher.cpp --------------------------- */

typedef struct {
    const double *phi;
    int8_t *flag;
    double *distance;
    int ny, nx;
    double dx, idx2; /* the same spacing on both axes: idx2_[dim] = 1 / dx / dx */
    Heap heap;
    int *heapptr;
} Marcher;

/* _getN: the neighbour `dir` steps along axis `dim` (0: rows, 1: columns) of cell i at (r, c),
 * or -1 where it is off the grid or its flag is `flag` */
static inline int neighbour(const Marcher *m, int i, int r, int c, int dim, int dir, int flag) {
    int a;
    if (dim == 0) {
        int nr = r + dir;
        if (nr >= m->ny || nr < 0) return -1;
        a = i + dir * m->nx;
    } else {
        int nc = c + dir;
        if (nc >= m->nx || nc < 0) return -1;
        a = i + dir;
    }
    if (m->flag[a] == flag) return -1;
    return a;
}

/* solveQuadratic: 0 where the discriminant is negative (scikit-fmm throws), with the root */
static inline int solve_quadratic(const Marcher *m, int i, double a, double b, double c, double *root) {
    c -= 1;
    double det = pow(b, 2) - 4 * a * c;
    if (det >= 0) {
        if (m->phi[i] > DBL_EPSILON)
            *root = (-b + sqrt(det)) / 2.0 / a;
        else
            *root = (-b - sqrt(det)) / 2.0 / a;
        return 1;
    }
    return 0;
}

static double update_order_one(const Marcher *m, int i, int r, int col) {
    double a = 0, b = 0, c = 0;
    for (int dim = 0; dim < 2; dim++) {
        double value = DBL_MAX;
        for (int j = -1; j < 2; j += 2) {
            int n = neighbour(m, i, r, col, dim, j, MASK);
            if (n != -1 && m->flag[n] == FROZEN) {
                if (fabs(m->distance[n]) < fabs(value)) value = m->distance[n];
            }
        }
        if (value < DBL_MAX) {
            a += m->idx2;
            b -= m->idx2 * 2 * value;
            c += m->idx2 * pow(value, 2);
        }
    }
    double root;
    if (solve_quadratic(m, i, a, b, c, &root)) return root;
    return -b / (2.0 * a);
}

static const double AA = 9.0 / 4.0;
static const double ONE_THIRD = 1.0 / 3.0;

/* the update of cell i, at row r and column col */
static double update_order_two(const Marcher *m, int i, int r, int col) {
    double a = 0, b = 0, c = 0;
    for (int dim = 0; dim < 2; dim++) {
        double value1 = DBL_MAX, value2 = DBL_MAX;
        for (int j = -1; j < 2; j += 2) {
            int n = neighbour(m, i, r, col, dim, j, MASK);
            if (n != -1 && m->flag[n] == FROZEN) {
                if (fabs(m->distance[n]) < fabs(value1)) {
                    value1 = m->distance[n];
                    int n2 = neighbour(m, i, r, col, dim, j * 2, MASK);
                    if (n2 != -1 && m->flag[n2] == FROZEN &&
                        ((m->distance[n2] <= value1 && value1 >= 0) || (m->distance[n2] >= value1 && value1 <= 0)))
                        value2 = m->distance[n2];
                }
            }
        }
        if (value2 < DBL_MAX) {
            double tp = ONE_THIRD * (4 * value1 - value2);
            a += m->idx2 * AA;
            b -= m->idx2 * 2 * AA * tp;
            c += m->idx2 * AA * pow(tp, 2);
        } else if (value1 < DBL_MAX) {
            a += m->idx2;
            b -= m->idx2 * 2 * value1;
            c += m->idx2 * pow(value1, 2);
        }
    }
    double root;
    if (solve_quadratic(m, i, a, b, c, &root)) return root;
    return update_order_one(m, i, r, col);
}

static void initialize_frozen(Marcher *m) {
    int size = m->ny * m->nx;
    for (int i = 0; i < size; i++) {
        if (m->flag[i] != MASK && m->phi[i] == 0.0) {
            m->flag[i] = FROZEN;
            m->distance[i] = 0.0;
        }
    }
    for (int i = 0; i < size; i++) {
        if (m->flag[i] != FAR) continue;
        int r = i / m->nx, col = i - r * m->nx;
        double ld[2];
        int borders = 0;
        for (int dim = 0; dim < 2; dim++) {
            ld[dim] = 0;
            for (int j = -1; j < 2; j += 2) {
                int n = neighbour(m, i, r, col, dim, j, MASK);
                if (n != -1 && m->phi[i] * m->phi[n] < 0) {
                    borders = 1;
                    double d = m->dx * m->phi[i] / (m->phi[i] - m->phi[n]);
                    if (ld[dim] == 0 || ld[dim] > d) ld[dim] = d;
                }
            }
        }
        if (borders) {
            double dsum = 0;
            for (int dim = 0; dim < 2; dim++)
                if (ld[dim] > 0) dsum += 1 / ld[dim] / ld[dim];
            if (m->phi[i] < 0)
                m->distance[i] = -sqrt(1 / dsum);
            else
                m->distance[i] = sqrt(1 / dsum);
            m->flag[i] = FROZEN;
        }
    }
}

static void initialize_narrow(Marcher *m) {
    int size = m->ny * m->nx;
    for (int i = 0; i < size; i++) {
        if (m->flag[i] != FAR) continue;
        int r = i / m->nx, col = i - r * m->nx;
        for (int dim = 0; dim < 2; dim++) {
            for (int j = -1; j < 2; j += 2) {
                int n = neighbour(m, i, r, col, dim, j, MASK);
                if (n != -1 && m->flag[n] == FROZEN && m->flag[i] == FAR) {
                    m->flag[i] = NARROW;
                    double d = update_order_two(m, i, r, col);
                    m->distance[i] = d;
                    m->heapptr[i] = push(&m->heap, i, fabs(d));
                }
            }
        }
    }
}

/* 0: done; 2: no frozen point (no zero contour) */
static int solve(Marcher *m, double narrow, int *to_freeze) {
    int size = m->ny * m->nx, frozen = 0;
    for (int i = 0; i < size; i++)
        if (m->flag[i] == FROZEN) frozen++;
    if (!frozen) return 2;
    Heap *h = &m->heap;
    while (h->length > 0) {
        int n_freeze = 0, addr = 0;
        double value = 0;
        pop(h, &addr, &value);
        if (narrow != 0 && fabs(value) > narrow) break;
        m->flag[addr] = FROZEN;
        to_freeze[n_freeze++] = addr;
        while (h->length > 0 && value == h->distance[h->heap[0]]) {
            int l_addr = 0;
            double l_value = 0;
            pop(h, &l_addr, &l_value);
            m->flag[l_addr] = FROZEN;
            to_freeze[n_freeze++] = l_addr;
        }
        for (int k = 0; k < n_freeze; k++) {
            int a = to_freeze[k];
            int r = a / m->nx, col = a - r * m->nx;
            for (int dim = 0; dim < 2; dim++) {
                for (int j = -1; j < 2; j += 2) {
                    int n = neighbour(m, a, r, col, dim, j, FROZEN);
                    int nr = dim == 0 ? r + j : r, nc = dim == 0 ? col : col + j;
                    if (n != -1 && m->flag[n] != FROZEN) {
                        if (m->flag[n] == NARROW) {
                            double d = update_order_two(m, n, nr, nc);
                            if (d) {
                                set(h, m->heapptr[n], fabs(d));
                                m->distance[n] = d;
                            }
                        } else if (m->flag[n] == FAR) {
                            double d = update_order_two(m, n, nr, nc);
                            if (d) {
                                m->distance[n] = d;
                                m->flag[n] = NARROW;
                                m->heapptr[n] = push(h, n, fabs(d));
                            }
                        }
                    }
                    /* the far point of the second-order stencil, over a frozen one */
                    int local = neighbour(m, a, r, col, dim, j, MASK);
                    if (local != -1 && m->flag[local] == FROZEN) {
                        int n2 = neighbour(m, a, r, col, dim, j * 2, FROZEN);
                        if (n2 != -1 && m->flag[n2] == NARROW) {
                            double d = update_order_two(m, n2, dim == 0 ? r + 2 * j : r, dim == 0 ? col : col + 2 * j);
                            if (d) {
                                set(h, m->heapptr[n2], fabs(d));
                                m->distance[n2] = d;
                            }
                        }
                    }
                }
            }
        }
    }
    for (int i = 0; i < size; i++)
        if (m->flag[i] != FROZEN) m->distance[i] = DBL_MAX;
    return 0;
}

/* 0: done, 2: no zero contour, -1: out of memory */
static int distance(const double *phi, const uint8_t *mask, int ny, int nx, double dx, double narrow, double *out) {
    int size = ny * nx, rc = -1;
    Marcher m = {.phi = phi, .distance = out, .ny = ny, .nx = nx, .dx = dx, .idx2 = 1 / dx / dx};
    m.flag = malloc((size_t)size);
    m.heapptr = malloc(sizeof(int) * (size_t)size);
    int *to_freeze = malloc(sizeof(int) * (size_t)size);
    if (!m.flag || !m.heapptr || !to_freeze) goto done;
    for (int i = 0; i < size; i++) {
        m.flag[i] = mask[i] ? MASK : FAR;
        out[i] = 0.0;
    }
    initialize_frozen(&m);
    int far = 0;
    for (int i = 0; i < size; i++)
        if (m.flag[i] == FAR) far++;
    int cap = far > 0 ? far : 1;
    m.heap.distance = malloc(sizeof(double) * (size_t)cap);
    m.heap.heap = malloc(sizeof(int) * (size_t)cap);
    m.heap.address = malloc(sizeof(int) * (size_t)cap);
    m.heap.back = malloc(sizeof(int) * (size_t)cap);
    if (m.heap.distance && m.heap.heap && m.heap.address && m.heap.back) {
        initialize_narrow(&m);
        rc = solve(&m, narrow, to_freeze);
    }
    free(m.heap.distance);
    free(m.heap.heap);
    free(m.heap.address);
    free(m.heap.back);
done:
    free(m.flag);
    free(m.heapptr);
    free(to_freeze);
    return rc;
}

static PyObject *py_distance(PyObject *self, PyObject *args) {
    Py_buffer phi, mask, out;
    Py_ssize_t ny, nx;
    double dx, narrow;
    if (!PyArg_ParseTuple(args, "y*y*nnddw*", &phi, &mask, &ny, &nx, &dx, &narrow, &out)) return NULL;
    PyObject *result = NULL;
    Py_ssize_t size = ny * nx;
    if (ny <= 0 || nx <= 0 || size > INT32_MAX / 2) {
        PyErr_SetString(PyExc_ValueError, "grid shape out of range");
    } else if (phi.len != size * (Py_ssize_t)sizeof(double) || mask.len != size ||
               out.len != size * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "phi, mask and out must hold ny * nx cells");
    } else if (!(dx > 0) || !(narrow >= 0)) {
        PyErr_SetString(PyExc_ValueError, "dx must be positive and narrow non-negative");
    } else {
        int rc;
        Py_BEGIN_ALLOW_THREADS
        rc = distance(phi.buf, mask.buf, (int)ny, (int)nx, dx, narrow, out.buf);
        Py_END_ALLOW_THREADS
        if (rc == -1)
            PyErr_NoMemory();
        else
            result = PyBool_FromLong(rc == 0);
    }
    PyBuffer_Release(&phi);
    PyBuffer_Release(&mask);
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"distance", py_distance, METH_VARARGS,
     "distance(phi, mask, ny, nx, dx, narrow, out) -> bool: skfmm.distance(MaskedArray(phi, mask), dx, "
     "narrow=narrow) into `out` (float64), DBL_MAX where it would be masked; False where phi has no "
     "zero contour."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_skfmm", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__skfmm(void) { return PyModule_Create(&module); }
