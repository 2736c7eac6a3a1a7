"""A tracking solution: trajectory table, honest report (JSON), forward replay, figure."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..errors import ModelError, SolverError
from ..results import Result, SolverReport
from ..simulate import simulate

#: keys every report holds (the CLI's REPORT.json)
REPORT_KEYS = ("converged", "iterations", "objective", "rms_error_deg", "max_error_deg", "max_constraint_violation",
               "replay_rms_error_deg", "wall_time_s")


class TrackingResult:
    """Solution of a :class:`TrackingProblem`.

    ``time`` (n_t,) s; ``states`` (n_x, n_t) in ``model.states`` order; ``excitations`` (n_m, n_t);
    ``hold``: excitations held over each interval (zero-order) instead of linear between samples;
    ``table``: a :class:`myodyn.Result` with every state by its path, the excitations
    ``/forceset/NAME`` and the model's outputs (``|tendon_force`` ...), replayable by
    ``myodyn simulate --excitations``; ``q_hat`` (n_t, n_c) the target; ``report``: a
    :class:`SolverReport` whose ``stats`` hold :data:`REPORT_KEYS` and more; ``replay``: the forward
    simulation of the excitations (a :class:`myodyn.Result`) or None.
    """

    def __init__(self, resolved, time, states, excitations, report, hold=False, replay=None):
        self.resolved = resolved
        self.model = resolved.model
        self.time = np.asarray(time, dtype=float)
        self.states = np.asarray(states, dtype=float)
        self.excitations = np.asarray(excitations, dtype=float)
        self.hold = hold
        self.report = report
        self.replay = replay
        self.q_hat = resolved.q_hat(self.time)
        sys_ = self.model.system
        n_t = self.time.size
        U = np.vstack([self.excitations, np.zeros((sys_.n_q, n_t))])
        Y = np.array(sys_.outputs.map(n_t)(self.time[None, :], self.states, U, resolved.p))
        names = list(self.model.states.names) + [f"/forceset/{m}" for m in self.model.muscle_names] + list(sys_.output_names)
        self.table = Result(self.time, names, np.vstack([self.states, self.excitations, Y]).T, report,
                            model=self.model, source="tracking")

    @property
    def success(self) -> bool:
        return self.report.success

    @property
    def stats(self) -> dict:
        return self.report.stats

    def __getitem__(self, key):
        return self.table[key]

    def to_dataframe(self):
        return self.table.to_dataframe()

    def write(self, path) -> Path:
        """The solution table as .csv or .sto (``myodyn simulate --excitations PATH`` replays it)."""
        return self.table.write(path)

    def write_report(self, path) -> Path:
        """The report as JSON: :data:`REPORT_KEYS`, the objective's terms, status and message."""
        path = Path(path)
        out = {k: _jsonable(v) for k, v in self.report.stats.items()}
        out.update(method=self.report.method, message=self.report.message)
        path.write_text(json.dumps(out, indent=2) + "\n")
        return path

    def plot(self, path=None):
        """Desired and achieved angles (and the replay) with the joints' limits, excitations,
        activations, tendon forces (one colour per muscle, see :mod:`myodyn.plot`)."""
        import matplotlib
        if path is not None:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        from ..plot import MANY, _tag, angle_legend, draw_joint_limits, fit_title, muscle_colors, muscle_legend

        model, t = self.model, self.time
        n_c = len(self.resolved.tracked)
        many = len(model.muscles) > MANY
        fig, axes = plt.subplots(n_c + 3, 1, figsize=(8 + (2 if many else 0), 2.5 * (n_c + 3) + 0.6), sharex=True,
                                 layout="constrained")
        for i, j in enumerate(self.resolved.tracked):
            ax, c = axes[i], model.coordinate_names[j]
            # black and grey: the muscles' colours mean muscles only
            ax.plot(t, np.degrees(self.q_hat[:, i]), "--", color="0.6", lw=3, label="desired")
            ax.plot(t, np.degrees(self.states[j]), "k", lw=1.4, label="solution")
            if self.replay is not None:
                ax.plot(self.replay.time + t[0], np.degrees(self.replay[model.states.names[j]]), ":", color="k", lw=2,
                        label="forward replay")
            draw_joint_limits(ax, model, c)
            ax.set_ylabel(f"{c} (deg)")
            angle_legend(ax, many)
        colors = muscle_colors(model.muscle_names)
        for ax, key, label in ((axes[n_c], "", "excitation"), (axes[n_c + 1], "|activation", "activation"),
                               (axes[n_c + 2], "|tendon_force", "tendon force (N)")):
            for m in model.muscle_names:
                y = self.table[f"/forceset/{m}{key}"]
                if key == "" and self.hold:
                    _tag(ax.step(t, y, where="post", color=colors[m])[0], m)
                else:
                    _tag(ax.plot(t, y, color=colors[m])[0], m)
            ax.set_ylabel(label)
        muscle_legend(fig, axes[n_c:], colors)
        axes[-1].set_xlabel("time (s)")
        fit_title(fig, f"{model.name}: tracking by {self.report.method}"
                       + ("" if self.success else " (NOT CONVERGED, see the report)") + ", RMS error "
                       f"{self.stats.get('rms_error_deg', math.nan):.3g} deg"
                  + ("" if self.replay is None else
                     f", forward replay RMS {self.stats.get('replay_rms_error_deg', math.nan):.3g} deg"))
        if path is not None:
            fig.savefig(path, dpi=120)
            plt.close(fig)
        return fig

    def __repr__(self):
        return f"TrackingResult({self.report})"


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


