"""The page docs/limits.md, written from the bounds' table (:mod:`.bounds`).

``python -m quadavoid_app.core.limits_page > docs/limits.md`` writes it; a test checks that
the page in the repository is what this writes, so the page and the validator cannot disagree.
"""

from __future__ import annotations

from .bounds import BOUNDS, RELATIONS, field_value
from .scenario import LIMITS, Scenario

__all__ = ["limits_markdown"]


def limits_markdown() -> str:
    """The page docs/limits.md: every bound and relation, with units and reasons."""
    out = [
        "# Limits of the parameters",
        "",
        "Every scenario parameter has a range. A scenario file, an API request (a run, a saved",
        "scenario, a batch and its overrides, a live edit such as `PATCH /api/session/controller`)",
        "and the command line's `--set` are held to the same table: a value outside it is refused",
        "with the field, its range and its unit (`422` over the API, one error line on the",
        "command line), before anything flies.",
        "",
        "The ranges are wide (a 10 g micro drone to a 50 kg heavy lifter, the Moon's gravity to",
        "Jupiter's); they exclude values under which the simulation stops meaning anything.",
        "Angles are in degrees, as in scenario files. `(a, b]` excludes a, `[a, b)` excludes b.",
        "",
        "This page is written from the table the validator uses",
        "(`quadavoid_app/core/bounds.py`; `python -m quadavoid_app.core.limits_page > docs/limits.md`),",
        "so the two cannot disagree.",
        "",
        "| Field | Range | Default | Why |",
        "|---|---|---|---|",
    ]
    defaults = Scenario("defaults", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), ())
    for b in BOUNDS:
        value = field_value(defaults, b.field)
        shown = ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else f"{value:g}"
        out.append(f"| `{b.field}` | {b.range_text} | {shown} | {b.reason} |")
    out += [
        "",
        "## Rules between parameters",
        "",
        "Checked once every field is within its range.",
        "",
        "| Field | Rule | Why |",
        "|---|---|---|",
    ]
    for r in RELATIONS:
        out.append(f"| `{r.field}` | {r.rule} | {r.reason} |")
    out += [
        "",
        "## Scenes and runs",
        "",
        "Bounds that keep one request from tying up the machine, and the obstacles' own:",
        "",
        "| Limit | Value |",
        "|---|---|",
        f"| Obstacles in one scenario | at most {LIMITS.max_obstacles} |",
        f"| Any coordinate (start, target, obstacle, waypoint, cylinder height) | within "
        f"+/-{LIMITS.max_coordinate:g} m |",
        "| Obstacle radius (sphere, cylinder; a mesh's widest covering circle) | within "
        "[controller.radius_min, controller.radius_max] |",
        "| Mesh scale | (0, 100] |",
        f"| Obstacle speed (each velocity component, or along a path) | within "
        f"+/-{LIMITS.max_obstacle_speed:g} m/s |",
        f"| Physics steps in one run (sim.duration / sim.dt) | at most {LIMITS.max_steps:,} |",
        f"| Logged samples in one run (sim.duration x sim.log_rate) | at most "
        f"{LIMITS.max_samples:,} |",
        "",
        "The live session refuses a few more: a physics step under 0.1 ms, a log rate over",
        "200 Hz (it keeps up to 15 minutes of flight in memory), and an edit that moves, grows",
        "or adds an obstacle onto the vehicle where it flies now (`409`, naming the vehicle; an",
        "obstacle the vehicle flies into is a collision, as ever).",
        "",
    ]
    return "\n".join(out)


if __name__ == "__main__":
    print(limits_markdown(), end="")
