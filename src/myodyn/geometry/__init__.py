from .path import ConditionalPathPoint, MovingPathPoint, Path, PathPoint
from .wrap import CylinderWrap, WrapCylinder, wrap_cylinder

__all__ = ["ConditionalPathPoint", "CylinderWrap", "MovingPathPoint", "Path", "PathPoint", "WrapCylinder",
           "wrap_cylinder"]
