#!/usr/bin/env python3
"""Small OpenSim 4.6 models whose path crosses a WrapEllipsoid, and OpenSim's path lengths over a pose grid.

    /work/venv/bin/python tests/reference/make_ellipsoid_variants.py [--out DIR] [--only NAME ...]

Imports opensim and pandas only (never myodyn or casadi: the opensim wheel's bundled CasADi cannot
share a process with the casadi wheel, see docs/opensim-formulas.md section 6).

Each variant (VARIANTS below) is one body ``arm`` on a PinJoint ``pin`` about ground z (joint frames at
the origins, coordinate ``q``), and one PathActuator ``act`` with two path points: ``origin`` in ground
and ``insertion`` on the arm, so their ground positions are ``origin`` and Rz(q) ``insertion``. A
WrapEllipsoid (translation, xyz_body_rotation, dimensions, quadrant) is attached to ground or to the
arm and used by one PathWrap (method hybrid, range -1 -1). OpenSim runs without a visualizer.

Writes into tests/reference/ellipsoid/ (default), per variant NAME:

* NAME.csv: at Q (degrees in the column ``q_deg``, radians in ``q``): GeometryPath.getLength
  (``length``), GeometryPath.computeMomentArm about q (``moment_arm``, m), the number of points of
  getCurrentPath (``path_points``: 4 when wrapped, 2 when not),
  the two PathWrapPoints in ground (``r1_x`` ... ``r2_z``, NaN when not wrapped) and the second
  point's wrap length (``arc``, the surface path between them, NaN when not wrapped);
* variants.json: every variant's geometry, so the tests build the same configurations;
* arm26_BIClong.csv, arm26_TRIlong.csv: arm26.osim (its own ellipsoids BIClonghh, quadrant -y, and
  TRIlonghh, quadrant z, on r_humerus) over a grid of r_shoulder_elev and r_elbow_flex (``shoulder``,
  ``elbow``, rad), TRIlong's two cylinders (TRI, TRIlongglen) made inactive so that its ellipsoid is
  its only wrap: whether the ellipsoid wraps, the ends of the segment it wraps (``p1_*``, ``p2_*``:
  the current path's neighbours of the ellipsoid's wrap points; for BIClong, whose PathWrap has
  range 2 3, points 2 and 3 when it does not wrap; TRIlong rows only where it wraps), its tangent
  points (``r1_*``, ``r2_*``) and ``arc``, all in the ellipsoid's frame (m), and the muscle's length.
"""
import argparse
import json
import math
from pathlib import Path

import opensim as osim
import pandas as pd

HERE = Path(__file__).resolve().parent
ARM26 = HERE.parents[1] / "src" / "myodyn" / "models" / "arm26.osim"   # the shipped copy
# deg: every 6 deg round the circle, every 1 deg where the paths wrap
GRID = sorted({float(d) for d in range(-180, 180, 6)} | {float(d) for d in range(-110, 31)})
FINE = [-30.0 + 0.25 * k for k in range(241)]          # -30 .. 30 deg

