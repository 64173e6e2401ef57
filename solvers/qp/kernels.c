/* Sequential-QP family: the per-iteration model of solvers/qp/sqp.py, in C (see solvers/qp/kernels.py).
 *
 * Three kernels, each the twin of numpy code in solvers/qp/sqp.py (same formulas, same order of
 * operations where numpy's is fixed; sums of two terms as a + b):
 *   qp_point  - segment geometry, exact l-inf violation and eq. 31 cost at the waypoints W;
 *   qp_model  - gradient g and PSD Hessian B of the cost model (QPCompiled._model);
 *   qp_rows   - the linearised rows G z <= h (step, gauge, clearance) of one QP;
 *   qp_prepare - qp_model (when asked), qp_rows, the variable bounds and DAQP's scaled arrays of one
 *                QP (QPCompiled._generic_step's model, rows, _step_bounds and _daqp_solve's scaling);
 *   qp_after  - DAQP's answer checked against the rows and bounds, unscaled, and the step's model
 *                decrease, model violation, step length, carried multipliers and next iterate.
 * Arrays are C-contiguous float64 unless said; shapes in the comments (k segments, m circles,
 * ne polygon edges). The spline is the cubic B-spline of formulations.field.SplineField.
 */
#include <math.h>
#include <string.h>

typedef struct {
    const double *lower;  /* (2,) clamp rectangle, lower corner (m) */
    const double *upper;  /* (2,) upper corner (m) */
    const double *bx;     /* (nbx,) breakpoints along x */
    const double *by;     /* (nby,) breakpoints along y */
    const double *Mx;     /* (nbx-1, 4, 12) powers -> bases and their 1st, 2nd derivatives */
    const double *My;     /* (nby-1, 4, 12) */
    const double *coef;   /* (nxc, nyc) spline coefficients */
    int nbx, nby, nyc;
} spline_t;

/* index i of the interval with b[i] <= x < b[i+1] (searchsorted right - 1), clipped to [0, nb-2] */
static int interval(const double *b, int nb, double x) {
    int lo = 0, hi = nb; /* first index with b[idx] > x, in [0, nb] */
    while (lo < hi) {
        int mid = (lo + hi) >> 1;
        if (b[mid] <= x) lo = mid + 1; else hi = mid;
    }
    int i = lo - 1;
    if (i < 0) i = 0;
    if (i > nb - 2) i = nb - 2;
    return i;
}

/* D[a][b] = d^a/dx^a d^b/dy^b of the spline at p for a, b <= order (order <= 2); inside[2] */
static void spline_eval(const spline_t *s, const double *p, int order, double D[3][3], int inside[2]) {
    double q[2];
    for (int a = 0; a < 2; ++a) {
        double v = p[a] > s->lower[a] ? p[a] : s->lower[a];
        q[a] = v < s->upper[a] ? v : s->upper[a];
        inside[a] = (p[a] >= s->lower[a]) && (p[a] <= s->upper[a]);
    }
    int ix = interval(s->bx, s->nbx, q[0]);
    int iy = interval(s->by, s->nby, q[1]);
    double dx = q[0] - s->bx[ix], dy = q[1] - s->by[iy];
    double vx[4] = {1.0, dx, dx * dx, dx * dx * dx};
    double vy[4] = {1.0, dy, dy * dy, dy * dy * dy};
    double Bx[3][4], By[3][4];
    const double *Mx = s->Mx + (long)ix * 48, *My = s->My + (long)iy * 48;
    for (int o = 0; o <= order; ++o)
        for (int c = 0; c < 4; ++c) {
            double ax = 0.0, ay = 0.0;
            for (int pw = 0; pw < 4; ++pw) {
                ax += vx[pw] * Mx[pw * 12 + 4 * o + c];
                ay += vy[pw] * My[pw * 12 + 4 * o + c];
            }
            Bx[o][c] = ax;
            By[o][c] = ay;
        }
    const double *C = s->coef + (long)ix * s->nyc + iy;
    for (int a = 0; a <= order; ++a) {
        double T[4]; /* (Bx[a] C)[j] */
        for (int j = 0; j < 4; ++j) {
            double t = 0.0;
            for (int i = 0; i < 4; ++i) t += Bx[a][i] * C[(long)i * s->nyc + j];
            T[j] = t;
        }
        for (int b = 0; b <= order; ++b) {
            double t = 0.0;
            for (int j = 0; j < 4; ++j) t += T[j] * By[b][j];
            D[a][b] = t;
        }
    }
}

