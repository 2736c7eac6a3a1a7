/* Adaptive fourth-order Rosenbrock integration of x' = f(t, x, c, p), written for myodyn.
 *
 * Method: Kaps-Rentrop form with Shampine's (1982) coefficients, order 4 with an embedded
 * order-3 error estimate, one Jacobian and one LU factorisation per step, three evaluations of
 * f. Step-size control on max_i |err_i| / (atol + rtol |x_i|) <= 1.
 * The inputs are piecewise: on segment k, [seg_t[k], seg_t[k+1]], the coefficients
 * seg_c[k*nc .. k*nc+nc-1] are passed to f unchanged; each evaluation finds its segment from its
 * time (the left segment for a stage time at a segment end, so a step never sees the next one).
 * Steps end exactly on the stops (input jumps and the end); kinks inside a step are left to the
 * error control. Outputs between steps come from cubic Hermite interpolation of (x, f) at the
 * step's ends (error O(h^4), the order of the method); f at the end of a step with outputs comes from
 * the next step's Jacobian evaluation, made there and then, unless the inputs jump at that time.
 * The model functions are CasADi-generated C (rhs: t, x, c, p -> f; jac: t, x, c, p -> dense
 * df/dx column-major, df/dt, and f at the same point, which shares their subexpressions).
 */
#include <math.h>
#include <string.h>
#include <stdlib.h>

typedef long long int casadi_int;
int myodyn_rhs(const double** arg, double** res, casadi_int* iw, double* w, int mem);
int myodyn_jac(const double** arg, double** res, casadi_int* iw, double* w, int mem);
int myodyn_rhs_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);
int myodyn_jac_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);

#define GAM (1.0 / 2.0)
#define A21 2.0
#define A31 (48.0 / 25.0)
#define A32 (6.0 / 25.0)
#define C21 (-8.0)
#define C31 (372.0 / 25.0)
#define C32 (12.0 / 5.0)
#define C41 (-112.0 / 125.0)
#define C42 (-54.0 / 125.0)
#define C43 (-2.0 / 5.0)
#define B1 (19.0 / 9.0)
#define B2 (1.0 / 2.0)
#define B3 (25.0 / 108.0)
#define B4 (125.0 / 108.0)
#define E1 (17.0 / 54.0)
#define E2 (7.0 / 36.0)
#define E3 0.0
#define E4 (125.0 / 108.0)
#define C1X (1.0 / 2.0)
#define C2X (-3.0 / 2.0)
#define C3X (121.0 / 50.0)
#define C4X (29.0 / 250.0)
#define A2X 1.0
#define A3X (3.0 / 5.0)
#define SAFETY 0.9
#define GROW 4.0
#define SHRINK 0.2

typedef struct {
    const double *c, *p, *seg_t, *seg_c;
    int nseg, nc, cursor;
    casadi_int *iw;
    double *w;
    const double **arg;
    double **res;
} ctx_t;

/* coefficients for time t: the segment with seg_t[k] <= t < seg_t[k+1] (right) or
 * seg_t[k] < t <= seg_t[k+1] (left), clamped to the first and last segments */
static void pick_segment(ctx_t* k, double t, int left) {
    int j = k->cursor;
    if (left) {
        while (j > 0 && t <= k->seg_t[j]) j--;
        while (j < k->nseg - 1 && t > k->seg_t[j + 1]) j++;
    } else {
        while (j > 0 && t < k->seg_t[j]) j--;
        while (j < k->nseg - 1 && t >= k->seg_t[j + 1]) j++;
    }
    k->cursor = j;
    k->c = k->seg_c + (size_t)j * k->nc;
}

static void rhs(ctx_t* k, double t, const double* x, double* f) {
    k->arg[0] = &t; k->arg[1] = x; k->arg[2] = k->c; k->arg[3] = k->p;
    k->res[0] = f;
    myodyn_rhs(k->arg, k->res, k->iw, k->w, 0);
}

/* the Jacobians and, in the same evaluation (shared subexpressions), f itself */
static void jac(ctx_t* k, double t, const double* x, double* J, double* dfdt, double* f) {
    k->arg[0] = &t; k->arg[1] = x; k->arg[2] = k->c; k->arg[3] = k->p;
    k->res[0] = J; k->res[1] = dfdt; k->res[2] = f;
    myodyn_jac(k->arg, k->res, k->iw, k->w, 0);
}

