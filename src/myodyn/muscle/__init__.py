from .activation import FirstOrderActivation, NoActivationDynamics, SmoothActivation
from .curves import DeGroote2016Curves, Thelen2003Curves
from .musculotendon import FiberLength, Muscle, MuscleInfo, RigidTendon, TendonForce

__all__ = ["FirstOrderActivation", "NoActivationDynamics", "SmoothActivation", "DeGroote2016Curves", "Thelen2003Curves",
           "FiberLength", "Muscle", "MuscleInfo", "RigidTendon", "TendonForce"]