/* Geometry at W (k+1, 2): D (k, 2), ell (k), E (k, m, 2) closest point minus centre, dist (k, m);
 * *f = eq. 31 cost; returns the exact l-inf violation max(step, length, clearance, 0). */
double qp_point(int k, int m, const double *W, const double *goal, double beta, double goal_eps,
                const spline_t *sp, const double *O, const double *R, double S, double L,
                double *D, double *ell, double *E, double *dist, double *f) {
    double lmax = -INFINITY, lsum = 0.0, vclr = -INFINITY;
    for (int s = 0; s < k; ++s) {
        double d0 = W[2 * s + 2] - W[2 * s], d1 = W[2 * s + 3] - W[2 * s + 1];
        D[2 * s] = d0;
        D[2 * s + 1] = d1;
        double l2 = d0 * d0 + d1 * d1;
        double l = sqrt(l2);
        ell[s] = l;
        if (l > lmax) lmax = l;
        lsum += l;
        double den = l2 > 1e-300 ? l2 : 1e-300;
        for (int j = 0; j < m; ++j) {
            double r0 = O[2 * j] - W[2 * s], r1 = O[2 * j + 1] - W[2 * s + 1];
            double t = (r0 * d0 + r1 * d1) / den;
            t = t > 0.0 ? t : 0.0;
            t = t < 1.0 ? t : 1.0;
            double e0 = t * d0 - r0, e1 = t * d1 - r1;
            long i = (long)s * m + j;
            E[2 * i] = e0;
            E[2 * i + 1] = e1;
            double dd = sqrt(e0 * e0 + e1 * e1);
            dist[i] = dd;
            if (R[j] - dd > vclr) vclr = R[j] - dd;
        }
    }
    double V = 0.0;
    if (lmax - S > V) V = lmax - S;
    if (lsum - L > V) V = lsum - L;
    if (vclr > V) V = vclr;
    double gd = 0.0, pd = 0.0, eps2 = goal_eps * goal_eps;
    for (int i = 0; i <= k; ++i) {
        double x0 = W[2 * i] - goal[0], x1 = W[2 * i + 1] - goal[1];
        gd += sqrt(x0 * x0 + x1 * x1 + eps2) - goal_eps;
        if (beta != 0.0) {
            double Dv[3][3];
            int in[2];
            spline_eval(sp, W + 2 * i, 0, Dv, in);
            pd += Dv[0][0];
        }
    }
    *f = gd + beta * pd;
    return V;
}

/* Cost model at W: g (2k) and B (2k, 2k), as QPCompiled._model. lam (k+1): step multipliers and
 * the length multiplier of the previous QP. */