# name: geometry (lengths in m, angles in rad); "frame": the body that holds the ellipsoid
VARIANTS = {
    # all points in the plane z = 0: OpenSim's closest-point routines take their 2D special cases
    "planar_all": dict(frame="ground", dimensions=(0.03, 0.02, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
                       quadrant="all", origin=(-0.1, 0.01, 0.0), insertion=(0.1, 0.01, 0.0), grid=GRID),
    "all": dict(frame="ground", dimensions=(0.03, 0.02, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
                quadrant="all", origin=(-0.1, 0.01, 0.012), insertion=(0.1, 0.008, -0.01), grid=GRID),
    "all_fine": dict(frame="ground", dimensions=(0.03, 0.02, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
                     quadrant="all", origin=(-0.1, 0.01, 0.012), insertion=(0.1, 0.008, -0.01), grid=FINE),
    "neg_y": dict(frame="ground", dimensions=(0.03, 0.02, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
                  quadrant="-y", origin=(-0.1, 0.004, 0.01), insertion=(0.1, 0.003, -0.006), grid=GRID),
    "x": dict(frame="ground", dimensions=(0.02, 0.03, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
              quadrant="x", origin=(-0.02, 0.1, 0.006), insertion=(0.1, 0.0, -0.004), grid=GRID),
    "z": dict(frame="ground", dimensions=(0.03, 0.02, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
              quadrant="z", origin=(-0.1, 0.006, -0.012), insertion=(0.1, 0.002, 0.004), grid=GRID),
    "sphere_plane": dict(frame="ground", dimensions=(0.02, 0.02, 0.02), translation=(0, 0, 0), rotation=(0, 0, 0),
                         quadrant="all", origin=(-0.1, 0.006, 0.0), insertion=(0.1, 0.004, 0.0), grid=GRID),
    "sphere": dict(frame="ground", dimensions=(0.02, 0.02, 0.02), translation=(0, 0, 0), rotation=(0, 0, 0),
                   quadrant="all", origin=(-0.1, 0.004, 0.01), insertion=(0.1, 0.006, -0.012), grid=GRID),
    "rotated_arm": dict(frame="arm", dimensions=(0.025, 0.018, 0.03), translation=(0.005, -0.004, 0.003),
                        rotation=(0.3, -0.5, 0.8), quadrant="-y", origin=(-0.1, 0.02, 0.01),
                        insertion=(0.1, -0.01, -0.005), grid=GRID),
    "tri_z": dict(frame="ground", dimensions=(0.035, 0.02, 0.02), translation=(-0.0078, -0.0041, -0.0014),
                  rotation=(3.00162, -0.853466, 2.57419), quadrant="z", origin=(-0.1, 0.01, 0.005),
                  insertion=(0.1, -0.006, -0.004), grid=GRID),
    "bic_neg_y": dict(frame="arm", dimensions=(0.025, 0.02, 0.02), translation=(0.0033, 0.0073, 0.0003),
                      rotation=(-2.00434, -1.00164, 0.975465), quadrant="-y", origin=(-0.1, 0.012, -0.004),
                      insertion=(0.1, 0.01, 0.006), grid=GRID),
    # points close to the surface below the centre, quadrant +y: the wrap is sent over the top, and where the
    # near polyline turns back towards P1 or P2 OpenSim takes the far way round
    "far_y": dict(frame="ground", dimensions=(0.03, 0.02, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
                  quadrant="y", origin=(-0.027, -0.016, 0.002), insertion=(0.03, -0.017, -0.001), grid=GRID),
    "far_y_wide": dict(frame="ground", dimensions=(0.03, 0.02, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
                       quadrant="y", origin=(-0.035, -0.012, 0.004), insertion=(0.035, -0.013, -0.002), grid=GRID),
    "inside": dict(frame="ground", dimensions=(0.03, 0.02, 0.025), translation=(0, 0, 0), rotation=(0, 0, 0),
                   quadrant="all", origin=(-0.1, 0.01, 0.0), insertion=(0.01, 0.002, 0.001), grid=GRID),
}


def vec(v):
    return osim.Vec3(*[float(x) for x in v])


def build(spec):
    m = osim.Model()
    m.setName("ellipsoid_probe")
    ground = m.getGround()
    arm = osim.Body("arm", 1.0, osim.Vec3(0), osim.Inertia(0.01))
    m.addBody(arm)
    pin = osim.PinJoint("pin", ground, osim.Vec3(0), osim.Vec3(0), arm, osim.Vec3(0), osim.Vec3(0))
    m.addJoint(pin)
    coord = pin.updCoordinate()
    coord.setName("q")
    coord.setRangeMin(-2 * math.pi)
    coord.setRangeMax(2 * math.pi)
    act = osim.PathActuator()
    act.setName("act")
    m.addForce(act)
    path = act.updGeometryPath()
    path.appendNewPathPoint("origin", ground, vec(spec["origin"]))
    path.appendNewPathPoint("insertion", arm, vec(spec["insertion"]))
    ell = osim.WrapEllipsoid()
    ell.setName("ellipsoid")
    ell.set_dimensions(vec(spec["dimensions"]))
    ell.set_translation(vec(spec["translation"]))
    ell.set_xyz_body_rotation(vec(spec["rotation"]))
    ell.set_quadrant(spec["quadrant"])
    (ground if spec["frame"] == "ground" else arm).addWrapObject(ell)
    path.addPathWrap(ell)
    return m


def sweep(spec):
    m = build(spec)
    s = m.initSystem()
    coord = m.getCoordinateSet().get("q")
    path = osim.PathActuator.safeDownCast(m.getForceSet().get("act")).getGeometryPath()
    assert path.getWrapSet().getSize() == 1 and path.getWrapSet().get(0).getMethod() == 0    # hybrid
    rows = []
    for deg in spec["grid"]:
        q = math.radians(deg)
        coord.setValue(s, q)
        m.realizePosition(s)
        cp = path.getCurrentPath(s)
        r = {"q_deg": deg, "q": q, "length": path.getLength(s), "path_points": cp.getSize(),
             "moment_arm": path.computeMomentArm(s, coord)}
        wraps = [cp.get(i) for i in range(cp.getSize()) if osim.PathWrapPoint.safeDownCast(cp.get(i))]
        nan = float("nan")
        for k, key in enumerate(("r1", "r2")):
            g = wraps[k].getLocationInGround(s) if wraps else None
            for i, ax in enumerate("xyz"):
                r[f"{key}_{ax}"] = g[i] if g is not None else nan
        r["arc"] = osim.PathWrapPoint.safeDownCast(wraps[1]).getWrapLength(s) if wraps else nan
        rows.append(r)
    return pd.DataFrame(rows)


def _local(s, wrap, point_in_ground):
    """A ground point in the wrap object's frame (its body's frame, then the object's pose in it)."""
    X = wrap.getFrame().getTransformInGround(s)
    R, o = X.R(), X.p()
    pb = [sum(R.get(k, i) * (point_in_ground[k] - o[k]) for k in range(3)) for i in range(3)]
    pose = wrap.getTransform()
    Rw, t = pose.R(), pose.p()
    return [sum(Rw.get(k, i) * (pb[k] - t[k]) for k in range(3)) for i in range(3)]


def arm26(path):
    """arm26's BIClong and TRIlong over their ellipsoids (see the module docstring)."""
    out = {}
    for muscle, wrap_name in (("BIClong", "BIClonghh"), ("TRIlong", "TRIlonghh")):
        m = osim.Model(str(path))
        for body in ("base", "r_humerus"):
            wos = m.getBodySet().get(body).getWrapObjectSet()
            for i in range(wos.getSize()):
                if wos.get(i).getName() in ("TRI", "TRIlongglen"):
                    wos.get(i).set_active(False)          # TRIlong over its ellipsoid alone
        s = m.initSystem()
        shoulder, elbow = (m.getCoordinateSet().get(n) for n in ("r_shoulder_elev", "r_elbow_flex"))
        mus = m.getMuscles().get(muscle)
        gp = mus.getGeometryPath()
        wrap = m.getBodySet().get("r_humerus").getWrapObjectSet().get(wrap_name)
        rows = []
        for sh in range(-90, 181, 5):
            for el in range(0, 131, 26):
                shoulder.setValue(s, math.radians(sh), False)
                elbow.setValue(s, math.radians(el), False)
                m.assemble(s)
                m.realizePosition(s)
                cp = gp.getCurrentPath(s)
                pts = [cp.get(i) for i in range(cp.getSize())]
                ours = [i for i, p in enumerate(pts) if osim.PathWrapPoint.safeDownCast(p)
                        and osim.PathWrapPoint.safeDownCast(p).getWrapObject().getName() == wrap_name]
                r = {"shoulder": math.radians(sh), "elbow": math.radians(el), "wrapped": int(bool(ours)),
                     "length": mus.getLength(s)}
                if ours:
                    ends, tangents = (pts[ours[0] - 1], pts[ours[1] + 1]), (pts[ours[0]], pts[ours[1]])
                    r["arc"] = osim.PathWrapPoint.safeDownCast(tangents[1]).getWrapLength(s)
                elif muscle == "BIClong":
                    pps = gp.getPathPointSet()
                    ends, tangents = (pps.get(1), pps.get(2)), None
                    r["arc"] = float("nan")
                else:
                    continue
                for key, p in zip(("p1", "p2"), ends):
                    for ax, v in zip("xyz", _local(s, wrap, p.getLocationInGround(s))):
                        r[f"{key}_{ax}"] = v
                for key, k in (("r1", 0), ("r2", 1)):
                    loc = _local(s, wrap, tangents[k].getLocationInGround(s)) if tangents else [float("nan")] * 3
                    for ax, v in zip("xyz", loc):
                        r[f"{key}_{ax}"] = v
                rows.append(r)
        out[muscle] = pd.DataFrame(rows)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE / "ellipsoid"))
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--arm26", default=str(ARM26))
    a = ap.parse_args(argv)
    osim.Logger.setLevelString("error")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, spec in VARIANTS.items():
        if a.only and name not in a.only:
            continue
        df = sweep(spec)
        df.to_csv(out / f"{name}.csv", index=False, float_format="%.17g")
        print(f"{name}: wrapped at {int((df['path_points'] > 2).sum())} of {len(df)} poses")
    if (not a.only or "arm26" in a.only) and not Path(a.arm26).exists():
        raise SystemExit(f"{a.arm26} not found: arm26 references not written")
    if not a.only or "arm26" in a.only:
        for muscle, df in arm26(a.arm26).items():
            df.to_csv(out / f"arm26_{muscle}.csv", index=False, float_format="%.17g")
            print(f"arm26 {muscle}: ellipsoid wraps at {int(df['wrapped'].sum())} of {len(df)} poses")
    meta = {n: {k: v for k, v in s.items() if k != "grid"} for n, s in VARIANTS.items()}
    (out / "variants.json").write_text(json.dumps(meta, indent=1) + "\n")


if __name__ == "__main__":
    main()