/* work arrays for the generated functions (sized for the larger of rhs and jac) and the inputs */
static void ctx_open(ctx_t* k, int nc, const double* p, int nseg, const double* seg_t, const double* seg_c) {
    casadi_int sa, sr, siw, sw, sa2, sr2, siw2, sw2;
    myodyn_rhs_work(&sa, &sr, &siw, &sw);
    myodyn_jac_work(&sa2, &sr2, &siw2, &sw2);
    if (sa2 > sa) sa = sa2;
    if (sr2 > sr) sr = sr2;
    if (siw2 > siw) siw = siw2;
    if (sw2 > sw) sw = sw2;
    k->arg = malloc(sizeof(double*) * (sa + 4)); k->res = malloc(sizeof(double*) * (sr + 2));
    k->iw = malloc(sizeof(casadi_int) * (siw + 1)); k->w = malloc(sizeof(double) * (sw + 1));
    k->p = p; k->seg_t = seg_t; k->seg_c = seg_c; k->nseg = nseg; k->nc = nc; k->cursor = 0; k->c = seg_c;
}

static void ctx_close(ctx_t* k) { free(k->arg); free(k->res); free(k->iw); free(k->w); }

/* The number of states as a constant when the library is built for one system (MYODYN_NX, defined by
 * the build): the loops of lu and solve then have constant trip counts and gcc unrolls them */
#ifdef MYODYN_NX
#define N_STATES(n) MYODYN_NX
#else
#define N_STATES(n) (n)
#endif

/* LU with partial pivoting of the n x n column-major matrix a; returns 0 if singular */
static int lu(int n_arg, double* a, int* piv) {
    const int n = N_STATES(n_arg);
    for (int j = 0; j < n; j++) {
        int p = j; double big = fabs(a[j + j * n]);
        for (int i = j + 1; i < n; i++) if (fabs(a[i + j * n]) > big) { big = fabs(a[i + j * n]); p = i; }
        if (big == 0.0) return 0;
        piv[j] = p;
        if (p != j) for (int k = 0; k < n; k++) { double t = a[j + k * n]; a[j + k * n] = a[p + k * n]; a[p + k * n] = t; }
        /* the multipliers, then each later column k updated below row j (contiguous: the loop over rows
         * vectorises), skipped where the pivot row's entry is 0. Every element receives the same products
         * in the same order as row by row; a row whose multiplier is 0 now subtracts 0 u (the same value up
         * to the sign of a zero; u is finite for a finite Jacobian). arm2dof (16 states): 20 % fewer of the
         * driver's instructions; the elbow's 6 states: 8 % more of them (1-2 % of an integration) */
        double* aj = a + j * n;
        for (int i = j + 1; i < n; i++) aj[i] /= aj[j];
        for (int k = j + 1; k < n; k++) {
            double* ak = a + k * n;
            double u = ak[j];
            if (u != 0.0) for (int i = j + 1; i < n; i++) ak[i] -= aj[i] * u;
        }
    }
    return 1;
}

static void solve(int n_arg, const double* a, const int* piv, double* b) {
    const int n = N_STATES(n_arg);
    for (int j = 0; j < n; j++) { if (piv[j] != j) { double t = b[j]; b[j] = b[piv[j]]; b[piv[j]] = t; } }
    for (int i = 0; i < n; i++) { double s = b[i]; for (int k = 0; k < i; k++) s -= a[i + k * n] * b[k]; b[i] = s; }
    for (int i = n - 1; i >= 0; i--) { double s = b[i]; for (int k = i + 1; k < n; k++) s -= a[i + k * n] * b[k]; b[i] = s / a[i + i * n]; }
}

/* Where an integration stands, shared by the methods (a run may go on with another method from here):
 * time t, state x (n), the next output j_out, the step size h (s) to try next, and the counts */
typedef struct {
    double t, h;
    double* x;
    int j_out;
    long accepted, rejected, nf, nj, explicit_steps;
} run_t;

/* Rosenbrock steps from r->t (state r->x) through stops[0..nstop-1] (increasing, > r->t), writing the
 * outputs tout[j] (j >= r->j_out, tout[j] <= the last stop) into xout. Returns 0 or the status of
 * myodyn_integrate. */
