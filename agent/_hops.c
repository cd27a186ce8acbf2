/* The fewest robots that carry a chain from the base to the goal, at the grid's resolution:
 * a breadth-first search over the centres of the cells a relay may stand on, a hop being at
 * most c_range long with line of sight (the supercover walk of protocol/_supercover.h, the
 * radio's own), the last robot at the goal itself. agent/existence.py is its Python side.
 *
 * Level L holds the cells L hops from the base, but for those too far from the goal for the
 * robots left (a hop covers at most c_range of the straight line). Only level-L cells on the
 * edge of the cells reached so far (with a 4-neighbour a relay may stand on, not yet reached)
 * are expanded: a segment from a cell inside that set to one outside leaves it through an
 * edge cell, nearer and on the same line. An edge cell looks along rays cast to the rim of
 * its range, each as far as its first wall, and takes the cells they cross that it sees
 * centre to centre. With `every` set, every cell of a level looks at every cell in its range:
 * the exhaustive search the tests hold this one to.
 *
 * min_hops(occ, allowed, ny, nx, x0, y0, res, bx, by, gx, gy, c_range, max_hops, every)
 *   -> [(x, y), ...] the relay positions from the base's side to the goal, or None.
 * `occ` and `allowed` are ny * nx bytes, row-major (occ nonzero: occupied; allowed nonzero:
 * a relay may stand there). The GIL is released for the search.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "../protocol/_supercover.h"

typedef struct {
    const char *occ, *allowed;
    int64_t ny, nx;
    double x0, y0, res, range;
    int16_t *level;
    int32_t *parent;
    int32_t *next;
    int64_t n_next;
    int32_t *open; /* per block of BLOCK x BLOCK cells: those a relay may stand on, not reached */
    int64_t nbx;
    int32_t *tried; /* the expansion that last tried a cell: each tries a cell once */
    int16_t *need;  /* robots from a cell to the goal at the least (a hop per c_range), -1: not yet known */
    double *ray_x, *ray_y; /* the unit directions of expand_rays' rays, to the rim of the box of its range */
    int32_t stamp;
    double gx, gy;    /* the goal */
    int64_t budget;   /* robots at most */
} Search;

#define BLOCK 8

static inline double cx(const Search *s, int64_t c) { return s->x0 + ((double)(c % s->nx) + 0.5) * s->res; }
static inline double cy(const Search *s, int64_t c) { return s->y0 + ((double)(c / s->nx) + 0.5) * s->res; }

/* within range, kept a nanometre short of it: Python's hypot may round the other way */
static inline int in_range(const Search *s, double ax, double ay, double bx, double by) {
    double dx = bx - ax, dy = by - ay, d2 = dx * dx + dy * dy, r = s->range - 1e-9;
    if (d2 < r * r * (1.0 - 1e-9)) return 1; /* hypot only where the squares are too close to tell */
    if (d2 > r * r * (1.0 + 1e-9)) return 0;
    return hypot(dx, dy) <= r;
}

static inline int sees(const Search *s, double ax, double ay, double bx, double by) {
    return in_range(s, ax, ay, bx, by) && walk(s->occ, s->ny, s->nx, s->x0, s->y0, s->res, ax, ay, bx, by) < 0.0;
}

/* cell i, not yet reached, where (ax, ay) (the centre of cell `from`, -1: the base) sees it and
 * a robot there can still be part of a chain: it and at least one per c_range of the straight
 * line to the goal are within the budget */
static inline void reach(Search *s, double ax, double ay, int64_t i, int32_t from, int16_t to_level) {
    if (!s->allowed[i] || s->level[i] >= 0) return;
    double x = cx(s, i), y = cy(s, i);
    int64_t need = s->need[i];
    if (need < 0) { /* capped where no budget could take it */
        need = (int64_t)ceil(hypot(s->gx - x, s->gy - y) / s->range - 1e-9);
        if (need > INT16_MAX - 1) need = INT16_MAX - 1;
        s->need[i] = (int16_t)need;
    }
    if (to_level + need > s->budget) return;
    if (!sees(s, ax, ay, x, y)) return;
    s->level[i] = to_level;
    s->parent[i] = from;
    s->next[s->n_next++] = (int32_t)i;
    s->open[(i / s->nx / BLOCK) * s->nbx + (i % s->nx) / BLOCK] -= 1;
}

