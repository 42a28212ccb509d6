"""Draw the REQIBA board of a TensorBoard run with matplotlib, from its event files (ours).

The docs' picture of the board (docs/tensorboard_board.png) comes from this script rather than from a browser
screenshot of ``tensorboard --logdir``: no browser is needed, and the picture shows the same data and the same
layout as the Custom Scalars tab (its charts, titles and tags, read from the run), each run in its own
colour: the agent's run and its ``closest_bs`` run. Usage::

    reqiba train --episodes 200 --eval-freq 2500 --tensorboard-log runs --output models/m.zip
    python scripts/render_board.py runs/reqiba_ipnn_1 docs/tensorboard_board.png
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.custom_scalar import layout_pb2, metadata

from reqiba_sb3.callbacks.dashboard import BOARD_TITLE, REFERENCE_RUN


def _accumulator(path: Path) -> EventAccumulator:
    acc = EventAccumulator(str(path), size_guidance={"scalars": 0, "tensors": 0})
    acc.Reload()
    return acc


def board_charts(run: Path) -> list[tuple[str, list[str]]]:
    """(title, tag regexes) of the REQIBA board's charts, as written into the run."""
    acc = _accumulator(run)
    layout = layout_pb2.Layout()
    for event in acc.Tensors(metadata.CONFIG_SUMMARY_TAG):
        layout.MergeFromString(event.tensor_proto.string_val[0])
    return [
        (chart.title, list(chart.multiline.tag))
        for category in layout.category
        if category.title == BOARD_TITLE
        for chart in category.chart
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="the run's directory (with its closest_bs run inside)")
    parser.add_argument("out", type=Path, help="the PNG to write")
    args = parser.parse_args(argv)
    import re

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    runs = {args.run.name: _accumulator(args.run)}
    if (args.run / REFERENCE_RUN).is_dir():
        runs[f"{args.run.name}/{REFERENCE_RUN}"] = _accumulator(args.run / REFERENCE_RUN)
    colours = dict(zip(runs, ("tab:orange", "tab:blue"), strict=False))
    charts = board_charts(args.run)
    cols = 3
    rows = math.ceil(len(charts) / cols)
    fig = Figure(figsize=(5.2 * cols, 3.2 * rows), dpi=90, layout="constrained")
    FigureCanvasAgg(fig)
    fig.suptitle(f"TensorBoard, Custom Scalars tab, category {BOARD_TITLE} (drawn from the event files)")
    for i, (title, regexes) in enumerate(charts):
        ax = fig.add_subplot(rows, cols, i + 1)
        for name, acc in runs.items():
            for tag in acc.Tags()["scalars"]:
                if any(re.match(r, tag) for r in regexes):
                    events = acc.Scalars(tag)
                    label = name if len(regexes) == 1 else f"{name}: {tag}"
                    ax.plot([e.step for e in events], [e.value for e in events], color=colours[name], lw=1, label=label)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("env step", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="best")
    fig.savefig(args.out, format="png")
    print(f"{len(charts)} charts of {', '.join(runs)} -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
