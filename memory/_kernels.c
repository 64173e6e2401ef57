/* The memory's sensor-rate loops in C (memory/_ckernels.py loads them; memory/_kernels.py holds the
 * same loops for numba and says what each computes). Same operations in the same order as the numpy
 * code they replace; compiled without fast-math or FMA contraction (memory/_ckernels.py's flags), so
 * the results are the same floats except for sums over the cells (sequential here, pairwise in numpy)
 * and the Kalman gain (a closed-form 2 x 2 inverse, as the numpy code now also uses). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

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

/* ---- the tracker's association (memory/tracker.py ``_gated_pairs``, ``_assign`` and the cascade of
 * ``MultiTargetTracker.step``) ------------------------------------------------------------------ */

/* Minimum-cost assignment of the dense nr x nc matrix c (row-major, finite), nr <= nc: col_of[r]
 * for every row r. Shortest augmenting paths with dual potentials (Crouse 2016, IEEE TAES 52(4),
 * pp. 1685-1686: the method scipy.optimize.linear_sum_assignment implements), with the choices
 * that decide between equal costs made as scipy 1.17 makes them, so both give the same pairs
 * (tests/test_memory_c_kernels.py holds them equal on matrices full of ties): the columns still
 * to scan are kept in a list that starts in reverse order and loses the chosen one by moving its
 * last entry into its place; among the columns of lowest path cost the first in that list wins,
 * unless a later one of the same cost is unassigned; the costs are used as given (not shifted).
 * Returns 0, or -1 if no assignment of finite cost exists. u (nr), v, dist (nc) doubles and pred,
 * row_of, todo (nc), row_seen (nr), col_done (nc) are work arrays. */
static int lsap_rows(int64_t nr, int64_t nc, const double *c, int64_t *col_of, double *u, double *v, double *dist,
                     int64_t *pred, int64_t *row_of, int64_t *todo, uint8_t *row_seen, uint8_t *col_done) {
    for (int64_t r = 0; r < nr; ++r) { u[r] = 0.0; col_of[r] = -1; }
    for (int64_t j = 0; j < nc; ++j) { v[j] = 0.0; row_of[j] = -1; pred[j] = -1; }
    for (int64_t start = 0; start < nr; ++start) {
        int64_t left = nc, r = start, end = -1;
        double reach = 0.0;
        for (int64_t k = 0; k < nc; ++k) todo[k] = nc - 1 - k;
        for (int64_t k = 0; k < nr; ++k) row_seen[k] = 0;
        for (int64_t j = 0; j < nc; ++j) { col_done[j] = 0; dist[j] = INFINITY; }
        while (end < 0) {
            int64_t best = -1;
            double low = INFINITY;
            row_seen[r] = 1;
            for (int64_t k = 0; k < left; ++k) {
                int64_t j = todo[k];
                double d = reach + c[r * nc + j] - u[r] - v[j];
                if (d < dist[j]) { pred[j] = r; dist[j] = d; }
                if (dist[j] < low || (dist[j] == low && row_of[j] == -1)) { low = dist[j]; best = k; }
            }
            reach = low;
            if (reach == INFINITY) return -1;
            int64_t j = todo[best];
            if (row_of[j] == -1) end = j; else r = row_of[j];
            col_done[j] = 1;
            todo[best] = todo[--left];
        }
        u[start] += reach;
        for (int64_t k = 0; k < nr; ++k)
            if (row_seen[k] && k != start) u[k] += reach - dist[col_of[k]];
        for (int64_t j = 0; j < nc; ++j)
            if (col_done[j]) v[j] -= reach - dist[j];
        for (int64_t j = end;;) {  /* flip the path back to the start row */
            int64_t k = pred[j], prev = col_of[k];
            row_of[j] = k;
            col_of[k] = j;
            j = prev;
            if (k == start) break;
        }
    }
    return 0;
}

/* linear_sum_assignment of the dense nr x nc matrix cost (row-major): the pairs (a[k], b[k]),
 * min(nr, nc) of them; a tall matrix is solved transposed, as scipy does. Returns the number of
 * pairs, or -1 (no finite assignment, or out of memory). */
