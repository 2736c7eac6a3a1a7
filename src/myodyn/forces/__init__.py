from .passive import CoordinateLimitForce, SpringGeneralizedForce, smooth_step

__all__ = ["CoordinateLimitForce", "SpringGeneralizedForce", "smooth_step"]