def excitation_signals(model, time, E, hold=False):
    """{muscle: signal} of excitations (n_m, n_t) sampled at ``time`` (starting at 0): linear between
    samples, or held over each interval (``hold``)."""
    from ..inputs import PiecewiseConstant, PiecewiseLinear
    t = tuple(float(v) for v in time)
    out = {}
    for i, m in enumerate(model.muscle_names):
        e = np.clip(E[i], 0.0, 1.0)
        out[m] = PiecewiseConstant(t, tuple(e[:-1])) if hold else PiecewiseLinear(t, tuple(e))
    return out


def replay(resolved, time, X, E, hold=False, rtol=1e-8, atol=1e-10):
    """Forward simulation (``myodyn.simulate``) of the excitations from the solution's initial state.

    Returns (result, rms, max) with the errors (deg) of every free coordinate against the solution at
    its own times, or (None, inf, inf) with a message if the simulation fails."""

    model = resolved.model
    t = np.asarray(time) - time[0]
    initial = {n: float(X[i, 0]) for i, n in enumerate(model.states.names)}
    dt = float(np.min(np.diff(t))) / 4
    try:
        r = simulate(model, excitation_signals(model, t, E, hold), t_end=float(t[-1]), initial=initial,
                     output_dt=dt, rtol=rtol, atol=atol,
                     parameters={n: float(v) for n, v in zip(model.parameters.names, resolved.p)})
    except (SolverError, ModelError) as e:
        return None, math.inf, math.inf, str(e)
    free = [j for j, c in enumerate(model.skeleton.coordinates) if not c.locked]
    err = np.array([np.interp(t, r.time, r[model.states.names[j]]) - X[j] for j in free])
    return r, math.degrees(float(np.sqrt(np.mean(err ** 2)))), math.degrees(float(np.max(np.abs(err)))), ""


def finish(resolved, method, time, X, E, success, status, iterations, objective, terms, violation, wall, notes=(),
           hold=False, do_replay=True, extra=None):
    """Assemble the :class:`TrackingResult` with the honest report every method gives."""
    q_hat = resolved.q_hat(np.asarray(time))
    err = np.array([X[j] - q_hat[:, i] for i, j in enumerate(resolved.tracked)])
    rms = math.degrees(float(np.sqrt(np.mean(err ** 2))))
    mx = math.degrees(float(np.max(np.abs(err))))
    stats = {"converged": bool(success), "status": status, "iterations": int(iterations), "objective": float(objective),
             **{f"objective_{k}": float(v) for k, v in terms.items()},
             "rms_error_deg": rms, "max_error_deg": mx, "max_constraint_violation": float(violation),
             "wall_time_s": float(wall)}
    msg = [f"{status} after {iterations} iterations", f"objective {objective:.6g} ("
           + ", ".join(f"{k} {v:.4g}" for k, v in terms.items()) + ")",
           f"max constraint violation {violation:.2g}", f"tracking RMS {rms:.3g} deg, max {mx:.3g} deg"]
    sim = None
    if do_replay:
        sim, r_rms, r_max, why = replay(resolved, time, X, E, hold)
        stats.update(replay_rms_error_deg=r_rms, replay_max_error_deg=r_max)
        msg.append(f"forward replay of the excitations within {r_max:.3g} deg (RMS {r_rms:.3g} deg) of the solution"
                   if not why else f"forward replay failed: {why}")
    else:
        stats.update(replay_rms_error_deg=math.nan, replay_max_error_deg=math.nan)
    stats.update(extra or {})
    report = SolverReport(success=bool(success), message="; ".join(list(notes) + msg), method=method, wall_time=wall,
                          stats=stats)
    return TrackingResult(resolved, time, X, E, report, hold=hold, replay=sim)