static int64_t lsap(int64_t nr, int64_t nc, const double *cost, int64_t *a, int64_t *b) {
    if (nr == 0 || nc == 0) return 0;
    int tall = nc < nr;
    int64_t R = tall ? nc : nr, C = tall ? nr : nc;
    const double *c = cost;
    double *dw = malloc(sizeof(double) * (size_t)(R + 2 * C + (tall ? R * C : 0)));
    int64_t *iw = malloc(sizeof(int64_t) * (size_t)(R + 3 * C));
    uint8_t *bw = malloc((size_t)(R + C));
    int64_t out = -1;
    if (dw == NULL || iw == NULL || bw == NULL) goto done;
    if (tall) {
        double *ct = dw + R + 2 * C;
        for (int64_t i = 0; i < nr; ++i)
            for (int64_t j = 0; j < nc; ++j) ct[j * nr + i] = cost[i * nc + j];
        c = ct;
    }
    int64_t *col_of = iw, *pred = iw + R, *row_of = iw + R + C, *todo = iw + R + 2 * C;
    if (lsap_rows(R, C, c, col_of, dw, dw + R, dw + R + C, pred, row_of, todo, bw, bw + R) < 0) goto done;
    if (!tall) {
        for (int64_t r = 0; r < R; ++r) { a[r] = r; b[r] = col_of[r]; }
    } else {  /* by the original row: the (distinct) columns of the transposed problem, sorted */
        int64_t k = 0;
        for (int64_t i = 0; i < C; ++i) row_of[i] = -1;
        for (int64_t r = 0; r < R; ++r) row_of[col_of[r]] = r;
        for (int64_t i = 0; i < C; ++i)
            if (row_of[i] >= 0) { a[k] = i; b[k] = row_of[i]; ++k; }
    }
    out = R;
done:
    free(dw);
    free(iw);
    free(bw);
    return out;
}

/* One step's association: every (track, detection) pair inside the gate (the squared Mahalanobis
 * distance d2 = (dx, dy) S^-1 (dx, dy)^T <= gate, S = P[:2, :2] + r2 I, entry by entry as
 * ``_gated_pairs`` computes it), confirmed tracks assigned first and tentative ones to the
 * detections left over; in each pass a pair alone in its row and its column is matched as it is, the
 * rest by lsap on the dense matrix of their rows and columns (sorted) priced 1e6 + gate outside the
 * gate, keeping the pairs inside it (``_assign``). x (n, 4), p (n, 4, 4), confirmed (n,), z (m, 2);
 * the matched track and detection indices go to mt, md (capacity min(n, m)). Returns their number,
 * or -1 (out of memory). */
