"""quadavoid: Thanh, Phi and Hong's geometric collision-avoidance controller on 6-DOF quadcopter dynamics."""

__version__ = "0.1.0"
__all__ = ["__version__"]