void qp_model(int k, const double *W, const double *D, const double *ell, const double *goal,
              double beta, double goal_eps, const spline_t *sp, const double *lam, double ridge,
              double *g, double *B) {
    int n2 = 2 * k;
    memset(B, 0, sizeof(double) * (size_t)n2 * n2);
    double lam_len = lam[k] > 0.0 ? lam[k] : 0.0;
    int any_lam = 0;
    for (int s = 0; s < k; ++s)
        if ((lam[s] > 0.0 ? lam[s] : 0.0) + lam_len > 0.0) any_lam = 1;
    double K[2][2];
    for (int v = 0; v < k; ++v) { /* free waypoint v is W[v + 1], the end of segment v */
        const double *w = W + 2 * (v + 1);
        double G0 = w[0] - goal[0], G1 = w[1] - goal[1];
        double r = sqrt((G0 * G0 + G1 * G1) + goal_eps * goal_eps);
        double u0 = G0 / r, u1 = G1 / r;
        double Dv[3][3];
        int in[2];
        spline_eval(sp, w, 2, Dv, in);
        double ix = in[0] ? 1.0 : 0.0, iy = in[1] ? 1.0 : 0.0;
        g[2 * v] = u0 + beta * (Dv[1][0] * ix);
        g[2 * v + 1] = u1 + beta * (Dv[0][1] * iy);
        double rr = r > 1e-3 ? r : 1e-3;
        double H[2][2] = {{(1.0 - u0 * u0) / rr, (0.0 - u0 * u1) / rr},
                          {(0.0 - u1 * u0) / rr, (1.0 - u1 * u1) / rr}};
        if (beta > 0) {
            double hxy = Dv[1][1] * ix * iy;
            double Hd[2][2] = {{beta * (Dv[2][0] * ix), beta * hxy}, {beta * hxy, beta * (Dv[0][2] * iy)}};
            double a = Hd[0][0] - Hd[1][1];
            double lo = 0.5 * (Hd[0][0] + Hd[1][1]) - sqrt(0.25 * (a * a) + Hd[0][1] * Hd[0][1]);
            if (lo < 0) { /* project onto the PSD cone (closed form) */
                double hi = Hd[0][0] + Hd[1][1] - lo;
                double gap = hi - lo;
                double wgt = (hi > 0 && gap > 0) ? (hi > 0.0 ? hi : 0.0) / gap : 0.0;
                Hd[0][0] = (Hd[0][0] - lo) * wgt;
                Hd[0][1] = (Hd[0][1] - 0.0 * lo) * wgt;
                Hd[1][0] = (Hd[1][0] - 0.0 * lo) * wgt;
                Hd[1][1] = (Hd[1][1] - lo) * wgt;
            }
            for (int a2 = 0; a2 < 2; ++a2)
                for (int b2 = 0; b2 < 2; ++b2) H[a2][b2] = H[a2][b2] + Hd[a2][b2];
        }
        if (any_lam) {
            /* K of segment v (ends at this waypoint) and of segment v + 1 (starts here) */
            for (int pass = 0; pass < 2; ++pass) {
                int s = v + pass;
                if (s >= k) break;
                double ls = (lam[s] > 0.0 ? lam[s] : 0.0) + lam_len;
                double ellc = ell[s] > 1e-3 ? ell[s] : 1e-3;
                double U0 = D[2 * s] / ellc, U1 = D[2 * s + 1] / ellc;
                K[0][0] = ls * (1.0 - U0 * U0) / ellc;
                K[0][1] = ls * (0.0 - U0 * U1) / ellc;
                K[1][0] = ls * (0.0 - U1 * U0) / ellc;
                K[1][1] = ls * (1.0 - U1 * U1) / ellc;
                for (int a2 = 0; a2 < 2; ++a2)
                    for (int b2 = 0; b2 < 2; ++b2) H[a2][b2] = H[a2][b2] + K[a2][b2];
                if (pass == 1) { /* off-diagonal blocks (v, v+1) and (v+1, v): -K of segment v+1 */
                    for (int a2 = 0; a2 < 2; ++a2)
                        for (int b2 = 0; b2 < 2; ++b2) {
                            B[(long)(2 * v + a2) * n2 + 2 * (v + 1) + b2] = -K[a2][b2];
                            B[(long)(2 * (v + 1) + a2) * n2 + 2 * v + b2] = -K[a2][b2];
                        }
                }
            }
        }
        for (int a2 = 0; a2 < 2; ++a2)
            for (int b2 = 0; b2 < 2; ++b2) B[(long)(2 * v + a2) * n2 + 2 * v + b2] = H[a2][b2];
    }
    for (int i = 0; i < n2; ++i) B[(long)i * n2 + i] += ridge;
}