int64_t associate(const double *x, const double *p, const uint8_t *confirmed, int64_t n, const double *z,
                  int64_t m, double r2, double gate, int64_t *mt, int64_t *md) {
    int64_t cap = 16, k = 0, n_match = 0;
    int64_t *rows = malloc(sizeof(int64_t) * (size_t)cap), *cols = malloc(sizeof(int64_t) * (size_t)cap);
    double *d2 = malloc(sizeof(double) * (size_t)cap);
    int64_t *cnt_r = calloc((size_t)n, sizeof(int64_t)), *cnt_c = calloc((size_t)m, sizeof(int64_t));
    int64_t *pos_r = malloc(sizeof(int64_t) * (size_t)n), *pos_c = malloc(sizeof(int64_t) * (size_t)m);
    int64_t *sel = NULL, *ta = NULL, *tb = NULL;
    uint8_t *free_d = malloc((size_t)m);
    double *cost = NULL;
    int64_t status = -1;
    if (!rows || !cols || !d2 || !cnt_r || !cnt_c || !pos_r || !pos_c || !free_d) goto done;
    for (int64_t i = 0; i < n; ++i) {
        const double *pt = p + 16 * i;
        double s00 = pt[0] + r2, s01 = pt[1] + 0.0, s10 = pt[4] + 0.0, s11 = pt[5] + r2;
        double half = 0.5 * (s00 - s11);
        double lam = 0.5 * (s00 + s11) + sqrt(half * half + s01 * s01);
        double rad2 = gate * lam * (1.0 + 1e-6) + 1e-300;
        double det = s00 * s11 - s01 * s10;
        for (int64_t j = 0; j < m; ++j) {
            double dx = z[2 * j] - x[4 * i], dy = z[2 * j + 1] - x[4 * i + 1];
            if (!(dx * dx + dy * dy <= rad2)) continue;
            double a = s11 * dx * dx, b = 2.0 * s01 * dx * dy, c = s00 * dy * dy;
            double d = (a - b + c) / det;
            if (!(d <= gate)) continue;
            if (k == cap) {
                cap *= 2;
                int64_t *r2p = realloc(rows, sizeof(int64_t) * (size_t)cap);
                if (r2p) rows = r2p;
                int64_t *c2p = realloc(cols, sizeof(int64_t) * (size_t)cap);
                if (c2p) cols = c2p;
                double *d2p = realloc(d2, sizeof(double) * (size_t)cap);
                if (d2p) d2 = d2p;
                if (!r2p || !c2p || !d2p) goto done;
            }
            rows[k] = i;
            cols[k] = j;
            d2[k] = d;
            ++k;
        }
    }
    sel = malloc(sizeof(int64_t) * (size_t)(k > 0 ? k : 1));
    if (!sel) goto done;
    for (int64_t j = 0; j < m; ++j) free_d[j] = 1;
    for (int pass = 0; pass < 2; ++pass) {
        int64_t ns = 0;
        for (int64_t q = 0; q < k; ++q)
            if ((confirmed[rows[q]] != 0) == (pass == 0) && free_d[cols[q]]) sel[ns++] = q;
        if (ns == 0) continue;
        for (int64_t q = 0; q < ns; ++q) { cnt_r[rows[sel[q]]] = 0; cnt_c[cols[sel[q]]] = 0; }
        for (int64_t q = 0; q < ns; ++q) { ++cnt_r[rows[sel[q]]]; ++cnt_c[cols[sel[q]]]; }
        int64_t nr = 0, nc = 0, first = n_match;
        for (int64_t q = 0; q < ns; ++q) {
            int64_t s = sel[q];
            if (cnt_r[rows[s]] == 1 && cnt_c[cols[s]] == 1) { mt[n_match] = rows[s]; md[n_match] = cols[s]; ++n_match; }
        }
        /* the rest: their rows and columns in increasing order index the dense matrix */
        for (int64_t i = 0; i < n; ++i) pos_r[i] = -1;
        for (int64_t j = 0; j < m; ++j) pos_c[j] = -1;
        for (int64_t q = 0; q < ns; ++q) {
            int64_t s = sel[q];
            if (cnt_r[rows[s]] == 1 && cnt_c[cols[s]] == 1) continue;
            pos_r[rows[s]] = 0;
            pos_c[cols[s]] = 0;
        }
        for (int64_t i = 0; i < n; ++i)
            if (pos_r[i] == 0) pos_r[i] = nr++;
        for (int64_t j = 0; j < m; ++j)
            if (pos_c[j] == 0) pos_c[j] = nc++;
        if (nr) {
            free(cost); free(ta); free(tb);
            cost = malloc(sizeof(double) * (size_t)(nr * nc));
            ta = malloc(sizeof(int64_t) * (size_t)(nr < nc ? nr : nc));
            tb = malloc(sizeof(int64_t) * (size_t)(nr < nc ? nr : nc));
            if (!cost || !ta || !tb) goto done;
            for (int64_t e = 0; e < nr * nc; ++e) cost[e] = 1e6 + gate;
            int64_t *row_at = malloc(sizeof(int64_t) * (size_t)nr), *col_at = malloc(sizeof(int64_t) * (size_t)nc);
            if (!row_at || !col_at) { free(row_at); free(col_at); goto done; }
            for (int64_t i = 0; i < n; ++i) if (pos_r[i] >= 0) row_at[pos_r[i]] = i;
            for (int64_t j = 0; j < m; ++j) if (pos_c[j] >= 0) col_at[pos_c[j]] = j;
            for (int64_t q = 0; q < ns; ++q) {
                int64_t s = sel[q];
                if (cnt_r[rows[s]] == 1 && cnt_c[cols[s]] == 1) continue;
                cost[pos_r[rows[s]] * nc + pos_c[cols[s]]] = d2[s];
            }
            int64_t np_ = lsap(nr, nc, cost, ta, tb);
            if (np_ < 0) { free(row_at); free(col_at); goto done; }
            for (int64_t q = 0; q < np_; ++q)
                if (cost[ta[q] * nc + tb[q]] <= gate) { mt[n_match] = row_at[ta[q]]; md[n_match] = col_at[tb[q]]; ++n_match; }
            free(row_at); free(col_at);
        }
        for (int64_t q = first; q < n_match; ++q) free_d[md[q]] = 0;
    }
    status = n_match;
done:
    free(rows); free(cols); free(d2); free(cnt_r); free(cnt_c); free(pos_r); free(pos_c);
    free(sel); free(ta); free(tb); free(free_d); free(cost);
    return status;
}

