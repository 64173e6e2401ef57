/* The memory's sensor-rate loops in C (memory/_ckernels.py loads them; memory/_kernels.py holds the
 * same loops for numba and says what each computes). Same operations in the same order as the numpy
 * code they replace; compiled without fast-math or FMA contraction (memory/_ckernels.py's flags), so
 * the results are the same floats except for sums over the cells (sequential here, pairwise in numpy)
 * and the Kalman gain (a closed-form 2 x 2 inverse, as the numpy code now also uses). */
#include <stdint.h>

/* out = max(mu + sum_i ac_i cos(w_{idx_i} t) + as_i sin(w_{idx_i} t), 0) over n cells, component by
 * component; ac, as_, idx are (order, n) row-major. */
void fremen_predict(const double *mu, const double *ac, const double *as_, const int64_t *idx, int64_t order,
                    int64_t n, const double *cw, const double *sw, double *out) {
    for (int64_t c = 0; c < n; ++c) out[c] = mu[c];
    for (int64_t i = 0; i < order; ++i) {
        const double *a = ac + i * n, *b = as_ + i * n;
        const int64_t *ix = idx + i * n;
        for (int64_t c = 0; c < n; ++c) {
            int64_t k = ix[c];
            out[c] = out[c] + a[c] * cw[k];
            out[c] = out[c] + b[c] * sw[k];
        }
    }
    for (int64_t c = 0; c < n; ++c)
        if (!(out[c] > 0.0)) out[c] = 0.0;
}

/* One sensor step's evidence over n cells (memory/_kernels.py ``store``); returns how many entries
 * of nz it filled. */
int64_t store(const uint8_t *fov, int64_t *in_view, int64_t warm_up, uint8_t *seen, double *ev_counts,
              const double *counts, double *ev_t, double t, double *ev_w, double w, double *wf_seen,
              double *unseen_f, int64_t *nz, int64_t n) {
    int64_t n_nz = 0;
    for (int64_t c = 0; c < n; ++c) {
        if (fov[c]) {
            in_view[c] += 1;
            if (in_view[c] >= warm_up) {
                seen[c] = 1;
                ev_counts[c] = counts[c];
                ev_t[c] = t;
                ev_w[c] = w;
            }
        } else {
            in_view[c] = 0;
        }
        if (seen[c]) {
            wf_seen[c] = 1.0 - ev_w[c];
            unseen_f[c] = 0.0;
        } else {
            wf_seen[c] = (1.0 - ev_w[c]) * 0.0;
            unseen_f[c] = 1.0;
        }
        if (ev_counts[c] > 0.0) nz[n_nz++] = c;
    }
    return n_nz;
}

/* Eq. 14's p-hat_s of this scan on the cells the store just wrote (in view for warm_up scans in a
 * row): ev_mass = counts / total, 0 if nobody is tracked (memory/ppum.py ``_store_mass``). */
void store_mass(const uint8_t *fov, const int64_t *in_view, int64_t warm_up, const double *counts, double total,
                double *ev_mass, int64_t n) {
    for (int64_t c = 0; c < n; ++c)
        if (fov[c] && in_view[c] >= warm_up) ev_mass[c] = total > 0.0 ? counts[c] / total : 0.0;
}

/* m_f = c_f inv_n (normalised BPA) or c_f / (c_f + c_c) (occupancy BPA); out = m_f unseen_f;
 * returns sum wf_seen m_f (sequential). */
double olm_mass(const double *c_f, double inv_n, double c_c, int64_t occupancy, const double *wf_seen,
                const double *unseen_f, double *out, int64_t n) {
    double acc = 0.0;
    for (int64_t c = 0; c < n; ++c) {
        double m = occupancy ? c_f[c] / (c_f[c] + c_c) : c_f[c] * inv_n;
        acc += wf_seen[c] * m;
        out[c] = m * unseen_f[c];
    }
    return acc;
}

/* x2 = x F^T, p2 = F P F^T + Q per track: x (n, 4), p (n, 4, 4). */
void kalman_predict(const double *x, const double *p, const double *f, const double *qm, double *x2, double *p2,
                    int64_t n) {
    double fp[16];
    for (int64_t t = 0; t < n; ++t) {
        const double *xt = x + 4 * t, *pt = p + 16 * t;
        for (int i = 0; i < 4; ++i) {
            double acc = 0.0;
            for (int k = 0; k < 4; ++k) acc += xt[k] * f[4 * i + k];
            x2[4 * t + i] = acc;
            for (int j = 0; j < 4; ++j) {
                acc = 0.0;
                for (int k = 0; k < 4; ++k) acc += f[4 * i + k] * pt[4 * k + j];
                fp[4 * i + j] = acc;
            }
        }
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                double acc = 0.0;
                for (int k = 0; k < 4; ++k) acc += fp[4 * i + k] * f[4 * j + k];
                p2[16 * t + 4 * i + j] = acc + qm[4 * i + j];
            }
    }
}

/* Joseph-form position update per track (memory/kalman.py ``_update``). */
void kalman_update(const double *x, const double *p, const double *z, double r2, double *x2, double *p2,
                   int64_t n) {
    double kg[8], ikh[16], tmp[16];
    for (int64_t t = 0; t < n; ++t) {
        const double *pt = p + 16 * t, *xt = x + 4 * t;
        double *q2 = p2 + 16 * t;
        double s00 = pt[0] + r2, s01 = pt[1], s10 = pt[4], s11 = pt[5] + r2;
        double det = s00 * s11 - s01 * s10;
        double i00 = s11 / det, i01 = -s01 / det, i10 = -s10 / det, i11 = s00 / det;
        for (int i = 0; i < 4; ++i) {
            kg[2 * i] = pt[4 * i] * i00 + pt[4 * i + 1] * i10;
            kg[2 * i + 1] = pt[4 * i] * i01 + pt[4 * i + 1] * i11;
        }
        double e0 = z[2 * t] - xt[0], e1 = z[2 * t + 1] - xt[1];
        for (int i = 0; i < 4; ++i) {
            x2[4 * t + i] = xt[i] + (kg[2 * i] * e0 + kg[2 * i + 1] * e1);
            for (int j = 0; j < 4; ++j) ikh[4 * i + j] = (i == j ? 1.0 : 0.0) - (j < 2 ? kg[2 * i + j] : 0.0);
        }
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                double acc = 0.0;
                for (int k = 0; k < 4; ++k) acc += ikh[4 * i + k] * pt[4 * k + j];
                tmp[4 * i + j] = acc;
            }
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                double acc = 0.0;
                for (int k = 0; k < 4; ++k) acc += tmp[4 * i + k] * ikh[4 * j + k];
                q2[4 * i + j] = acc + r2 * (kg[2 * i] * kg[2 * j] + kg[2 * i + 1] * kg[2 * j + 1]);
            }
        for (int i = 0; i < 4; ++i) {
            for (int j = i + 1; j < 4; ++j) {
                double v = 0.5 * (q2[4 * i + j] + q2[4 * j + i]);
                q2[4 * i + j] = v;
                q2[4 * j + i] = v;
            }
            q2[5 * i] = 0.5 * (q2[5 * i] + q2[5 * i]);
        }
    }
}
