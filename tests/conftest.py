"""Shared builders: small models made in Python for tests with known answers."""
import functools
import os
import pathlib
import math
import subprocess
import sys

import pytest

# A default simulate on a model not yet compiled would integrate with CVODES while the library builds in the
# background (myodyn.simulate.default_integrator), so a test's integrator would depend on the cache's state: the
# tests compile first (their subprocesses inherit this), except those of the background build, which set it
os.environ.setdefault("MYODYN_COMPILE", "wait")

import myodyn
from myodyn.forces import CoordinateLimitForce
from myodyn.geometry import Path, PathPoint
from myodyn.model import Model
from myodyn.muscle import FiberLength, FirstOrderActivation, Muscle, Thelen2003Curves
from myodyn.skeleton import Body, Coordinate, PinJoint, Skeleton

# the model files shipped in myodyn/models (elbow1dof_*, arm2dof_*, arm26.osim): present wherever myodyn is
MODELS = myodyn.models.DIR


def model_path(name):
    """The shipped file of model ``name`` (``"arm26"`` or ``"arm26.osim"``); a missing one fails the test."""
    p = myodyn.models.path(name)
    assert p is not None and p.exists(), f"{name}: not among the shipped models {myodyn.models.names()}"
    return p


FOREARM = dict(mass=1.5, mass_center=(0.16, 0.0, 0.0), inertia=(0.0015, 0.015, 0.015, 0, 0, 0))


def skeleton(gravity=(0.0, -9.81, 0.0)):
    joint = PinJoint("elbow", "ground", "forearm", Coordinate("elbow_flexion", 0.0, (-math.pi, math.pi)))
    return Skeleton((Body("forearm", **FOREARM),), (joint,), gravity)


def pendulum(gravity=(0.0, -9.81, 0.0)):
    """The elbow's forearm with no muscles and no passive moment: a compound pendulum."""
    return Model("pendulum", skeleton(gravity), ())


def muscle(name="flexor", origin=(-0.28, 0.02, 0.0), insertion=(0.04, 0.008, 0.0), **kw):
    params = dict(max_isometric_force=600.0, optimal_fiber_length=0.14, tendon_slack_length=0.14)
    params.update(kw)
    path = Path((PathPoint(f"{name}_o", "ground", origin), PathPoint(f"{name}_i", "forearm", insertion)))
    return Muscle(name=name, path=path, **params)


@pytest.fixture(scope="session")
def elbow():
    return myodyn.load("elbow")


@functools.lru_cache(maxsize=None)
def opensim_available() -> bool:
    """True when OpenSim 4.6 imports in a separate Python process (it cannot share ours)."""
    try:
        return subprocess.run([sys.executable, "-c", "import opensim"], capture_output=True, timeout=120).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


# The OpenSim forward runner the reference scripts call (the project's shared tools, beside the repository;
# not part of myodyn): tests that regenerate references with it need it and OpenSim.
OSIM_FORWARD = pathlib.Path(__file__).resolve().parents[2] / "shared" / "tools" / "osim_forward.py"


@functools.cache
def opensim_runner_missing() -> str:
    """Why the stored references cannot be regenerated here ('' when they can)."""
    if not OSIM_FORWARD.exists():
        return f"{OSIM_FORWARD} (the shared OpenSim runner, beside the repository) is not here"
    if not opensim_available():
        return "needs OpenSim 4.6 (pip install opensim==4.6)"
    return ""