/* One MultiTargetTracker.step after its checks (memory/tracker.py, steps 1-5 of its docstring), the
 * same operations in the same order: predict every track with f, qm if ``predict`` (kalman_predict),
 * associate (``associate``), update each matched track (kalman_update), count hits and misses,
 * confirm, drop the dead (in order), append one tentative track per unmatched detection (in
 * order; position variance rb2, velocity variance vb2, identities from next_id). The tracks after
 * the step go to x2, p2, ids2, hits2, misses2, conf2 (capacity n + m), the number of tracks born to
 * *born. Returns the number of tracks, or -1 (out of memory). */
int64_t tracker_step(const double *x, const double *p, const int64_t *ids, const int64_t *hits,
                     const int64_t *misses, const uint8_t *confirmed, int64_t n, const double *z, int64_t m,
                     int64_t predict, const double *f, const double *qm, double r2, double gate, int64_t birth_hits,
                     int64_t death_misses, double rb2, double vb2, int64_t next_id, double *x2, double *p2,
                     int64_t *ids2, int64_t *hits2, int64_t *misses2, uint8_t *conf2, int64_t *born) {
    int64_t k = 0, n2 = 0, first_born = next_id, cap = n < m ? n : m;
    double *xp = malloc(sizeof(double) * (size_t)(4 * n + 1)), *pp = malloc(sizeof(double) * (size_t)(16 * n + 1));
    int64_t *mt = malloc(sizeof(int64_t) * (size_t)(cap + 1)), *md = malloc(sizeof(int64_t) * (size_t)(cap + 1));
    uint8_t *hit = calloc((size_t)n + 1, 1), *taken = calloc((size_t)m + 1, 1);
    int64_t status = -1;
    if (!xp || !pp || !mt || !md || !hit || !taken) goto done;
    if (predict && n) {
        kalman_predict(x, p, f, qm, xp, pp, n);
    } else {
        for (int64_t e = 0; e < 4 * n; ++e) xp[e] = x[e];
        for (int64_t e = 0; e < 16 * n; ++e) pp[e] = p[e];
    }
    if (n && m) {
        k = associate(xp, pp, confirmed, n, z, m, r2, gate, mt, md);
        if (k < 0) goto done;
    }
    for (int64_t q = 0; q < k; ++q) {
        double xu[4], pu[16];
        int64_t t = mt[q];
        kalman_update(xp + 4 * t, pp + 16 * t, z + 2 * md[q], r2, xu, pu, 1);
        for (int e = 0; e < 4; ++e) xp[4 * t + e] = xu[e];
        for (int e = 0; e < 16; ++e) pp[16 * t + e] = pu[e];
        hit[t] = 1;
        taken[md[q]] = 1;
    }
    for (int64_t t = 0; t < n; ++t) {
        int64_t h = hits[t] + (hit[t] ? 1 : 0), mi = hit[t] ? 0 : misses[t] + 1;
        uint8_t c = confirmed[t] || h >= birth_hits;
        if (c ? !(mi < death_misses) : mi != 0) continue;
        for (int e = 0; e < 4; ++e) x2[4 * n2 + e] = xp[4 * t + e];
        for (int e = 0; e < 16; ++e) p2[16 * n2 + e] = pp[16 * t + e];
        ids2[n2] = ids[t];
        hits2[n2] = h;
        misses2[n2] = mi;
        conf2[n2] = c;
        ++n2;
    }
    for (int64_t j = 0; j < m; ++j) {
        if (taken[j]) continue;
        double *xb = x2 + 4 * n2, *pb = p2 + 16 * n2;
        xb[0] = z[2 * j];
        xb[1] = z[2 * j + 1];
        xb[2] = xb[3] = 0.0;
        for (int e = 0; e < 16; ++e) pb[e] = 0.0;
        pb[0] = pb[5] = rb2;
        pb[10] = pb[15] = vb2;
        ids2[n2] = next_id++;
        hits2[n2] = 1;
        misses2[n2] = 0;
        conf2[n2] = birth_hits <= 1;
        ++n2;
    }
    *born = next_id - first_born;
    status = n2;
done:
    free(xp); free(pp); free(mt); free(md); free(hit); free(taken);
    return status;
}
