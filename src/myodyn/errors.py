"""Typed errors. Each message names the file / component, the field, the value and what is allowed."""


class MyodynError(Exception):
    """Base class of every error myodyn raises on purpose."""


class ModelError(MyodynError):
    """The model description is invalid, or the model has no valid state where one was asked for."""


class InputError(MyodynError):
    """Inputs to a solver (excitations, initial values, options, files) are invalid."""


class SolverError(MyodynError):
    """A numerical method failed; the message says where and what was reached."""
