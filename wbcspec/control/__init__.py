"""The paper's prioritized whole-body controller, in the modules of its seams.

* `hierarchy`: `PrioritizedController`, the levels' forces turned into torques under the
  supports and the bounds; `Stack`, a controller and the state it reads.
* `descent`: the levels descended one after the other, and the blends of what enters or leaves.
* `kernels`: the numeric steps of a level (whitening, rank decisions, the exact shortcuts) on
  plain arrays, with the derivation; `linalg`: the small linear-algebra helpers.
* `strategies`: the two paper controllers (eqs 17-26 and eq. 28) as the law each level follows.
* `stacking`: a level's behaviors evaluated and their acting rows stacked.
* `interface`: the settings, levels and outputs the controller's users see.
* `supports` and `soles`: the contact wrenches of a floating base; `bounds`: the torque and joint
  bounds inside the hierarchy.
"""

from wbcspec.control.hierarchy import PrioritizedController, Stack
from wbcspec.control.interface import ControllerSettings, ControlOutput, Level, LevelDiagnostics
from wbcspec.control.linalg import rank_blend_eigenvalues, symmetric_eigen, symmetric_eigenvalues
from wbcspec.control.stacking import MAX_BLENDS
from wbcspec.controller_names import ControllerName

__all__ = [
    "MAX_BLENDS",
    "ControlOutput",
    "ControllerName",
    "ControllerSettings",
    "Level",
    "LevelDiagnostics",
    "PrioritizedController",
    "Stack",
    "rank_blend_eigenvalues",
    "symmetric_eigen",
    "symmetric_eigenvalues",
]
