"""Error-over-time plots of a controller comparison (the paper's Figs. 5-8 as curves)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wbcspec.units import display_scale, display_unit


def plot_errors(compiled, results: dict, path: Path) -> None:
    """One panel per behavior, one curve per controller; written as a PNG.

    Args:
        compiled: the compiled behavior (for its name).
        results: controller name -> `RunResult`.
        path: PNG file to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    behaviors = results[names[0]].behaviors
    figure, axes = plt.subplots(
        len(behaviors), 1, figsize=(8, 2.4 * len(behaviors)), sharex=True, squeeze=False
    )
    for row, behavior in enumerate(behaviors):
        axis = axes[row, 0]
        for name in names:
            result = results[name]
            series = result.behaviors[row]
            axis.plot(
                result.times, np.array(series.errors) * display_scale(series.unit), label=name
            )
        axis.set_ylabel(f"{behavior.name}\nerror [{display_unit(behavior.unit)}]")
        axis.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    figure.suptitle(f"{compiled.name}: behavior errors by controller")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=80)
    plt.close(figure)
