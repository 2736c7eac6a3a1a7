#!/usr/bin/env python3
"""OpenSim 4.6's musculotendon lengths and moment arms of arm2dof and arm26 over a grid of poses.

    python tests/reference/make_pose_grid.py [--out DIR]   (imports OpenSim only; writes into DIR, default
        opensim/: arm2dof_pose_grid.csv, arm26_pose_grid.csv, arm26_TRIlong_grid.csv)

Poses: the two coordinates (shoulder, elbow) each on 7 values across their ranges; per muscle
Muscle.getLength and computeMomentArm for both coordinates (the geometry is the same in the
four arm2dof files; the Thelen one is used). arm26: every muscle.

arm26_TRIlong_grid.csv: TRIlong (three wraps OpenSim iterates against each other) on a finer grid,
the shoulder every 15 deg over its range (19 values) and the elbow on 9 values over its range, with
the number of points of its current path (2 more per wrap on it), all digits.
"""
import argparse
from pathlib import Path

import numpy as np
import opensim as osim

HERE = Path(__file__).resolve().parent
MODELS = HERE.parents[2] / "shared" / "models"
GRIDS = {"arm2dof_pose_grid.csv": MODELS / "arm2dof_Thelen2003Muscle.osim", "arm26_pose_grid.csv": MODELS / "arm26.osim"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE / "opensim"))
    out = Path(ap.parse_args(argv).out)
    out.mkdir(parents=True, exist_ok=True)
    osim.Logger.setLevelString("error")
    for name, path in GRIDS.items():
        write_grid(path, out / name)
    write_muscle_grid(MODELS / "arm26.osim", "TRIlong", (19, 9), out / "arm26_TRIlong_grid.csv")


def write_muscle_grid(path, muscle, sizes, out):
    model = osim.Model(str(path))
    state = model.initSystem()
    coords = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
    m = model.getMuscles().get(muscle)
    gp = osim.GeometryPath.safeDownCast(m.getGeometryPath())
    header = [c.getName() for c in coords] + [f"/forceset/{muscle}|length"]
    header += [f"/forceset/{muscle}|moment_arm_{c.getName()}" for c in coords] + [f"/forceset/{muscle}|path_points"]
    rows = []
    for a in np.linspace(coords[0].getRangeMin(), coords[0].getRangeMax(), sizes[0]):
        for b in np.linspace(coords[1].getRangeMin(), coords[1].getRangeMax(), sizes[1]):
            coords[0].setValue(state, a, False)
            coords[1].setValue(state, b, True)
            model.realizePosition(state)
            rows.append([a, b, m.getLength(state)] + [m.computeMomentArm(state, c) for c in coords]
                        + [gp.getCurrentPath(state).getSize()])
    np.savetxt(out, np.array(rows), delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    print(f"wrote {out} ({len(rows)} poses)")


def write_grid(path, out):
    model = osim.Model(str(path))
    state = model.initSystem()
    coords = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
    muscles = [model.getMuscles().get(i) for i in range(model.getMuscles().getSize())]
    header = [c.getName() for c in coords]
    for m in muscles:
        header += [f"/forceset/{m.getName()}|length"] + [f"/forceset/{m.getName()}|moment_arm_{c.getName()}" for c in coords]
    rows = []
    grids = [np.linspace(c.getRangeMin(), c.getRangeMax(), 7) for c in coords]
    for a in grids[0]:
        for b in grids[1]:
            coords[0].setValue(state, a, False)
            coords[1].setValue(state, b, True)
            model.realizePosition(state)
            row = [a, b]
            for m in muscles:
                row += [m.getLength(state)] + [m.computeMomentArm(state, c) for c in coords]
            rows.append(row)
    np.savetxt(out, np.array(rows), delimiter=",", header=",".join(header), comments="", fmt="%.12g")
    print(f"wrote {out} ({len(rows)} poses)")


if __name__ == "__main__":
    main()
