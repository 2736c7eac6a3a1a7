"""Result: named time series with an honest solver report, ``to_dataframe``, ``write`` and ``plot``."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class SolverReport:
    """What the solver did: ``success``, ``message``, ``method``, ``wall_time`` (s), ``stats``."""

    success: bool
    message: str
    method: str
    wall_time: float
    stats: dict = field(default_factory=dict)

    def __str__(self):
        status = "ok" if self.success else "FAILED"
        return f"{self.method}: {status}, {self.message} ({self.wall_time * 1e3:.1f} ms)"


class Result:
    """Time series on a grid. ``time`` (n_t,) s; ``values`` (n_t, n_columns); columns by name.

    ``result["elbow_flexion"]`` accepts full names (``/jointset/elbow/elbow_flexion/value``)
    and short ones: a coordinate, ``flexor/activation``, ``flexor|tendon_force``.
    """

    def __init__(self, time, names, values, report, model=None, source=None, derived=None):
        """``values``: (n_t, n_columns) array, or a callable returning it, evaluated on first use
        (derived outputs cost more than the integration; a caller that needs only a few columns
        through a solver pays for them once, when it first reads any column). With ``derived``, a
        callable given ``out``, the (n_t, n_derived) view of the table's last columns, to fill in place
        (rows contiguous), ``values`` holds the first n_columns - n_derived columns and the last ones are
        evaluated when one of them (or ``values``) is first read."""
        self.time = np.asarray(time, dtype=float)
        self.names = list(names)
        self._values = values if callable(values) else np.asarray(values, dtype=float)
        self._derived = derived
        self.report = report
        self.model = model
        self.source = source
        self._index = {n: i for i, n in enumerate(self.names)}
        self._aliases = {}
        if model is not None:
            self._aliases.update(model.states.aliases)
            self._aliases.update(model.inputs.aliases)
        for n in self.names:
            if n.startswith("/forceset/"):
                self._aliases.setdefault(n[len("/forceset/"):], n)

    @property
    def values(self) -> np.ndarray:
        """All columns, (n_t, n_columns)."""
        if callable(self._values) or self._derived is not None:
            values = np.asarray(self._values() if callable(self._values) else self._values, dtype=float)
            if self._derived is not None:
                given = values.reshape(self.time.size, -1)
                table = np.empty((self.time.size, len(self.names)))
                table[:, :given.shape[1]] = given
                self._derived(table[:, given.shape[1]:])
                values, self._derived = table, None
            if values.shape != (self.time.size, len(self.names)):
                raise ValueError(f"values must be (n_t, n_columns) = ({self.time.size}, {len(self.names)}), "
                                 f"got {values.shape}")
            self._values = values
        return self._values

    @property
    def success(self) -> bool:
        return self.report.success

    def __contains__(self, key):
        return key in self._index or key in self._aliases or key == "time"

    def __getitem__(self, key) -> np.ndarray:
        if key == "time":
            return self.time
        name = key if key in self._index else self._aliases.get(key)
        if name is None or name not in self._index:
            raise KeyError(f"no column '{key}'; columns are {', '.join(self.names)}")
        k = self._index[name]
        if self._derived is not None and not callable(self._values) and k < self._values.shape[1]:
            return self._values[:, k]          # a state or an input: the derived columns stay unevaluated
        return self.values[:, k]

    def to_dataframe(self):
        import pandas as pd
        df = pd.DataFrame(self.values, columns=self.names)
        df.insert(0, "time", self.time)
        return df

    def write(self, path) -> Path:
        """Write ``.csv`` (comma separated, header row) or ``.sto`` (OpenSim's format, radians)."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".csv":
            from .io.csv_table import write_csv
            write_csv(path, self.time, self.names, self.values)
        elif suffix in (".sto", ".mot"):
            from .io.sto import write_sto
            write_sto(path, self.time, self.names, self.values, name=getattr(self.model, "name", "myodyn"))
        else:
            raise InputError(f"{path}: unknown output format '{suffix}'; use .csv or .sto")
        return path

    def plot(self, path=None, title=None):
        """Angle, activations, tendon forces and moment arms; saved to ``path`` if given."""
        from .plot import plot_result
        return plot_result(self, path=path, title=title)

    def __repr__(self):
        return (f"Result({self.time.size} samples on [{self.time[0]:g}, {self.time[-1]:g}] s, "
                f"{len(self.names)} columns; {self.report})")
