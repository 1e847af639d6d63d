"""The entity paths and timelines of a streamplace Rerun recording (the viewer's contract).

Per frame (one row per replayed frame on each): :data:`CAMERA` (the JPEG, passed through),
:data:`TINY` (the normalized 32x24 image the model saw), :data:`POSTERIOR_BARS`,
:data:`BELIEF_BARS`, :data:`POSTERIOR_SERIES`, :data:`BELIEF_SERIES` (one series per room),
:data:`CONFIDENCE`, :data:`ENTROPY`, :data:`POSE` and the decision tracks under
:data:`TRACKS` (:data:`TRACK_NAMES`). Static: :data:`THRESHOLD`, the annotation context at
the root, the state configuration of each track, the series' names and colours.
:data:`TRAJECTORY` holds the path driven so far, in pieces of :data:`PIECE` frames;
:data:`EVENTS` the text log.
"""

from __future__ import annotations

FRAME_TIMELINE = "frame"  #: sequence: the replay frame index
TIME_TIMELINE = "capture_time"  #: timestamp: the log time of the frame

CAMERA = "camera/image"
TINY = "model/tiny_image"
POSTERIOR_BARS = "bars/posterior"
BELIEF_BARS = "bars/belief"
POSTERIOR_SERIES = "series/posterior"
BELIEF_SERIES = "series/belief"
CONFIDENCE = "confidence/max_posterior"
ENTROPY = "confidence/entropy"
THRESHOLD = "confidence/threshold"
TRACKS = "rooms"
#: The decision tracks, top to bottom: the truth first and the filter just below it, so
#: that a mistake is a band that differs from the one above it. The viewer sorts a
#: view's entities by path, hence the number before each name.
TRACK_NAMES = ("truth", "filtered", "per_frame", "accepted", "lagged", "smoothed", "viterbi")
MAP = "map"
POSE = "map/pose"
HEADING = "map/heading"
TRAJECTORY = "map/trajectory"
ROUTE = "map/route"  #: static, at the end: the whole route driven, in grey
FLOOR_PLAN = "map/floor_plan"
EVENTS = "events"
SUMMARY = "summary"

PIECE = 50  #: frames per piece of the trajectory (each piece is re-logged as it grows)


def track(name: str) -> str:
    """The entity path of a decision track (``truth``, ``filtered``, ...)."""
    if name not in TRACK_NAMES:
        raise ValueError(f"no decision track {name!r}; tracks are {TRACK_NAMES}")
    return f"{TRACKS}/{TRACK_NAMES.index(name) + 1}_{name}"


def piece(frame: int) -> str:
    """The trajectory piece holding the segment that ends at ``frame``."""
    return f"{TRAJECTORY}/{frame // PIECE:05d}"
