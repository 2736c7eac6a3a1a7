"""Continuation through the muscles' kinks, for the optimisers that solve for excitations.

Thelen/Winters first-order activation switches its time constant where u = a, and Thelen 2003's
force-velocity curve changes slope at v = 0 (1 + 1/A_f shortening, 2 + 2/A_f lengthening). IPOPT
does not converge on them (measured: tracking collocation and the dynamic distribution on the Thelen
and Millard elbows). The physics functions can blend each kink by 0.5 + 0.5 tanh(b x)
(``FirstOrderActivation.switch_smoothing``, ``Thelen2003Curves.fv_smoothing``; 0 is the exact rule);
an optimiser solves one NLP with b a parameter for each b of :data:`SMOOTHING_STAGES`, each stage
from the last one's solution and multipliers (:data:`WARM_START`), and replays its result on the
exact model. b = 1e3 is not sharp enough: optimal excitations run ~0.002 above the activation while
it rises, inside the blend (docs/opensim-formulas.md section 11).
"""
from __future__ import annotations

from dataclasses import replace

#: sharpness b of each stage; the last stage's solution is the result
SMOOTHING_STAGES = (10.0, 100.0, 1e3, 1e4, 1e5)

#: IPOPT options of the stages after the first: start at the last stage's solution and multipliers with a
#: small barrier. Without them the later stages took 600-800 iterations instead of 20-300; the first stage
#: with them took 1000 on the Thelen elbow (measured, tracking collocation on the Thelen and Millard elbows)
WARM_START = {"warm_start_init_point": "yes", "mu_init": 1e-4, "warm_start_bound_push": 1e-8,
              "warm_start_mult_bound_push": 1e-8, "warm_start_slack_bound_push": 1e-8}


def smoothed(m, b):
    """Muscle ``m`` with its kinks blended at sharpness b (a number or a CasADi symbol; 0: exact)."""
    act, cur = m.activation, m.curves
    if hasattr(act, "switch_smoothing"):
        act = replace(act, switch_smoothing=b)
    if hasattr(cur, "fv_smoothing"):
        cur = replace(cur, fv_smoothing=b)
    return replace(m, activation=act, curves=cur)


def has_kinks(model):
    """Whether a muscle of ``model`` has a kink :func:`smoothed` blends."""
    return any(hasattr(m.activation, "switch_smoothing") or hasattr(m.curves, "fv_smoothing") for m in model.muscles)


#: excitation-rate weight (s) of w int sum (de/dt)^2 dt that optimisers give models with first-order
#: activation (``rate_weight="auto"``): with activation faster than deactivation, the least int e^2 that
#: holds an activation level is a train of pulses (a pulse a third of the time costs 25 % less than a
#: constant excitation when tau_act = tau_deact / 4), so the exact optimum chatters; this weight smooths it
#: (tracking: 1e-5 still leaves 0.7-1.1 deg replay errors, 1e-4 gives smooth excitations with the rate term
#: ~6 % of the objective; the dynamic distribution on a 15 ms mesh: 3758 IPOPT iterations without it)
RATE_WEIGHT_KINKED = 1e-4


def auto_rate_weight(model) -> float:
    """The excitation-rate weight (s) ``"auto"`` stands for: :data:`RATE_WEIGHT_KINKED` for a model with
    first-order activation, 0 otherwise (De Groote 2016's smooth activation)."""
    return RATE_WEIGHT_KINKED if any(m.activation.kind == "first_order" for m in model.muscles) else 0.0
