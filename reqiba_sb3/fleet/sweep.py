"""The sweep over fleet size and formation spread: the non-learned fleet schemes on held-out episodes.

For every fleet size N and spread, the same held-out worlds (reset seeds ``seed .. seed + episodes - 1``,
:meth:`~reqiba_sb3.fleet.world.FleetWorld.from_seed`) are played by ``fleet_lookahead_planner``,
``fleet_greedy`` and the independent single-UAV ``lookahead_planner``; each is reported as its fraction of
``fleet_optimum`` (ratio of means over the episodes; deterministic schemes, so no training seeds), where the
joint grid is above ``max_states`` the named upper bound ``fleet_group_bound`` instead (the column ``bound``
says which). Writes ``fleet_size.csv`` and ``fleet_size.png`` (fraction against N, one line per scheme and
spread).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from reqiba_sb3.baselines import make_baseline
from reqiba_sb3.common.files import atomic_path, write_text_atomic
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.fleet.config import FleetConfig
from reqiba_sb3.fleet.schemes import FleetGreedy, FleetLookaheadPlanner, FleetOptimum, FleetScheme, Independent, score
from reqiba_sb3.fleet.world import FleetWorld

#: The sweep's fleet sizes and spreads (m).
DEFAULT_SIZES = (1, 2, 3, 4, 6)
DEFAULT_SPREADS = (50.0, 200.0, 1000.0)
#: Joint states solved exactly in the sweep (ours: 10^4 keeps N <= 4 exact at zeta = 10 and the bound of N = 6
#: at two groups, 4 + 2, in seconds per episode).
SWEEP_MAX_STATES = 10_000


def sweep_schemes() -> dict[str, FleetScheme]:
    """The schemes of the sweep, by label."""
    return {
        "fleet_lookahead_planner": FleetLookaheadPlanner(),
        "fleet_greedy": FleetGreedy(),
        "independent lookahead_planner": Independent(make_baseline("lookahead_planner")),
    }


def run_fleet_sweep(
    config: ReqibaConfig,
    sizes: Sequence[int] = DEFAULT_SIZES,
    spreads: Sequence[float] = DEFAULT_SPREADS,
    episodes: int = 10,
    seed: int = 2_000_000,
    out_dir: str | Path | None = None,
) -> list[dict[str, Any]]:
    """Run the sweep; return its rows (and write them with the figure when ``out_dir`` is given).

    :param config: the scenario.
    :param sizes: fleet sizes N.
    :param spreads: formation spreads (m).
    :param episodes: held-out episodes per point.
    :param seed: the first held-out reset seed.
    :param out_dir: where ``fleet_size.csv`` and ``fleet_size.png`` go (None: nowhere).
    """
    rows: list[dict[str, Any]] = []
    bound = FleetOptimum(max_states=SWEEP_MAX_STATES)
    for spread in spreads:
        for n in sizes:
            fleet = FleetConfig(n_uavs=n, formation_spread_m=spread)
            worlds = [FleetWorld.from_seed(config, fleet, s) for s in range(seed, seed + episodes)]
            optimum = [bound.value(w) for w in worlds]
            reference = sum(v for v, _ in optimum)
            exact = all(e for _, e in optimum)
            for label, scheme in sweep_schemes().items():
                totals = [score(w, scheme.associate(w)) for w in worlds]
                thr = sum(m.fleet_throughput for m in totals)
                rows.append(
                    {
                        "n_uavs": n,
                        "formation_spread_m": spread,
                        "scheme": label,
                        "fraction_of_fleet_optimum": round(thr / reference, 4),
                        "bound": "fleet_optimum" if exact else "fleet_group_bound",
                        "jain": round(sum(m.jain for m in totals) / len(totals), 4),
                        "handovers_per_min": round(sum(m.handover_rate_per_min for m in totals) / len(totals), 3),
                        "episodes": episodes,
                        "seeds": f"{seed}..{seed + episodes - 1}",
                    }
                )
    if out_dir is not None:
        write_sweep(rows, Path(out_dir))
    return rows


def write_sweep(rows: list[dict[str, Any]], out_dir: Path) -> dict[str, Path]:
    """``fleet_size.csv`` and ``fleet_size.png`` in ``out_dir`` (written atomically)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    csv_path = write_text_atomic(out_dir / "fleet_size.csv", buf.getvalue())
    # Imported where used: pyplot after choosing the Agg backend, which importing this module must not do
    # to the caller's matplotlib.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    # colour: the scheme; line style: the spread; hollow markers: against fleet_group_bound, not the optimum
    colours = {"fleet_lookahead_planner": "C0", "fleet_greedy": "C1", "independent lookahead_planner": "C2"}
    markers = {"fleet_lookahead_planner": "o", "fleet_greedy": "s", "independent lookahead_planner": "^"}
    lines = ["-", "--", ":", "-."]
    for k, spread in enumerate(sorted({r["formation_spread_m"] for r in rows})):
        for label, colour in colours.items():
            pts = [r for r in rows if r["formation_spread_m"] == spread and r["scheme"] == label]
            if not pts:
                continue
            x = [r["n_uavs"] for r in pts]
            y = [r["fraction_of_fleet_optimum"] for r in pts]
            ax.plot(x, y, color=colour, linestyle=lines[k % len(lines)], label=f"{label}, {spread:g} m")
            for xi, yi, r in zip(x, y, pts, strict=True):
                exact = r["bound"] == "fleet_optimum"
                ax.plot(xi, yi, markers[label], color=colour, markerfacecolor=colour if exact else "white")
    ax.set_title("hollow markers: fraction of the upper bound fleet_group_bound", fontsize=8)
    ax.set_xlabel("fleet size N (UAVs)")
    ax.set_ylabel("fraction of fleet_optimum (or its bound)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    png = out_dir / "fleet_size.png"
    with atomic_path(png) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return {"csv": csv_path, "png": png}
