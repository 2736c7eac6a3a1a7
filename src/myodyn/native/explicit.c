/* Explicit Runge-Kutta integration for the non-stiff stretches of x' = f(t, x, c, p), written for myodyn;
 * the build includes this file into rosenbrock.c, whose ctx_t, pick_segment, rhs and run_t it uses.
 *
 * Method: Dormand & Prince (1980) 5(4), "RK5(4)7M": seven stages, the last at the step's end and reused as
 * the next step's first (FSAL), so six evaluations of f per step; the fifth-order solution is kept (local
 * extrapolation) and the embedded fourth-order one gives the error estimate. Error control as the
 * Rosenbrock method's: max_i |err_i| / (atol + rtol max(|x_i|, |x_new,i|)) <= 1; step size by Hairer's
 * stabilised controller (exponent 0.2 - 0.75 beta, beta = 0.04; no growth right after a rejection).
 * Outputs between steps: the method's continuous extension of order 4 (Dormand & Prince 1986; the form in
 * Hairer, Norsett & Wanner, Solving Ordinary Differential Equations I, 2nd ed., II.6), from the stages of
 * the step, no further evaluation of f.
 * Inputs and stops follow the Rosenbrock method's conventions (a stage time inside or at the end of a step
 * takes the left segment; steps end exactly on the stops; f at the start of a step after a stop is
 * evaluated anew, the inputs may jump there). Unlike the Rosenbrock method, steps also end on every segment
 * boundary (the inputs' kinks: a sampled excitation's samples): across a kink the embedded error estimate
 * misses most of the error (measured on the rigid-tendon models with excitation files sampled every 5 ms, at
 * rtol 1e-6: joint angles 0.3-3.8x OpenSim's accuracy-1e-5 error when steps crossed the samples; ending
 * the steps there, within the Rosenbrock method's error).
 * Tolerances: the method runs at DP_TOLERANCE times the rtol and atol it is given. Its embedded estimate
 * (weights that differ by 1e-2..5e-2 from the solution's) sees little of the low-order error a kink of f in
 * the state makes inside a step (Thelen's and Millard's curves, the joint limits): at the same tolerances its
 * joint angles were 1-3x further from a tight reference than the Rosenbrock method's (2 s, the six excitation
 * files, the elbow1dof models and arm2dof_RigidTendonMuscle, default tolerances; the largest error over each
 * model's six cases); at 0.3 times them 0.2-2.5x (0.2-1.5x but for the Millard elbow's ramps), the whole
 * simulate call still in 53-95 % of its CPU time with the Rosenbrock method.
 * Stiffness detection (Hairer, Norsett & Wanner I, IV.2 and their DOPRI5): after an accepted step,
 * h |lambda| ~ h ||k7 - k6|| / ||x_new - y6|| (two evaluations at the step's end, at points y6 and x_new);
 * above 3.25 (the stability boundary is near 3.3 on the negative real axis) the step was limited by
 * stability, not accuracy. 15 such steps without 6 in a row below it: the run stops with status 6 at the
 * last accepted step, for the Rosenbrock method to go on from there.
 */

#define DP_C2 (1.0 / 5.0)
#define DP_C3 (3.0 / 10.0)
#define DP_C4 (4.0 / 5.0)
#define DP_C5 (8.0 / 9.0)
#define DP_A21 (1.0 / 5.0)
#define DP_A31 (3.0 / 40.0)
#define DP_A32 (9.0 / 40.0)
#define DP_A41 (44.0 / 45.0)
#define DP_A42 (-56.0 / 15.0)
#define DP_A43 (32.0 / 9.0)
#define DP_A51 (19372.0 / 6561.0)
#define DP_A52 (-25360.0 / 2187.0)
#define DP_A53 (64448.0 / 6561.0)
#define DP_A54 (-212.0 / 729.0)
#define DP_A61 (9017.0 / 3168.0)
#define DP_A62 (-355.0 / 33.0)
#define DP_A63 (46732.0 / 5247.0)
#define DP_A64 (49.0 / 176.0)
#define DP_A65 (-5103.0 / 18656.0)
#define DP_A71 (35.0 / 384.0)
#define DP_A73 (500.0 / 1113.0)
#define DP_A74 (125.0 / 192.0)
#define DP_A75 (-2187.0 / 6784.0)
#define DP_A76 (11.0 / 84.0)
/* the fifth-order weights (the seventh stage's row) less the fourth-order ones */
#define DP_E1 (71.0 / 57600.0)
#define DP_E3 (-71.0 / 16695.0)
#define DP_E4 (71.0 / 1920.0)
#define DP_E5 (-17253.0 / 339200.0)
#define DP_E6 (22.0 / 525.0)
#define DP_E7 (-1.0 / 40.0)
/* the continuous extension's last coefficient vector */
#define DP_D1 (-12715105075.0 / 11282082432.0)
#define DP_D3 (87487479700.0 / 32700410799.0)
#define DP_D4 (-10690763975.0 / 1880347072.0)
#define DP_D5 (701980252875.0 / 199316789632.0)
#define DP_D6 (-1453857185.0 / 822651844.0)
#define DP_D7 (69997945.0 / 29380423.0)
#define DP_TOLERANCE 0.3
#define DP_BETA 0.04
#define DP_SAFETY 0.9
#define DP_GROW 10.0
#define DP_SHRINK 0.2
#define DP_STIFF_HLAMBDA 3.25
#define DP_STIFF_STEPS 15
#define DP_NONSTIFF_STEPS 6

