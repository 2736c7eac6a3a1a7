"""The forward integrators' default tolerances (one place: simulate, the CLI, studies).

Chosen on 52 cases: the eight elbow1dof_*/arm2dof_* models under six excitation histories (bursts, sines,
ramps, steps, EMG-like envelopes, co-contraction; benchmarks/vs_opensim.py) and arm26 with all six muscles
under four (tests/test_arm26_compiled.py). rtol 1e-6 / atol 1e-8 keeps the joint angles at least as close to
OpenSim's accuracy-1e-8 answer as OpenSim's own default (accuracy 1e-5) on every elbow/arm2dof case, the
closest at 0.55 of OpenSim's error (tests/reference/opensim/accuracy_1e-5.csv;
tests/test_opensim_agreement.py::test_defaults_within_opensims_own_error holds it), and arm26 within 5.6e-4 deg.
With the default method (myodyn.Rosenbrock(method="auto"): Dormand-Prince 5(4) at 0.3 times these tolerances,
handing over to the Rosenbrock method where it finds the problem stiff, the Rosenbrock method throughout on models
whose paths wrap, e.g. arm26) the closest of the 48 is at 0.37 of OpenSim's error (elbow1dof_Thelen2003Muscle,
sines; measured 2026-12-18). Looser pairs tried (with the Rosenbrock method): 3e-6 / 1e-8 (26 % fewer steps) stays within OpenSim's error on the 48, but on arm26's
steps case its steps sample a glitch of TRIlong's path differently (a pose near t = 0.34 s where the wrapped
length jumps: OpenSim's own reference shows 109 N of tendon force there for one sample between 26 N
neighbours) and the arm ends 0.088 deg away (4.2e-4 deg at 2e-6); 1e-5 / 1e-7 exceeds OpenSim's error on
6 of the 48, 1e-6 / 1e-6 on 1.
"""

DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-8