/* Rows of one QP in z = [dx (2k), t (k if use_len), sigma]: fills G (rows, nv) and h (rows) and
 * returns the number of rows; counts = {n_step, n_len, n_c1, n_c2}; ss, ee (k*ne) the (segment,
 * edge) of each step row; Nx, Ny, nd (k, ne) receive the edge normals and n.d_s. */
int qp_rows(int k, int m, int ne, int nv, int use_len, const double *W, const double *D,
            const double *ell, const double *E, const double *dist, const double *goal,
            const double *cph, const double *sph, const double *c_e, const double *O,
            const double *R, double S, double L, double kappa, double reach, double reach_extra,
            double *G, double *h, int *ss, int *ee, int *counts, double *Nx, double *Ny, double *nd) {
    int isig = nv - 1;
    for (int s = 0; s < k; ++s) {
        double U0, U1;
        if (ell[s] < 1e-9) {
            double t0 = goal[0] - W[2 * s], t1 = goal[1] - W[2 * s + 1];
            double nrm = sqrt(t0 * t0 + t1 * t1);
            if (nrm > 0) { U0 = t0 / nrm; U1 = t1 / nrm; } else { U0 = 1.0; U1 = 0.0; }
        } else {
            double e = ell[s] > 1e-9 ? ell[s] : 1e-9;
            U0 = D[2 * s] / e;
            U1 = D[2 * s + 1] / e;
        }
        for (int e = 0; e < ne; ++e) {
            double nx = U0 * cph[e] - U1 * sph[e], ny = U1 * cph[e] + U0 * sph[e];
            Nx[s * ne + e] = nx;
            Ny[s * ne + e] = ny;
            nd[s * ne + e] = nx * D[2 * s] + ny * D[2 * s + 1];
        }
    }
    int n_step = 0;
    for (int s = 0; s < k; ++s)
        for (int e = 0; e < ne; ++e)
            if (nd[s * ne + e] + reach >= S * c_e[e] - kappa) {
                ss[n_step] = s;
                ee[n_step] = e;
                ++n_step;
            }
    int nl = use_len ? k * ne : 0, n_len = use_len ? nl + 1 : 0;
    int n_c2 = 0, n_c1 = 0;
    for (int s = 0; s < k; ++s)
        for (int j = 0; j < m; ++j)
            if (dist[(long)s * m + j] <= R[j] + reach + reach_extra) {
                ++n_c2;
                if (s >= 1) ++n_c1;
            }
    int rows = n_step + n_len + n_c1 + n_c2;
    memset(G, 0, sizeof(double) * (size_t)rows * nv);
    for (int r = 0; r < n_step; ++r) {
        int s = ss[r], e = ee[r];
        double nx = Nx[s * ne + e], ny = Ny[s * ne + e];
        double *row = G + (long)r * nv;
        row[2 * s] = nx;
        row[2 * s + 1] = ny;
        if (s >= 1) { row[2 * s - 2] = -nx; row[2 * s - 1] = -ny; }
        row[isig] = -1.0;
        h[r] = S * c_e[e] - kappa - nd[s * ne + e];
    }
    if (use_len) {
        for (int s = 0; s < k; ++s)
            for (int e = 0; e < ne; ++e) {
                int r = n_step + s * ne + e;
                double nx = Nx[s * ne + e], ny = Ny[s * ne + e];
                double *row = G + (long)r * nv;
                row[2 * s] = nx;
                row[2 * s + 1] = ny;
                if (s >= 1) { row[2 * s - 2] = -nx; row[2 * s - 1] = -ny; }
                row[2 * k + s] = -c_e[e];
                row[isig] = -1.0;
                h[r] = -nd[s * ne + e];
            }
        double *row = G + (long)(n_step + nl) * nv;
        for (int s = 0; s < k; ++s) row[2 * k + s] = 1.0;
        row[isig] = -1.0;
        h[n_step + nl] = L - kappa;
    }
    /* clearance rows: first end points (s >= 1) in (s, j) order, then second end points */
    int r1 = n_step + n_len, r2 = r1 + n_c1;
    for (int s = 0; s < k; ++s)
        for (int j = 0; j < m; ++j) {
            long i = (long)s * m + j;
            double dv = dist[i];
            if (!(dv <= R[j] + reach + reach_extra)) continue;
            double v0, v1;
            if (dv > 0) { v0 = E[2 * i] / dv; v1 = E[2 * i + 1] / dv; } else { v0 = 1.0; v1 = 0.0; }
            double rq = R[j] + kappa < dv ? R[j] + kappa : dv;
            if (s >= 1) {
                double *row = G + (long)r1 * nv;
                row[2 * s - 2] = -v0;
                row[2 * s - 1] = -v1;
                h[r1] = (v0 * (W[2 * s] - O[2 * j]) + v1 * (W[2 * s + 1] - O[2 * j + 1])) - rq;
                ++r1;
            }
            double *row = G + (long)r2 * nv;
            row[2 * s] = -v0;
            row[2 * s + 1] = -v1;
            h[r2] = (v0 * (W[2 * s + 2] - O[2 * j]) + v1 * (W[2 * s + 3] - O[2 * j + 1])) - rq;
            ++r2;
        }
    counts[0] = n_step;
    counts[1] = n_len;
    counts[2] = n_c1;
    counts[3] = n_c2;
    return rows;
}