static int ros4_run(ctx_t* k, int n, run_t* r, int nstop, const double* stops, int nout, const double* tout,
                    double* xout, double rtol, double atol, double hmax, long max_steps) {
    double *J = malloc(sizeof(double) * n * n * 2), *w = malloc(sizeof(double) * n * 11);
    int* piv = malloc(sizeof(int) * n);
    double *x = r->x, *f0 = w, *dfdt = w + n, *g1 = w + 2 * n, *g2 = w + 3 * n, *g3 = w + 4 * n, *g4 = w + 5 * n,
           *y = w + 6 * n, *f = w + 7 * n, *err = w + 8 * n, *xnew = w + 9 * n, *f1 = w + 10 * n;
    double* A = J + n * n;
    long accepted = r->accepted, rejected = r->rejected, nf = r->nf, nj = r->nj;
    int status = 0, j_out = r->j_out, ready = 0;
    double t = r->t, h = r->h, ready_t = 0.0;
    const double* ready_c = NULL;
    for (int s = 0; s < nstop && status == 0; s++) {
        double stop = stops[s];
        while (t < stop - 1e-13 * (1.0 + fabs(stop)) && status == 0) {
            int last = 0;
            if (h > hmax) h = hmax;
            double h_natural = h;
            if (t + h >= stop - 1e-13 * (1.0 + fabs(stop))) { h = stop - t; last = 1; }
            pick_segment(k, t, 0);
            /* (the Jacobian at this point is there already when the last step's output needed f here) */
            if (!(ready && ready_t == t && ready_c == k->c)) { jac(k, t, x, J, dfdt, f0); nj++; nf++; }
            ready = 0;
            for (;;) {
                if (accepted + rejected >= max_steps) { status = 1; break; }
                if (h < 1e-14 * (1.0 + fabs(t))) { status = 2; break; }
                pick_segment(k, t, 0);
                for (int i = 0; i < n * n; i++) A[i] = -J[i];
                for (int i = 0; i < n; i++) A[i + i * n] += 1.0 / (GAM * h);
                if (!lu(n, A, piv)) { status = 3; break; }
                for (int i = 0; i < n; i++) g1[i] = f0[i] + h * C1X * dfdt[i];
                solve(n, A, piv, g1);
                for (int i = 0; i < n; i++) y[i] = x[i] + A21 * g1[i];
                pick_segment(k, t + A2X * h, 1);
                rhs(k, t + A2X * h, y, f); nf++;
                for (int i = 0; i < n; i++) g2[i] = f[i] + h * C2X * dfdt[i] + C21 * g1[i] / h;
                solve(n, A, piv, g2);
                for (int i = 0; i < n; i++) y[i] = x[i] + A31 * g1[i] + A32 * g2[i];
                pick_segment(k, t + A3X * h, 1);
                rhs(k, t + A3X * h, y, f); nf++;
                for (int i = 0; i < n; i++) g3[i] = f[i] + h * C3X * dfdt[i] + (C31 * g1[i] + C32 * g2[i]) / h;
                solve(n, A, piv, g3);
                for (int i = 0; i < n; i++) g4[i] = f[i] + h * C4X * dfdt[i] + (C41 * g1[i] + C42 * g2[i] + C43 * g3[i]) / h;
                solve(n, A, piv, g4);
                double emax = 0.0;
                int finite = 1;
                for (int i = 0; i < n; i++) {
                    xnew[i] = x[i] + B1 * g1[i] + B2 * g2[i] + B3 * g3[i] + B4 * g4[i];
                    err[i] = E1 * g1[i] + E2 * g2[i] + E3 * g3[i] + E4 * g4[i];
                    double sc = atol + rtol * fmax(fabs(x[i]), fabs(xnew[i]));
                    double e = fabs(err[i]) / sc;
                    if (!isfinite(xnew[i]) || !isfinite(e)) finite = 0;
                    if (e > emax) emax = e;
                }
                if (finite && emax <= 1.0) {
                    accepted++;
                    double t1 = last ? stop : t + h;
                    /* outputs inside (t, t1]: Hermite interpolation with the left-limit slope at t1 */
                    if (j_out < nout && tout[j_out] <= t1 + 1e-12 * (1.0 + fabs(t1))) {
                        pick_segment(k, t1, 1);
                        const double* c_left = k->c;
                        pick_segment(k, t1, 0);
                        if (!last && k->c == c_left) {
                            /* the inputs are the same on both sides of t1: f there is the next step's f0, so
                             * the next step's Jacobian evaluation gives it (one evaluation fewer per output) */
                            jac(k, t1, xnew, J, dfdt, f1); nj++; nf++;
                            ready = 1; ready_t = t1; ready_c = k->c;
                        } else {
                            pick_segment(k, t1, 1);
                            rhs(k, t1, xnew, f1); nf++;
                        }
                        double hs = t1 - t;
                        while (j_out < nout && tout[j_out] <= t1 + 1e-12 * (1.0 + fabs(t1))) {
                            double* xo = xout + (size_t)j_out * n;
                            double th = (tout[j_out] - t) / hs;
                            if (th >= 1.0 - 1e-12) memcpy(xo, xnew, sizeof(double) * n);
                            else {
                                double h00 = (1 + 2 * th) * (1 - th) * (1 - th), h10 = th * (1 - th) * (1 - th);
                                double h01 = th * th * (3 - 2 * th), h11 = th * th * (th - 1);
                                for (int i = 0; i < n; i++)
                                    xo[i] = h00 * x[i] + h10 * hs * f0[i] + h01 * xnew[i] + h11 * hs * f1[i];
                            }
                            j_out++;
                        }
                    }
                    memcpy(x, xnew, sizeof(double) * n);
                    if (ready) memcpy(f0, f1, sizeof(double) * n);
                    t = t1;
                    double fac = emax > 1e-10 ? SAFETY * pow(emax, -0.25) : GROW;
                    double hn = h * fmin(GROW, fac);
                    /* after a step shortened to land on a stop, go on with the step the error allowed */
                    h = (last && hn >= h) ? fmax(hn, h_natural) : hn;
                    break;
                }
                rejected++;
                double fac = finite ? SAFETY * pow(emax, -1.0 / 3.0) : SHRINK;
                h *= fmax(SHRINK, fmin(fac, 0.9));
                last = 0;
            }
        }
    }
    r->t = t; r->h = h; r->j_out = j_out;
    r->accepted = accepted; r->rejected = rejected; r->nf = nf; r->nj = nj;
    free(J); free(w); free(piv);
    return status;
}

