"""The README's table of the paper's experiments, computed from the JSON that `make figures` writes.

`make figures` runs ``wbc compare controllers`` (all four controllers) on each
``behaviors/paper/<name>.yaml`` into ``docs/figures/<name>.json``, and on
``behaviors/standing/multitask.yaml`` into ``docs/figures/standing_multitask.json``; this module
turns those files into the markdown table, so the README never holds a typed number::

    python -m wbcspec.paper_table docs/figures                      # print the table
    python -m wbcspec.paper_table docs/figures --readme README.md   # rewrite it in the README

In the README the table sits between the `BEGIN` and `END` marker comments; a test compares that
block with what this module prints from the committed JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from wbcspec.controller_names import CONTROLLERS
from wbcspec.recording.paths import CONTROLLER_LABELS
from wbcspec.units import display_scale, display_unit

BEGIN = "<!-- paper-table: written by `make figures` from docs/figures/*.json -->"
END = "<!-- /paper-table -->"


@dataclass(frozen=True)
class Row:
    """One line of the table: a measure of some behaviors of one experiment.

    Attributes:
        experiment: stem of the behavior file and of its JSON (``elbow_oscillation``).
        behaviors: names of the behaviors measured; several are shown as ``a / b``.
        label: what the row measures, in words.
        measure: ``rms`` (RMS error), ``max`` (largest error) or ``start_end`` (initial → final).
        claim: what the paper says about it (empty for a second row of an experiment).
        file: the behavior file under ``behaviors/``; default ``paper/<experiment>.yaml``.
    """

    experiment: str
    behaviors: tuple[str, ...]
    label: str
    measure: str
    claim: str = ""
    file: str = ""

    @property
    def behavior_file(self) -> str:
        return self.file or f"paper/{self.experiment}.yaml"


ROWS = (
    Row(
        "elbow_oscillation",
        ("left_elbow",),
        "elbow, RMS error",
        "rms",
        "the dynamically consistent controller tracks the elbow; (28) barely moves it (Figs. 5-6)",
    ),
    Row("elbow_oscillation", ("left_hand",), "held hand, max error", "max"),
    Row(
        "conflicting_posture",
        ("posture",),
        "posture error, start → end",
        "start_end",
        "the dynamically consistent controller locally minimizes the posture error; (28) "
        "increases it (Figs. 7-8)",
    ),
    Row("conflicting_posture", ("left_hand",), "held hand, max error", "max"),
    Row(
        "multitask",
        ("left_hand", "right_hand"),
        "hands, max error",
        "max",
        "both hands fixed, CoM controlled, distance kept to an obstacle (Fig. 3)",
    ),
    Row("multitask", ("keep_away",), "deepest entry into the obstacle threshold", "max"),
    Row(
        "standing_multitask",
        ("left_hand", "right_hand"),
        "hands, max error",
        "max",
        "not in the paper: Fig. 3's behaviors standing on the feet",
        "standing/multitask.yaml",
    ),
    Row(
        "standing_multitask", ("balance",), "CoM, max error", "max", file="standing/multitask.yaml"
    ),
)


def _number(value: float, unit: str) -> str:
    # Lengths in mm with three significant digits; angles in rad to the mrad.
    return f"{value * display_scale(unit):.3g}" if unit == "m" else f"{value:.3f}"


def _cell(metrics: dict, row: Row) -> str:
    if metrics.get("diverged"):
        return f"diverged at {metrics.get('diverged_time_s', metrics['duration_s']):.2f} s"
    if metrics.get("fell"):
        # A fallen robot's errors are the fall's, not the behaviors'.
        return f"fell at {metrics['fell_at_s']:.2f} s"
    by_name = {behavior["name"]: behavior for behavior in metrics["behaviors"]}
    values = []
    for name in row.behaviors:
        if name not in by_name:
            raise ValueError(f"{row.experiment}: no behavior '{name}' in the figures' JSON")
        behavior = by_name[name]
        unit = behavior["unit"]
        if row.measure == "start_end":
            values.append(
                f"{_number(behavior['initial_error'], unit)} → "
                f"{_number(behavior['final_error'], unit)}"
            )
        else:
            values.append(_number(behavior[f"{row.measure}_error"], unit))
    return " / ".join(values) + f" {display_unit(unit)}"


def load_figures(folder: Path) -> dict[str, dict]:
    """The `make figures` JSON of every experiment in `ROWS`, by experiment name.

    Raises:
        FileNotFoundError: a JSON file is missing (run `make figures`).
    """
    experiments = dict.fromkeys(row.experiment for row in ROWS)
    return {name: json.loads((folder / f"{name}.json").read_text()) for name in experiments}


def table(figures: dict[str, dict]) -> str:
    """The markdown block: one sentence on the conditions, then the table (no markers)."""
    first = figures[ROWS[0].experiment]["controllers"][CONTROLLERS[0]]
    rate = round(1.0 / first["control_dt_s"])
    rate_text = f"{rate / 1000:g} kHz" if rate >= 1000 else f"{rate} Hz"
    # Every file on the first one's base, but those named.
    others = sorted(
        {
            f"`{row.behavior_file}`"
            for row in ROWS
            if _any_controller(figures[row.experiment])["base"] != first["base"]
        }
    )
    base = f"{first['base']} base" + (
        f" (floating: {', '.join(others)})" if others and first["base"] == "fixed" else ""
    )
    conditions = f"{first['robot']}, {base}, {rate_text}, {first['duration_s']:g} s"
    lines = [
        f"Measured with `make figures` ({conditions}; errors as the Euclidean norm of each "
        "behavior's error vector):",
        "",
        "| file | behavior | "
        + " | ".join(CONTROLLER_LABELS[name] for name in CONTROLLERS)
        + " | paper's claim |",
        "|---|---|" + "---|" * len(CONTROLLERS) + "---|",
    ]
    previous = None
    for row in ROWS:
        controllers = figures[row.experiment]["controllers"]
        missing = [name for name in CONTROLLERS if name not in controllers]
        if missing:
            raise ValueError(
                f"{row.experiment}: no figures for {', '.join(missing)} in the JSON: run `make figures`"
            )
        name = f"`{row.behavior_file}`" if row.experiment != previous else ""
        cells = [_cell(controllers[controller], row) for controller in CONTROLLERS]
        lines.append(f"| {name} | {row.label} | {' | '.join(cells)} | {row.claim} |")
        previous = row.experiment
    return "\n".join(lines) + "\n"


def _any_controller(payload: dict) -> dict:
    return next(iter(payload["controllers"].values()))


def _block_span(text: str) -> tuple[int, int]:
    """Where the block's content begins and ends (after BEGIN, before END).

    Raises:
        ValueError: the markers are missing or out of order.
    """
    start = text.find(BEGIN)
    end = text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"the README has no '{BEGIN}' ... '{END}' block")
    return start + len(BEGIN), end


def replace_block(text: str, block: str) -> str:
    """The README text with the block between the markers replaced."""
    start, end = _block_span(text)
    # Blank lines around the block keep the markers out of the table in every markdown renderer.
    return text[:start] + "\n\n" + block + "\n" + text[end:]


def readme_block(text: str) -> str:
    """The block between the markers of a README, as `table` returns it."""
    start, end = _block_span(text)
    return text[start:end].strip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m wbcspec.paper_table", description=(__doc__ or "").split("\n\n")[0]
    )
    parser.add_argument("folder", type=Path, help="folder of the JSON files (docs/figures)")
    parser.add_argument("--readme", type=Path, help="rewrite the table in this README")
    args = parser.parse_args(argv)
    try:
        block = table(load_figures(args.folder))
        if args.readme is not None:
            args.readme.write_text(replace_block(args.readme.read_text(), block))
            print(f"table written into {args.readme}")
        else:
            sys.stdout.write(block)
    except FileNotFoundError as error:
        print(f"error: {error.filename} not found: run `make figures`", file=sys.stderr)
        return 1
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