/* One QP ready for DAQP in units of `scale` (m): qp_model into g, B when need_model, qp_rows into
 * G, h (returns the rows), the bounds lb, ub (nv) of QPCompiled._generic_step (trust box rho within
 * the map box lo, hi (2k); step lengths in [0, 2S + 1]; slack in [0, V + S + 1]), and
 * H = P scale^2 (nv, nv), f = q scale, bu = [ub, h] / scale, bl = [lb / scale, -1e30], sense = 0. */
int qp_prepare(int k, int m, int ne, int nv, int use_len, int need_model, const double *W,
               const double *D, const double *ell, const double *E, const double *dist,
               const double *goal, double beta, double goal_eps, const spline_t *sp,
               const double *lam, double ridge, const double *cph, const double *sph,
               const double *c_e, const double *O, const double *R, double S, double L,
               double kappa, double reach, double reach_extra, const double *lo, const double *hi,
               double rho, double V, double mu, double scale, double *g, double *B, double *G,
               double *h, int *ss, int *ee, int *counts, double *Nx, double *Ny, double *nd,
               double *lb, double *ub, double *H, double *f, double *bu, double *bl, int *sense) {
    if (need_model) qp_model(k, W, D, ell, goal, beta, goal_eps, sp, lam, ridge, g, B);
    int rows = qp_rows(k, m, ne, nv, use_len, W, D, ell, E, dist, goal, cph, sph, c_e, O, R, S, L,
                       kappa, reach, reach_extra, G, h, ss, ee, counts, Nx, Ny, nd);
    int n2 = 2 * k, isig = nv - 1;
    for (int i = 0; i < n2; ++i) {
        double a = lo[i] - W[2 + i], b = hi[i] - W[2 + i];
        lb[i] = a > -rho ? a : -rho;
        ub[i] = b < rho ? b : rho;
    }
    for (int i = n2; i < isig; ++i) { lb[i] = 0.0; ub[i] = 2.0 * S + 1.0; }
    lb[isig] = 0.0;
    ub[isig] = V + S + 1.0;
    double s2 = scale * scale;
    memset(H, 0, sizeof(double) * (size_t)nv * nv);
    for (int i = 0; i < n2; ++i)
        for (int j = 0; j < n2; ++j) H[(long)i * nv + j] = B[(long)i * n2 + j] * s2;
    for (int i = n2; i < nv; ++i) H[(long)i * nv + i] = ridge * s2;
    for (int i = 0; i < n2; ++i) f[i] = g[i] * scale;
    for (int i = n2; i < isig; ++i) f[i] = 0.0 * scale;
    f[isig] = mu * scale;
    for (int i = 0; i < nv; ++i) { bu[i] = ub[i] / scale; bl[i] = lb[i] / scale; sense[i] = 0; }
    for (int r = 0; r < rows; ++r) { bu[nv + r] = h[r] / scale; bl[nv + r] = -1e30; sense[nv + r] = 0; }
    return rows;
}

