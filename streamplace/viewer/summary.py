"""The recording's summary document: the replay's figures, the rooms' colours, the inputs
and the settings, as markdown."""

from __future__ import annotations

import json

from streamplace.replay.frames import ReplayInfo
from streamplace.viewer import paths as P  # noqa: N812
from streamplace.viewer.colours import rgba, room_colour


def summary_markdown(info: ReplayInfo | None, figures: dict[str, object]) -> str:
    acc = figures.get("accuracy")
    changes = figures.get("room_changes_per_100_frames")
    lines = [
        "# streamplace replay",
        "",
        f"{figures.get('frames')} frames, {figures.get('skipped')} skipped, "
        f"acceptance {figures.get('acceptance', '-')}",
        "",
        "| decisions | accuracy | changes / 100 frames |",
        "|---|---|---|",
    ]
    accuracy = acc if isinstance(acc, dict) else {}
    flicker = changes if isinstance(changes, dict) else {}
    for key in P.TRACK_NAMES:
        if key not in flicker and key not in accuracy:
            continue
        a = accuracy.get(key)
        c = flicker.get(key)
        lines.append(
            f"| {key} | {f'{a:.1%}' if isinstance(a, float) else '-'} "
            f"| {f'{c:.1f}' if isinstance(c, float) else '-'} |"
        )
    if info is not None:
        lines += ["", "rooms, in bar order (model order):", ""]
        lines += [
            f"- **{room}**: class {i}, colour #{rgba(room_colour(i)) >> 8:06x}"
            for i, room in enumerate(info.rooms)
        ]
        lines += [
            "",
            f"logs: {', '.join(info.logs)}",
            "",
            f"model sha256: `{info.model_sha256[:16]}`",
            "",
            "settings:",
            "```",
            json.dumps(info.settings, sort_keys=True, indent=1),
            "```",
        ]
    return "\n".join(lines) + "\n"
