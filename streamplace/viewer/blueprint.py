"""The recording's default layout (:func:`blueprint`) and the map's framing on a route
(:func:`route_bounds`)."""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from streamplace.viewer import paths as P  # noqa: N812


def blueprint(
    rooms: Sequence[str] = (),
    *,
    focus: tuple[int, int] | None = None,
    bounds: tuple[float, float, float, float] | None = None,
) -> rrb.Blueprint:
    """The default layout, for a person looking for a doorway mistake: the camera, what
    the model saw and the map on the left; the decision tracks (truth on top, the filter
    below it), the belief over time and the confidence on the right; the bar charts and
    the events below. The time panel is collapsed to its controls.

    ``focus`` (first, last frame) loops the playback over those frames, so a screenshot
    (:file:`tools/screenshot.py`) shows the camera and the bars at that moment.
    ``bounds`` (x0, x1, y0, y1, view coordinates) frames the map on the whole route.
    """
    map_bounds = (
        None if bounds is None else rrb.VisualBounds2D(x_range=bounds[:2], y_range=bounds[2:])
    )
    order = " ".join(f"{i} {room}" for i, room in enumerate(rooms))
    # the camera beside the map (on top) and the model input; the screenshot harness
    # hovers at a quarter of the window, which falls on the map: no tooltip hides a view
    left = rrb.Horizontal(
        rrb.Spatial2DView(name="camera", origin="camera"),
        rrb.Vertical(
            rrb.Spatial2DView(
                name="map: path by filtered room", origin=P.MAP, visual_bounds=map_bounds
            ),
            rrb.Spatial2DView(name="model input (32x24)", origin="model"),
            row_shares=[3, 2],
        ),
        column_shares=[3, 2],
    )
    right = rrb.Vertical(
        rrb.StateTimelineView(name="decisions (truth on top; filter below it)", origin=P.TRACKS),
        rrb.Tabs(
            rrb.TimeSeriesView(name="filtered belief per room", origin=P.BELIEF_SERIES),
            rrb.TimeSeriesView(name="posterior per room", origin=P.POSTERIOR_SERIES),
        ),
        rrb.TimeSeriesView(
            name="confidence (max posterior), threshold, entropy",
            origin="confidence",
            axis_y=rrb.ScalarAxis(range=(0.0, 1.0)),
        ),
        row_shares=[6, 3, 2],
    )
    below = rrb.Horizontal(
        rrb.BarChartView(name=f"posterior: {order}", origin=P.POSTERIOR_BARS),
        rrb.BarChartView(name=f"filtered belief: {order}", origin=P.BELIEF_BARS),
        rrb.Tabs(
            rrb.TextLogView(name="events", origin=P.EVENTS),
            rrb.TextDocumentView(name="summary", origin=P.SUMMARY),
        ),
        column_shares=[1, 1, 2],
    )
    if focus is None:
        panel = rrb.TimePanel(timeline=P.FRAME_TIMELINE, state="collapsed")
    else:
        panel = rrb.TimePanel(
            timeline=P.FRAME_TIMELINE,
            state="collapsed",
            time_selection=rrb.components.AbsoluteTimeRange(min=focus[0], max=focus[1]),
            loop_mode="selection",
            play_state="playing",
            fps=5000.0,  # runs to the selection at once, then loops over it
        )
    return rrb.Blueprint(
        rrb.Vertical(rrb.Horizontal(left, right, column_shares=[2, 3]), below, row_shares=[5, 2]),
        panel,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_views=False,
    )


def route_bounds(points: Sequence[tuple[float, float]]) -> tuple[float, float, float, float]:
    """The map's view bounds (x0, x1, y0, y1) around a route, with a margin."""
    xs = [p[0] for p in points]
    ys = [p[1] for p in points]
    pad = 0.1 * max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
    return (min(xs) - pad, max(xs) + pad, min(ys) - pad, max(ys) + pad)
