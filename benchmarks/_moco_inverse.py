#!/usr/bin/env python3
"""OpenSim side of benchmarks/inverse_vs_moco.py: MocoInverse on a model and a motion (imports OpenSim
only; run it in its own process, OpenSim's bundled CasADi cannot share one with the casadi wheel).

    python _moco_inverse.py MODEL.osim MOTION.mot [--mesh-interval 0.02] [--cutoff 6|none] [--tol 1e-3]
                            [--reserves 0] [--replace-dgf] [--tendon file|implicit|rigid] [--activations] [--max-iter 3000] [--out SOL.sto]

Set-up (OpenSim 4.6):
* ``ModelProcessor(MODEL.osim)``, plus ``ModOpReplaceMusclesWithDeGrooteFregly2016()`` with
  ``--replace-dgf``, ``ModOpTendonComplianceDynamicsModeDGF("implicit")`` with ``--tendon implicit``,
  ``ModOpIgnoreTendonCompliance()`` with ``--tendon rigid``, and ``ModOpAddReserves(R)`` with ``--reserves R`` (R > 0, optimal force N m);
* ``TableProcessor(MOTION.mot) | TabOpUseAbsoluteStateNames()`` (column ``elbow_flexion`` to
  ``/jointset/elbow/elbow_flexion/value``; inDegrees=yes is converted to radians by MocoInverse), then
  ``| TabOpLowPassFilter(cutoff)`` unless ``--cutoff none``; MocoInverse prescribes the coordinates
  with a PositionMotion of GCV splines through the table, so speeds and accelerations are the
  spline's derivatives;
* ``set_mesh_interval`` (0.02 s: 75 intervals over 1.5 s), ``set_convergence_tolerance`` and
  ``set_constraint_tolerance`` (``--tol``, MocoInverse's default 1e-3),
  ``set_minimize_sum_squared_activations`` (``--activations``), ``set_max_iterations``.
MocoInverse itself (MocoInverse.cpp) adds: MocoControlGoal on all controls (excitations, reserves at
``reserves_weight`` 1), MocoInitialActivationGoal (initial activation = initial excitation),
MocoCasADiSolver with its default transcription (Hermite-Simpson), implicit multibody dynamics,
controls not interpolated at the midpoints, finite differences (forward) for derivatives.

Prints one JSON line: ``wall_s`` (MocoInverse.solve(), the model processing and problem set-up
included, as a user calling it sees), ``cpu_s`` (its process CPU time, all threads), ``total_s`` (the process from reading the model on),
``status``, ``success``, ``iterations``, ``objective``, ``n_times`` (mesh points and Hermite-Simpson midpoints); writes the MocoSolution
(states, controls) to SOL.sto.
"""
import argparse
import json
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("model")
    ap.add_argument("motion")
    ap.add_argument("--mesh-interval", type=float, default=0.02)
    ap.add_argument("--cutoff", default="6", help="low-pass cutoff, Hz, or 'none'")
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--reserves", type=float, default=0.0)
    ap.add_argument("--replace-dgf", action="store_true")
    ap.add_argument("--activations", action="store_true")
    ap.add_argument("--tendon", choices=("file", "implicit", "rigid"), default="file",
                    help="file: as the model says (DeGroote: explicit tendon-force state); implicit: "
                         "ModOpTendonComplianceDynamicsModeDGF('implicit'); rigid: ModOpIgnoreTendonCompliance()")
    ap.add_argument("--max-iter", type=int, default=3000)
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    import opensim as osim
    osim.Logger.removeFileSink()           # no opensim.log in the working directory
    osim.Logger.setLevelString("error")
    mp = osim.ModelProcessor(a.model)
    if a.replace_dgf:
        mp.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
    if a.tendon == "implicit":
        mp.append(osim.ModOpTendonComplianceDynamicsModeDGF("implicit"))
    elif a.tendon == "rigid":
        mp.append(osim.ModOpIgnoreTendonCompliance())
    if a.reserves > 0:
        mp.append(osim.ModOpAddReserves(a.reserves))
    tp = osim.TableProcessor(a.motion)
    tp.append(osim.TabOpUseAbsoluteStateNames())
    if a.cutoff.lower() != "none":
        tp.append(osim.TabOpLowPassFilter(float(a.cutoff)))
    inv = osim.MocoInverse()
    inv.setModel(mp)
    inv.setKinematics(tp)
    inv.set_kinematics_allow_extra_columns(True)
    inv.set_mesh_interval(a.mesh_interval)
    inv.set_convergence_tolerance(a.tol)
    inv.set_constraint_tolerance(a.tol)
    inv.set_minimize_sum_squared_activations(a.activations)
    inv.set_max_iterations(a.max_iter)
    t0, c0 = time.perf_counter(), time.process_time()
    result = inv.solve()                   # keep it: getMocoSolution() is a reference into it
    sol = result.getMocoSolution()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    success = bool(sol.success())
    if not success:
        sol.unseal()
    if a.out:
        sol.write(a.out)
    print(json.dumps({"wall_s": wall, "cpu_s": cpu, "total_s": time.perf_counter() - t_start, "status": sol.getStatus(),
                      "success": success, "iterations": sol.getNumIterations(), "objective": sol.getObjective(),
                      "n_times": int(sol.getNumTimes())}))


if __name__ == "__main__":
    main()