/* every cell not yet reached that (ax, ay), the position of cell `from` (-1: the base), sees */
static void expand(Search *s, double ax, double ay, int32_t from, int16_t to_level) {
    int64_t h = (int64_t)ceil(s->range / s->res) + 1;
    int64_t r0 = (int64_t)floor((ay - s->y0) / s->res) - h, r1 = r0 + 2 * h;
    int64_t c0 = (int64_t)floor((ax - s->x0) / s->res) - h, c1 = c0 + 2 * h;
    if (r0 < 0) r0 = 0;
    if (c0 < 0) c0 = 0;
    if (r1 >= s->ny) r1 = s->ny - 1;
    if (c1 >= s->nx) c1 = s->nx - 1;
    for (int64_t br = r0 / BLOCK; br <= r1 / BLOCK; br++) {
        for (int64_t bc = c0 / BLOCK; bc <= c1 / BLOCK; bc++) {
            if (s->open[br * s->nbx + bc] == 0) continue; /* every cell of the block reached (or a wall) */
            int64_t ra = br * BLOCK > r0 ? br * BLOCK : r0, rb = br * BLOCK + BLOCK - 1 < r1 ? br * BLOCK + BLOCK - 1 : r1;
            int64_t ca = bc * BLOCK > c0 ? bc * BLOCK : c0, cb = bc * BLOCK + BLOCK - 1 < c1 ? bc * BLOCK + BLOCK - 1 : c1;
            for (int64_t r = ra; r <= rb; r++) {
                for (int64_t c = ca; c <= cb; c++) reach(s, ax, ay, r * s->nx + c, from, to_level);
            }
        }
    }
}

static int64_t rays_half_side(const Search *s) { return (int64_t)ceil(s->range / s->res) + 1; }

/* the directions of the rays to the rim of a box of half side h cells, side by side */
static void ray_directions(int64_t h, double *ray_x, double *ray_y) {
    for (int64_t k = 0; k < 8 * h; k++) {
        int64_t side = k / (2 * h), j = k % (2 * h) - h;
        double dx = side == 0 ? (double)j : side == 1 ? (double)h : side == 2 ? (double)-j : (double)-h;
        double dy = side == 0 ? (double)-h : side == 1 ? (double)j : side == 2 ? (double)h : (double)-j;
        double len = hypot(dx, dy);
        ray_x[k] = dx / len;
        ray_y[k] = dy / len;
    }
}

/* as `expand`, but only the cells on rays cast from (ax, ay) to the box's rim, each as far as
 * its first wall: cells in a wall's shadow cost nothing */
static void expand_rays(Search *s, double ax, double ay, int32_t from, int16_t to_level) {
    int64_t h = rays_half_side(s);
    double step = s->res / 2;
    /* a cell one ray tried, another may cross again: what it sees of the cell is the same (a
     * cell's level changes only when it is reached), so it is tried once */
    int32_t stamp = ++s->stamp;
    const double inv = 1.0 / s->res;
    const int pow2 = frexp(s->res, &(int){0}) == 0.5;
    for (int64_t k = 0; k < 8 * h; k++) {
        double ux = s->ray_x[k], uy = s->ray_y[k];
        double ex = ax + ux * s->range, ey = ay + uy * s->range;
        double t = walk(s->occ, s->ny, s->nx, s->x0, s->y0, s->res, ax, ay, ex, ey);
        double free_len = s->range * (t < 0.0 ? 1.0 : t);
        int64_t last = -1;
        for (double u = step; u <= free_len; u += step) {
            double px = ax + ux * u, py = ay + uy * u;
            /* floor((p - origin) / res) as a conversion: the same for p - origin >= 0, and below
             * that the sample is off the grid; a power-of-two res divides as its inverse does */
            double fc = px - s->x0, fr = py - s->y0;
            if (pow2) {
                fc *= inv;
                fr *= inv;
            } else {
                fc /= s->res;
                fr /= s->res;
            }
            if (!(fc >= 0.0 && fr >= 0.0)) break;
            int64_t col = (int64_t)fc, row = (int64_t)fr;
            if (row >= s->ny || col >= s->nx) break;
            int64_t i = row * s->nx + col;
            if (i == last) continue;
            last = i;
            if (s->tried[i] == stamp) continue;
            s->tried[i] = stamp;
            reach(s, ax, ay, i, from, to_level);
        }
    }
}

static int on_edge(const Search *s, int64_t i, int16_t lv) {
    int64_t r = i / s->nx, c = i % s->nx;
    const int64_t dr[4] = {-1, 1, 0, 0}, dc[4] = {0, 0, -1, 1};
    for (int k = 0; k < 4; k++) {
        int64_t rr = r + dr[k], cc = c + dc[k];
        if (rr < 0 || rr >= s->ny || cc < 0 || cc >= s->nx) continue;
        int64_t j = rr * s->nx + cc;
        if (s->allowed[j] && (s->level[j] < 0 || s->level[j] > lv)) return 1;
    }
    return 0;
}

/* The cell whose robot sees the goal, at the fewest hops (-1: the base does; -2: none). */
static int64_t search(Search *s, double bx, double by, double gx, double gy, int64_t max_hops, int every,
                      int32_t *cur) {
    if (max_hops < 1) return -2;
    if (sees(s, bx, by, gx, gy)) return -1;
    s->n_next = 0;
    expand(s, bx, by, -1, 1);
    for (int16_t lv = 1; lv < max_hops && s->n_next > 0; lv++) {
        int64_t n_cur = s->n_next;
        for (int64_t k = 0; k < n_cur; k++) cur[k] = s->next[k];
        for (int64_t k = 0; k < n_cur; k++) {
            if (sees(s, cx(s, cur[k]), cy(s, cur[k]), gx, gy)) return cur[k];
        }
        if (lv + 1 >= max_hops) break; /* a robot more would be one too many */
        s->n_next = 0;
        for (int64_t k = 0; k < n_cur; k++) {
            int64_t i = cur[k];
            if (every)
                expand(s, cx(s, i), cy(s, i), (int32_t)i, (int16_t)(lv + 1));
            else if (on_edge(s, i, lv))
                expand_rays(s, cx(s, i), cy(s, i), (int32_t)i, (int16_t)(lv + 1));
        }
    }
    return -2;
}

