"""The HTTP adapter: FastAPI JSON API and landing page on the live session."""

from .app import create_app
from .services import ApiLimits

__all__ = ["create_app", "ApiLimits"]