/* the first segment boundary after t (inside the table, not its ends), +inf if none */
static double next_break(ctx_t* k, double t) {
    int j = k->cursor;
    double tol = 1e-13 * (1.0 + fabs(t));
    while (j > 1 && k->seg_t[j - 1] > t + tol) j--;
    while (j < k->nseg && k->seg_t[j] <= t + tol) j++;
    return (j >= 1 && j < k->nseg) ? k->seg_t[j] : INFINITY;
}

/* Dormand-Prince steps from r->t (state r->x) through stops[0..nstop-1], outputs as ros4_run. Returns 0,
 * a status of myodyn_integrate (1, 2), or 6: stiff, r at the last accepted step. */
static int dopri5_run(ctx_t* k, int n, run_t* r, int nstop, const double* stops, int nout, const double* tout,
                      double* xout, double rtol, double atol, double hmax, long max_steps) {
    double* w = malloc(sizeof(double) * n * 10);
    double *k1 = w, *k2 = w + n, *k3 = w + 2 * n, *k4 = w + 3 * n, *k5 = w + 4 * n, *k6 = w + 5 * n,
           *k7 = w + 6 * n, *y = w + 7 * n, *xnew = w + 8 * n, *dense = w + 9 * n;
    double* x = r->x;
    long accepted = r->accepted, rejected = r->rejected, nf = r->nf, explicit_steps = r->explicit_steps;
    int status = 0, j_out = r->j_out, have_k1 = 0, after_reject = 0, stiff_steps = 0, calm_steps = 0;
    double t = r->t, h = r->h, facold = 1e-4;
    rtol *= DP_TOLERANCE; atol *= DP_TOLERANCE;
    for (int s = 0; s < nstop && status == 0; s++) {
        double stop = stops[s];
        while (t < stop - 1e-13 * (1.0 + fabs(stop)) && status == 0) {
            int last = 0;
            if (h > hmax) h = hmax;
            double h_natural = h, end = stop;
            double kink = next_break(k, t);
            if (kink < stop) end = kink;
            if (t + h >= end - 1e-13 * (1.0 + fabs(end))) { h = end - t; last = end == stop ? 1 : 2; }
            if (!have_k1) { pick_segment(k, t, 0); rhs(k, t, x, k1); nf++; have_k1 = 1; }
            for (;;) {
                if (accepted + rejected >= max_steps) { status = 1; break; }
                if (h < 1e-14 * (1.0 + fabs(t))) { status = 2; break; }
                double t1 = last ? end : t + h;
                for (int i = 0; i < n; i++) y[i] = x[i] + h * DP_A21 * k1[i];
                pick_segment(k, t + DP_C2 * h, 1); rhs(k, t + DP_C2 * h, y, k2);
                for (int i = 0; i < n; i++) y[i] = x[i] + h * (DP_A31 * k1[i] + DP_A32 * k2[i]);
                pick_segment(k, t + DP_C3 * h, 1); rhs(k, t + DP_C3 * h, y, k3);
                for (int i = 0; i < n; i++) y[i] = x[i] + h * (DP_A41 * k1[i] + DP_A42 * k2[i] + DP_A43 * k3[i]);
                pick_segment(k, t + DP_C4 * h, 1); rhs(k, t + DP_C4 * h, y, k4);
                for (int i = 0; i < n; i++)
                    y[i] = x[i] + h * (DP_A51 * k1[i] + DP_A52 * k2[i] + DP_A53 * k3[i] + DP_A54 * k4[i]);
                pick_segment(k, t + DP_C5 * h, 1); rhs(k, t + DP_C5 * h, y, k5);
                for (int i = 0; i < n; i++)
                    y[i] = x[i] + h * (DP_A61 * k1[i] + DP_A62 * k2[i] + DP_A63 * k3[i] + DP_A64 * k4[i] + DP_A65 * k5[i]);
                pick_segment(k, t1, 1); rhs(k, t1, y, k6);
                for (int i = 0; i < n; i++)
                    xnew[i] = x[i] + h * (DP_A71 * k1[i] + DP_A73 * k3[i] + DP_A74 * k4[i] + DP_A75 * k5[i] + DP_A76 * k6[i]);
                rhs(k, t1, xnew, k7);
                nf += 6;
                double emax = 0.0;
                int finite = 1;
                for (int i = 0; i < n; i++) {
                    double err = h * (DP_E1 * k1[i] + DP_E3 * k3[i] + DP_E4 * k4[i] + DP_E5 * k5[i] + DP_E6 * k6[i]
                                      + DP_E7 * k7[i]);
                    double e = fabs(err) / (atol + rtol * fmax(fabs(x[i]), fabs(xnew[i])));
                    if (!isfinite(xnew[i]) || !isfinite(e) || !isfinite(k7[i])) finite = 0;
                    if (e > emax) emax = e;
                }
                /* Hairer's controller: fac11 = err^(0.2 - 0.75 beta), the new step h / (fac11 / facold^beta / safety) */
                double fac11 = finite ? pow(emax, 0.2 - 0.75 * DP_BETA) : 0.0;
                if (finite && emax <= 1.0) {
                    accepted++; explicit_steps++;
                    double num = 0.0, den = 0.0;
                    for (int i = 0; i < n; i++) {
                        double a = k7[i] - k6[i], b = xnew[i] - y[i];
                        num += a * a; den += b * b;
                    }
                    int stiff = 0;
                    if (den > 0.0 && h * sqrt(num / den) > DP_STIFF_HLAMBDA) {
                        calm_steps = 0;
                        if (++stiff_steps == DP_STIFF_STEPS) stiff = 1;
                    } else if (++calm_steps == DP_NONSTIFF_STEPS) stiff_steps = 0;
                    if (j_out < nout && tout[j_out] <= t1 + 1e-12 * (1.0 + fabs(t1))) {
                        double hs = t1 - t;
                        for (int i = 0; i < n; i++)
                            dense[i] = hs * (DP_D1 * k1[i] + DP_D3 * k3[i] + DP_D4 * k4[i] + DP_D5 * k5[i] + DP_D6 * k6[i]
                                             + DP_D7 * k7[i]);
                        while (j_out < nout && tout[j_out] <= t1 + 1e-12 * (1.0 + fabs(t1))) {
                            double* xo = xout + (size_t)j_out * n;
                            double th = (tout[j_out] - t) / hs, th1 = 1.0 - th;
                            if (th >= 1.0 - 1e-12) memcpy(xo, xnew, sizeof(double) * n);
                            else
                                for (int i = 0; i < n; i++) {
                                    double d = xnew[i] - x[i], b = hs * k1[i] - d;
                                    xo[i] = x[i] + th * (d + th1 * (b + th * ((d - hs * k7[i] - b) + th1 * dense[i])));
                                }
                            j_out++;
                        }
                    }
                    memcpy(x, xnew, sizeof(double) * n);
                    { double* tmp = k1; k1 = k7; k7 = tmp; }     /* FSAL: f at the new point */
                    have_k1 = last != 1;                         /* after a stop the inputs may jump */
                    t = t1;
                    double fac = fmax(1.0 / DP_GROW, fmin(1.0 / DP_SHRINK, fac11 / pow(facold, DP_BETA) / DP_SAFETY));
                    double hn = h / fac;
                    if (after_reject && hn > h) hn = h;
                    facold = fmax(emax, 1e-4);
                    after_reject = 0;
                    h = (last && hn >= h) ? fmax(hn, h_natural) : hn;
                    if (stiff) status = 6;
                    break;
                }
                rejected++;
                after_reject = 1;
                h *= finite ? 1.0 / fmin(1.0 / DP_SHRINK, fac11 / DP_SAFETY) : DP_SHRINK;
                last = 0;
            }
        }
    }
    r->t = t; r->h = h; r->j_out = j_out;
    r->accepted = accepted; r->rejected = rejected; r->nf = nf; r->explicit_steps = explicit_steps;
    free(w);
    return status;
}
