"""myodyn: neuro-musculoskeletal modeling (Hill-type muscles, muscle paths, skeletal dynamics).

>>> import myodyn
>>> model = myodyn.load("elbow")
>>> model.muscle_names
['flexor', 'extensor']
>>> result = myodyn.simulate(model, {"flexor": myodyn.Step(0.1, 0.01, 0.8)}, t_end=0.5,
...                          initial={"elbow_flexion": 0.52})
>>> bool(result["elbow_flexion"][-1] > 1.0)   # the flexor lifts the forearm (rad)
True
"""
from __future__ import annotations

from pathlib import Path

from .errors import InputError, ModelError, MyodynError, SolverError
from .inputs import Constant, PiecewiseLinear, PulseTrain, Ramp, Sine, Step
from .inverse import (Butterworth, DynamicOptimization, Interpolate, InverseResult, Motion, SmoothingSpline,
                      StaticOptimization, motion_from_function, read_motion)
from .inverse import inverse
from .model import Model
from .results import Result, SolverReport
from .simulate import RK4, Adaptive, Rosenbrock, initial_state, simulate
from . import models  # noqa: E402  (the shipped model files)
from . import progress  # noqa: E402  (progress=: what long runs print, myodyn.progress.using)
from . import study   # noqa: E402  (myodyn.study.run, read_study: what-ifs, sweeps, Monte Carlo)
from .tracking import TrackingProblem, TrackingResult, track
from .validate import MyodynWarning

__version__ = "0.1.0"


def builtin_models() -> list[str]:
    """Names of the models shipped with myodyn (``myodyn models`` lists them; see :mod:`myodyn.models`)."""
    return models.names()


def load(name_or_path, skip_unsupported=False) -> Model:
    """A model file (``.yaml``/``.yml``), an OpenSim ``.osim`` file, or a model shipped with myodyn by
    name (``"elbow"``, ``"arm26"``) or file name (``"arm26.osim"``: used when no such file exists, so a
    file of that name in the working directory wins).

    ``skip_unsupported`` (.osim): leave out the muscles whose paths myodyn cannot reproduce
    (listed with the reason in ``model.omitted``) instead of raising the error that lists them."""
    from .io.model_file import load_model_file

    text = str(name_or_path)
    path = Path(text)
    shipped = models.path(text)
    if text in models.names() or (shipped is not None and not path.exists()):
        path = shipped
    if not path.exists():
        raise ModelError(f"{text}: no such model file, and not a built-in model ({', '.join(builtin_models())})")
    if path.suffix.lower() in (".yaml", ".yml"):
        return load_model_file(path)
    if path.suffix.lower() == ".osim":
        from .io.osim import load_osim
        return load_osim(path, skip_unsupported=skip_unsupported)
    raise ModelError(f"{text}: unknown model file type '{path.suffix}'; myodyn reads .yaml model files and "
                     f"OpenSim .osim files")


__all__ = ["load", "builtin_models", "simulate", "initial_state", "Adaptive", "Rosenbrock", "RK4", "Model", "Result",
           "SolverReport", "Constant", "Step", "Ramp", "PulseTrain", "Sine", "PiecewiseLinear",
           "MyodynError", "ModelError", "InputError", "SolverError", "MyodynWarning",
           "inverse", "InverseResult", "StaticOptimization", "DynamicOptimization", "Motion", "read_motion", "motion_from_function",
           "Butterworth", "SmoothingSpline", "Interpolate", "track", "TrackingProblem", "TrackingResult", "study"]