/* DAQP's answer x (nv, scaled) with exit flag `exitflag` and multipliers lamd (nv + rows):
 * returns -1 if there is no usable step (exitflag <= 0, x not finite, or z = x scale misses a row
 * of G z <= h or a bound lb <= z <= ub by more than row_tol), else writes z (nv), the next iterate
 * Wn = W + [0; dz] (k+1, 2), out = {sigma, dq, v_model, pred, step_inf} (QPCompiled._generic_step)
 * and, when every row multiplier is finite, the carried multipliers lam_new (k+1: the step rows'
 * max(lam, 0) c_e summed per segment, then the length row's; returns 1), else returns 0. */
int qp_after(int k, int m, int nv, int rows, int exitflag, const double *x, const double *lamd,
             double scale, double row_tol, const double *G, const double *h, const double *lb,
             const double *ub, const double *g, const double *B, const double *R, const double *dist,
             double V, double mu, const int *ss, const int *ee, int n_step, const double *c_e,
             int i_len, const double *W, double *z, double *lam_new, double *Wn, double *out) {
    if (exitflag <= 0) return -1;
    for (int i = 0; i < nv; ++i)
        if (!isfinite(x[i])) return -1;
    for (int i = 0; i < nv; ++i) z[i] = x[i] * scale;
    for (int r = 0; r < rows; ++r) {
        const double *row = G + (long)r * nv;
        double t = 0.0;
        for (int j = 0; j < nv; ++j) t += row[j] * z[j];
        if (t - h[r] > row_tol) return -1;
    }
    for (int i = 0; i < nv; ++i)
        if (z[i] < lb[i] - row_tol || z[i] > ub[i] + row_tol) return -1;
    int duals = 1;
    for (int r = 0; r < rows; ++r)
        if (!isfinite(lamd[nv + r] / scale)) duals = 0;
    for (int s = 0; s <= k; ++s) lam_new[s] = 0.0;
    if (duals) {
        for (int r = 0; r < n_step; ++r) {
            double zr = lamd[nv + r] / scale;
            lam_new[ss[r]] += (zr > 0.0 ? zr : 0.0) * c_e[ee[r]];
        }
        if (i_len >= 0) {
            double zr = lamd[nv + i_len] / scale;
            lam_new[k] = zr > 0.0 ? zr : 0.0;
        }
    }
    int n2 = 2 * k;
    double sigma = z[nv - 1] > 0.0 ? z[nv - 1] : 0.0;
    double gd = 0.0, dBd = 0.0;
    for (int i = 0; i < n2; ++i) gd += g[i] * z[i];
    for (int j = 0; j < n2; ++j) {
        double t = 0.0;
        for (int i = 0; i < n2; ++i) t += z[i] * B[(long)i * n2 + j];
        dBd += t * z[j];
    }
    double dq = gd + 0.5 * dBd;
    double vm = sigma;
    if (m > 0) {
        double vc = -INFINITY;
        for (int i = 0; i < k * m; ++i)
            if (R[i % m] - dist[i] > vc) vc = R[i % m] - dist[i];
        if (vc > vm) vm = vc;
    }
    if (0.0 > vm) vm = 0.0;
    double step_inf = 0.0;
    for (int i = 0; i < n2; ++i) {
        double a = fabs(z[i]);
        if (a > step_inf) step_inf = a;
    }
    Wn[0] = W[0];
    Wn[1] = W[1];
    for (int i = 0; i < n2; ++i) Wn[2 + i] = W[2 + i] + z[i];
    out[0] = sigma;
    out[1] = dq;
    out[2] = vm;
    out[3] = -dq + mu * (V - vm);
    out[4] = step_inf;
    return duals;
}

