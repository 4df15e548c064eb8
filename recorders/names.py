"""Entity / topic names shared by the Rerun and MCAP recorders and the readers."""

from __future__ import annotations

from tracker.figure import CLINICAL_NAMES, NODE_NAMES, STICK_NAMES
from tracker.tracking import STATUSES

FRAME = "/video/frame"
SILHOUETTE = "/video/silhouette"
SKELETON = "/video/skeleton"
SIGMA = "/fields/sigma"
POTENTIAL = "/fields/potential"
STICK_PREDICTED = "/video/stick/predicted"
STICK_FITTED = "/video/stick/fitted"
STATUS = "/track/status"
ENERGY = "/track/energy"
FIGURE = "/track/figure"  # MCAP only: the fitted and predicted figure as JSON
LOG = "/log"
META = "/meta"  # Rerun only: the run metadata as static JSON text (MCAP: a metadata record)
IMAGES = (FRAME, SILHOUETTE, SKELETON, SIGMA, POTENTIAL)
MASKS = (SILHOUETTE, SKELETON)
# α0 … α9 are named after their sticks, the clinical angles after themselves.
ANGLE_NAMES = STICK_NAMES + CLINICAL_NAMES
# Rerun: the angles as a few entities of many series ("<angle> fitted", "<angle> predicted"), one per plot
# of the layout plus one of the stick angles: 4 chunks a flush instead of 30 (each a footer entry held
# until close) and 4 rows a frame instead of 30. MCAP keeps a topic per angle (/angles/<name>).
ANGLE_GROUPS: dict[str, tuple[str, ...]] = {
    "/angles/hip_flex": ("hip_flex_a", "hip_flex_b"),
    "/angles/knee_flex": ("knee_flex_a", "knee_flex_b"),
    "/angles/trunk_tilt": ("trunk_tilt",),
    "/angles/sticks": STICK_NAMES,
}
assert sorted(sum(ANGLE_GROUPS.values(), ())) == sorted(ANGLE_NAMES)
WHICH = ("fitted", "predicted")


def dp(node: int) -> str:
    """Entity / topic of node `node`'s DP cost table."""
    return f"/dp/{NODE_NAMES[node]}"


def angle_series(group: str) -> list[tuple[str, str]]:
    """(angle, "fitted" / "predicted") of each series of a Rerun angle entity, in order."""
    return [(name, which) for name in ANGLE_GROUPS[group] for which in WHICH]


def angle_group(name: str) -> str:
    """The Rerun entity holding the series of angle `name`."""
    return next(g for g, members in ANGLE_GROUPS.items() if name in members)


def angle(name: str, which: str) -> str:
    """Entity of one angle series in .rrd files written before ANGLE_GROUPS (/angles/<name>/<which>)."""
    return f"/angles/{name}/{which}"


def status_code(status: str) -> int:
    """Index of a status in tracker.tracking.STATUSES (0 ok, 1 low_confidence, 2 lost)."""
    return STATUSES.index(status)


def field_name(name: str) -> str:
    """A field name given as 'sigma', 'fields/sigma' or '/fields/sigma' → its entity / topic."""
    name = name if name.startswith("/") else "/" + name
    for full in IMAGES:
        if full == name or full.rsplit("/", 1)[-1] == name[1:]:
            return full
    if name.startswith("/dp/") or name[1:] in NODE_NAMES:
        return name if name.startswith("/dp/") else "/dp" + name
    return name
