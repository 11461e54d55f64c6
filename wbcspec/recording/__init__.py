"""Recording simulated runs to Rerun: one ``.rrd`` file and/or a live viewer.

* `stream`: `Recording`, the file (and viewer) that holds one or more runs, with its properties
  and default blueprint;
* `recorder`: `RunRecorder`, one run's per-tick buffers, sent as columns (its docstring lists the
  entity paths);
* `scene`: MuJoCo geometry as Rerun primitives, the scene's framing, the support polygon's hull;
* `blueprint`: the default layout of a run or a comparison;
* `meta`: what is known of a run before it starts (behaviors, levels, limbs);
* `paths`: entity paths, short labels and the controllers' colours;
* `reader`: a recording read back (errors over time per run and behavior).
"""

import rerun as rr

from wbcspec.recording.blueprint import RunLayout, behavior_title, default_blueprint
from wbcspec.recording.buffers import CONTACT_EVERY, PUSH_FORCE_SCALE
from wbcspec.recording.meta import TaskMeta, controller_metadata, limb_groups
from wbcspec.recording.paths import CONTROLLER_COLORS, CONTROLLER_LABELS, part, root
from wbcspec.recording.recorder import FLUSH_EVERY, MARKER_EVERY, TIMELINE, RunRecorder
from wbcspec.recording.scene import convex_hull_2d, scene_frame
from wbcspec.recording.stream import DEFAULT_VIEWER_PORT, Recording, package_versions

__all__ = [
    "CONTACT_EVERY",
    "CONTROLLER_COLORS",
    "CONTROLLER_LABELS",
    "DEFAULT_VIEWER_PORT",
    "FLUSH_EVERY",
    "MARKER_EVERY",
    "PUSH_FORCE_SCALE",
    "TIMELINE",
    "Recording",
    "RunLayout",
    "RunRecorder",
    "TaskMeta",
    "behavior_title",
    "controller_metadata",
    "convex_hull_2d",
    "default_blueprint",
    "limb_groups",
    "package_versions",
    "part",
    "root",
    "rr",
    "scene_frame",
]