static PyObject *py_min_hops(PyObject *self, PyObject *args) {
    (void)self;
    const char *occ, *allowed;
    Py_ssize_t n_occ, n_allowed;
    long long ny, nx, max_hops;
    double x0, y0, res, bx, by, gx, gy, range;
    int every;
    if (!PyArg_ParseTuple(args, "y#y#LLddddddddLp", &occ, &n_occ, &allowed, &n_allowed, &ny, &nx, &x0, &y0, &res,
                          &bx, &by, &gx, &gy, &range, &max_hops, &every))
        return NULL;
    if (ny <= 0 || nx <= 0 || n_occ != ny * nx || n_allowed != ny * nx) {
        PyErr_SetString(PyExc_ValueError, "min_hops: the cells are not ny * nx bytes");
        return NULL;
    }
    if (ny * nx >= INT32_MAX || max_hops > INT16_MAX - 1) {
        PyErr_SetString(PyExc_ValueError, "min_hops: the grid or the team is too large");
        return NULL;
    }
    if (!(isfinite(x0) && isfinite(y0) && isfinite(res) && res > 0 && isfinite(bx) && isfinite(by) &&
          isfinite(gx) && isfinite(gy) && isfinite(range))) {
        PyErr_SetString(PyExc_ValueError, "min_hops: a coordinate is not finite");
        return NULL;
    }
    int64_t n = ny * nx;
    Search s = {.occ = occ, .allowed = allowed, .ny = ny, .nx = nx, .x0 = x0, .y0 = y0, .res = res,
                .range = range, .nbx = (nx + BLOCK - 1) / BLOCK, .gx = gx, .gy = gy, .budget = max_hops};
    int64_t nby = (ny + BLOCK - 1) / BLOCK;
    s.open = calloc(nby * s.nbx, sizeof(int32_t));
    s.level = malloc(n * sizeof(int16_t));
    s.parent = malloc(n * sizeof(int32_t));
    s.next = malloc(n * sizeof(int32_t));
    int32_t *cur = malloc(n * sizeof(int32_t));
    s.tried = calloc(n, sizeof(int32_t));
    s.need = malloc(n * sizeof(int16_t));
    int64_t n_rays = 8 * rays_half_side(&s);
    s.ray_x = malloc(n_rays * sizeof(double));
    s.ray_y = malloc(n_rays * sizeof(double));
    if (!s.level || !s.parent || !s.next || !cur || !s.open || !s.tried || !s.need || !s.ray_x || !s.ray_y) {
        free(s.level), free(s.parent), free(s.next), free(cur), free(s.open), free(s.tried), free(s.need);
        free(s.ray_x), free(s.ray_y);
        return PyErr_NoMemory();
    }
    int64_t last;
    Py_BEGIN_ALLOW_THREADS
    for (int64_t i = 0; i < n; i++) {
        s.level[i] = -1;
        s.need[i] = -1;
        if (allowed[i]) s.open[(i / nx / BLOCK) * s.nbx + (i % nx) / BLOCK] += 1;
    }
    ray_directions(rays_half_side(&s), s.ray_x, s.ray_y);
    last = search(&s, bx, by, gx, gy, max_hops, every, cur);
    Py_END_ALLOW_THREADS
    PyObject *out = NULL;
    if (last == -2) {
        out = Py_None;
        Py_INCREF(out);
    } else {
        int64_t hops = last < 0 ? 1 : s.level[last] + 1;
        out = PyList_New(hops);
        if (out) {
            PyList_SET_ITEM(out, hops - 1, Py_BuildValue("(dd)", gx, gy));
            int64_t i = last;
            for (int64_t k = hops - 2; k >= 0; k--, i = s.parent[i])
                PyList_SET_ITEM(out, k, Py_BuildValue("(dd)", cx(&s, i), cy(&s, i)));
        }
    }
    free(s.level), free(s.parent), free(s.next), free(cur), free(s.open), free(s.tried), free(s.need);
    free(s.ray_x), free(s.ray_y);
    return out;
}

static PyMethodDef methods[] = {
    {"min_hops", py_min_hops, METH_VARARGS,
     "min_hops(occ, allowed, ny, nx, x0, y0, res, bx, by, gx, gy, c_range, max_hops, every): the relay "
     "positions of a chain of the fewest robots from the base to the goal (the last at the goal), or None."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_hops", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__hops(void) { return PyModule_Create(&module); }
