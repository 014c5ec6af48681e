"""One router per resource: health, scenarios, runs, the live session, and the pages."""

from . import health, pages, runs, scenarios, session

__all__ = ["health", "pages", "runs", "scenarios", "session"]
