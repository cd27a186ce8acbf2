/* The supercover walk of protocol.geometry.supercover, step for step and in the same double
 * arithmetic, stopping at the first occupied or off-grid cell: the one line of sight every
 * compiled kernel uses (protocol/_los.c for Python, agent/_hops.c for the chain search).
 *
 * walk(occ, ny, nx, x0, y0, res, ax, ay, bx, by): the fraction of a->b at which the segment
 * first enters an occupied or off-grid cell, or -1.0 for none; `occ` is the grid's cells
 * row-major (nonzero = occupied).
 */
#ifndef RELINK_SUPERCOVER_H
#define RELINK_SUPERCOVER_H

#include <math.h>
#include <stdint.h>
#include <stdlib.h>

static inline int blocked(const char *occ, int64_t ny, int64_t nx, int64_t row, int64_t col) {
    return !(row >= 0 && row < ny && col >= 0 && col < nx) || occ[row * nx + col];
}

/* floor(v) as an integer, without a call into libm: exact for |v| < 2^63 */
static inline int64_t floor_int(double v) {
    int64_t i = (int64_t)v;
    return i - (v < (double)i);
}

static inline double walk(const char *occ, int64_t ny, int64_t nx, double x0, double y0, double res,
                   double ax, double ay, double bx, double by) {
    double u0 = (ax - x0) / res, v0 = (ay - y0) / res;
    double u1 = (bx - x0) / res, v1 = (by - y0) / res;
    double du = u1 - u0, dv = v1 - v0;
    int64_t col = floor_int(u0), row = floor_int(v0);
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
    int64_t end_row = floor_int(v1), end_col = floor_int(u1);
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

#endif
