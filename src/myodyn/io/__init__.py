"""Files: YAML model files, excitation CSV/.sto files, OpenSim .sto/.mot tables."""
from .excitations import ExcitationFile, read_excitations
from .model_file import load_model_file
from .sto import read_sto, write_sto

__all__ = ["ExcitationFile", "read_excitations", "load_model_file", "read_sto", "write_sto"]
