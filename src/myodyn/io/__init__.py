"""Files: YAML model files, excitation CSV/.sto/ControlSet .xml files, OpenSim .sto/.mot tables and states files."""
from .controls import read_controls
from .excitations import ExcitationFile, read_excitations
from .states import InitialStates, read_initial_states
from .model_file import load_model_file
from .sto import read_sto, write_sto

__all__ = ["ExcitationFile", "InitialStates", "read_controls", "read_excitations", "read_initial_states", "load_model_file", "read_sto", "write_sto"]