#include "explicit.c"

/* method: 0 the Rosenbrock method, 1 Dormand-Prince 5(4) only (explicit.c; status 6 where it finds the
 * problem stiff), 2 Dormand-Prince 5(4) that hands over to the Rosenbrock method for the rest of the
 * integration where it finds the problem stiff.
 * Returns 0 on success, 1 too many steps, 2 step size underflow, 3 singular matrix, 4 non-finite state,
 * 5 n is not the MYODYN_NX the library was built for, 6 stiff (method 1), 7 unknown method.
 * stops: increasing times > seg_t[0] at which a step must end (input jumps, the end time).
 * stats (STATS_LEN): [steps accepted, steps rejected, f evaluations, jacobians, last t, accepted explicit
 * steps, the time the Rosenbrock method took over (-1: never; seg_t[0]: from the start)] */
#define STATS_LEN 7
int myodyn_integrate(int method, int n, int nc, const double* x0, const double* p,
                     int nseg, const double* seg_t, const double* seg_c, int nstop, const double* stops,
                     int nout, const double* tout, double* xout,
                     double rtol, double atol, double h0, double hmax, long max_steps, double* stats) {
#ifdef MYODYN_NX
    if (n != MYODYN_NX) return 5;
#endif
    if (method < 0 || method > 2) return 7;
    ctx_t k;
    ctx_open(&k, nc, p, nseg, seg_t, seg_c);
    run_t r = {seg_t[0], h0 > 0 ? h0 : 1e-4, malloc(sizeof(double) * n), 0, 0, 0, 0, 0, 0};
    memcpy(r.x, x0, sizeof(double) * n);
    int status = 0;
    double switched = -1.0;
    while (r.j_out < nout && tout[r.j_out] <= r.t + 1e-12 * (1.0 + fabs(r.t))) {       /* outputs at the start */
        memcpy(xout + (size_t)r.j_out * n, r.x, sizeof(double) * n); r.j_out++;
    }
    if (method == 0) switched = r.t;
    else {
        status = dopri5_run(&k, n, &r, nstop, stops, nout, tout, xout, rtol, atol, hmax, max_steps);
        if (status == 6 && method == 2) {
            switched = r.t;
            status = 0;
        }
    }
    if (switched >= 0.0 && status == 0) {
        int s = 0;                 /* the stops still ahead */
        while (s < nstop && stops[s] <= r.t + 1e-13 * (1.0 + fabs(stops[s]))) s++;
        status = ros4_run(&k, n, &r, nstop - s, stops + s, nout, tout, xout, rtol, atol, hmax, max_steps);
    }
    stats[0] = (double)r.accepted; stats[1] = (double)r.rejected; stats[2] = (double)r.nf; stats[3] = (double)r.nj;
    stats[4] = r.t; stats[5] = (double)r.explicit_steps; stats[6] = switched;
    ctx_close(&k); free(r.x);
    return status;
}

