from .path import ConditionalPathPoint, MovingPathPoint, Path, PathPoint
from .wrap import CylinderWrap, WrapCylinder, wrap_cylinder
from .wrap_ellipsoid import EllipsoidWrap, WrapEllipsoid, wrap_ellipsoid

__all__ = ["ConditionalPathPoint", "CylinderWrap", "EllipsoidWrap", "MovingPathPoint", "Path", "PathPoint",
           "WrapCylinder", "WrapEllipsoid", "wrap_cylinder", "wrap_ellipsoid"]