/* ---- the fused step through one context (solvers/qp/fused.py) -------------------------------
 * The same three kernels (qp_point, qp_prepare, qp_after) with their arguments read from one
 * struct that Python fills once per shape (buffers), once per solve (goal, circles, bounds,
 * scalars) and with a few fields per QP: passing ~50 arguments through ctypes costs ~20 us a call,
 * more than the arithmetic. The numbers are those of the argument-list kernels (same calls). */
typedef struct {
    double beta, goal_eps, ridge, S, L, kappa, reach, reach_extra, rho, V, mu, scale, row_tol;
    const double *cph, *sph, *c_e;
    const spline_t *sp;
    const double *goal, *O, *R, *lo, *hi; /* per solve */
    const double *W, *lam;                /* per QP: iterate (k+1, 2), carried multipliers (k+1) */
    const double *x, *lamd;               /* DAQP's answer, for qp_ctx_after */
    double *g, *B, *G, *h;
    int *ss, *ee, *counts;
    double *Nx, *Ny, *nd;
    double *lb, *ub, *H, *f, *bu, *bl;
    int *sense;
    double *z, *lam_new, *out;
    double *D[2], *ell[2], *E[2], *dist[2], *fc[2], *Wn[2]; /* the two geometry slots */
    int k, m, ne, nv, use_len, need_model, slot, out_slot, exitflag, rows, n_step, i_len;
} qp_ctx_t;

/* qp_point at c->W into geometry slot c->slot; returns the violation (the cost in fc[slot][0]) */
double qp_ctx_point(const qp_ctx_t *c) {
    int s = c->slot;
    return qp_point(c->k, c->m, c->W, c->goal, c->beta, c->goal_eps, c->sp, c->O, c->R, c->S, c->L,
                    c->D[s], c->ell[s], c->E[s], c->dist[s], c->fc[s]);
}

/* qp_prepare at c->W with the geometry of slot c->slot; sets c->rows, c->n_step, c->i_len */
int qp_ctx_prepare(qp_ctx_t *c) {
    int s = c->slot;
    int rows = qp_prepare(c->k, c->m, c->ne, c->nv, c->use_len, c->need_model, c->W, c->D[s],
                          c->ell[s], c->E[s], c->dist[s], c->goal, c->beta, c->goal_eps, c->sp,
                          c->lam, c->ridge, c->cph, c->sph, c->c_e, c->O, c->R, c->S, c->L, c->kappa,
                          c->reach, c->reach_extra, c->lo, c->hi, c->rho, c->V, c->mu, c->scale,
                          c->g, c->B, c->G, c->h, c->ss, c->ee, c->counts, c->Nx, c->Ny, c->nd,
                          c->lb, c->ub, c->H, c->f, c->bu, c->bl, c->sense);
    c->rows = rows;
    c->n_step = c->counts[0];
    c->i_len = c->use_len ? c->n_step + c->k * c->ne : -1;
    return rows;
}

/* qp_after for the QP of the last qp_ctx_prepare (same c->W and slot), the next iterate into
 * Wn[c->out_slot] */
int qp_ctx_after(const qp_ctx_t *c) {
    int s = c->slot;
    return qp_after(c->k, c->m, c->nv, c->rows, c->exitflag, c->x, c->lamd, c->scale, c->row_tol,
                    c->G, c->h, c->lb, c->ub, c->g, c->B, c->R, c->dist[s], c->V, c->mu, c->ss, c->ee,
                    c->n_step, c->c_e, c->i_len, c->W, c->z, c->lam_new, c->Wn[c->out_slot], c->out);
}