/* Classical fixed-step Runge-Kutta (RK4) with step h from seg_t[0] to tout[nout-1]; the inputs at
 * each stage time come from their segment (left limit at a step's end). Outputs must lie on the
 * step grid (checked by the caller). Returns 0. stats: [steps, f evaluations]. */
int myodyn_rk4(int n, int nc, const double* x0, const double* p, int nseg, const double* seg_t,
               const double* seg_c, int nout, const double* tout, double* xout, double h, double* stats) {
    ctx_t k;
    ctx_open(&k, nc, p, nseg, seg_t, seg_c);
    double* x = malloc(sizeof(double) * n * 6);
    double *k1 = x + n, *k2 = x + 2 * n, *k3 = x + 3 * n, *k4 = x + 4 * n, *y = x + 5 * n;
    memcpy(x, x0, sizeof(double) * n);
    double t0 = seg_t[0];
    long steps = (long)llround((tout[nout - 1] - t0) / h), nf = 0;
    int j_out = 0;
    while (j_out < nout && tout[j_out] <= t0 + 0.5 * h) { memcpy(xout + (size_t)j_out * n, x, sizeof(double) * n); j_out++; }
    for (long s = 0; s < steps; s++) {
        double t = t0 + s * h;
        pick_segment(&k, t, 0); rhs(&k, t, x, k1);
        for (int i = 0; i < n; i++) y[i] = x[i] + 0.5 * h * k1[i];
        pick_segment(&k, t + 0.5 * h, 1); rhs(&k, t + 0.5 * h, y, k2);
        for (int i = 0; i < n; i++) y[i] = x[i] + 0.5 * h * k2[i];
        rhs(&k, t + 0.5 * h, y, k3);
        for (int i = 0; i < n; i++) y[i] = x[i] + h * k3[i];
        pick_segment(&k, t + h, 1); rhs(&k, t + h, y, k4);
        for (int i = 0; i < n; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        nf += 4;
        double t1 = t0 + (s + 1) * h;
        while (j_out < nout && tout[j_out] <= t1 + 0.5 * h) { memcpy(xout + (size_t)j_out * n, x, sizeof(double) * n); j_out++; }
    }
    stats[0] = (double)steps; stats[1] = (double)nf;
    ctx_close(&k); free(x);
    return 0;
}

/* Many integrations of the same system in one call: case i starts from X0[i*n..] with parameters
 * P[i*np..] and shares the inputs, stops and output times; its outputs go to XOUT[i*nout*n..]
 * (row-major (nout, n) per case), its stats to STATS[STATS_LEN*i..] and its status (as myodyn_integrate)
 * to STATUS[i]. A failed case does not stop the others. Returns the number of failed cases.
 * Thread-safe: every case has its own work arrays, so callers may run disjoint ranges of cases
 * in parallel threads. */
int myodyn_integrate_batch(int method, int ncase, int n, int nc, int np, const double* X0, const double* P,
                           int nseg, const double* seg_t, const double* seg_c, int nstop, const double* stops,
                           int nout, const double* tout, double* XOUT,
                           double rtol, double atol, double h0, double hmax, long max_steps,
                           double* STATS, int* STATUS) {
    int failed = 0;
    for (int i = 0; i < ncase; i++) {
        STATUS[i] = myodyn_integrate(method, n, nc, X0 + (size_t)i * n, P + (size_t)i * np, nseg, seg_t, seg_c, nstop, stops,
                                     nout, tout, XOUT + (size_t)i * nout * n, rtol, atol, h0, hmax, max_steps,
                                     STATS + (size_t)i * STATS_LEN);
        failed += STATUS[i] != 0;
    }
    return failed;
}
