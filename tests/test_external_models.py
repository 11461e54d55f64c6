"""Public humanoids nobody here wrote, loaded as their packages ship them.

* gymnasium's ``humanoid.xml`` (springs, damping, force-free tendons, 3 ms steps, no sites);
* dm_control's CMU humanoid ``humanoid_CMU.xml`` (56 sprung and damped hinges, 2 ms steps,
  self-overlapping geoms at the root);
* the Unitree G1 URDF of example-robot-data (29 revolute joints, STL meshes, no actuators, no
  floor, no rotor inertia).

gymnasium comes with the ``dev`` extra; dm_control and example-robot-data are heavier (about
500 MB together) and come with the ``external`` extra (``make test-external``). A model whose
package is not installed is skipped, and says so.

Each model is inspected in both bases, and runs a behavior file written here against the
installed file: on a fixed base a 5 cm reach of the left hand held to 5 mm; on a floating base
the model compiles with its feet as supports and the controller runs on it. The files leave
``rate:`` out: the default, the fastest whole-step rate not above 1 kHz, is the model's step.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from wbcspec import cli

HAND_TOLERANCE = 5e-3  # [m], the largest error of the reaching hand on a fixed base


@dataclass(frozen=True)
class ExternalModel:
    """A model file of an installed package and what a behavior file needs to drive it.

    Attributes:
        package: the distribution that ships it.
        relative_path: the file inside the package's folder (or, for a data package, inside its
            installed files).
        rate: the default control rate [Hz] the files get: the model's own step.
        hand: the left hand's frame and the point on it [m].
        joints: initial joint values [rad] where the model's zero is outside a joint's range.
        contacts: the feet's frames.
        base_position: the floating base's start [m], feet on the floor.
        joint_names: a few joints ``wbc inspect`` must list.
        data_package: the package is data only (no module): the file is among its files.
        extra: the project's extra that installs the package.
    """

    package: str
    relative_path: str
    rate: float
    hand: tuple[str, tuple[float, float, float]]
    contacts: tuple[str, str]
    base_position: tuple[float, float, float]
    joint_names: tuple[str, ...]
    joints: dict[str, float] = field(default_factory=dict)
    data_package: bool = False
    extra: str = "external"
    # What `wbc check` says of the feet as flat supports; "" when it accepts them.
    feet_refused: str = ""

    def path(self) -> Path:
        """The installed file; skips the test when the package is absent."""
        if self.data_package:
            try:
                distribution = importlib.metadata.distribution(self.package)
            except importlib.metadata.PackageNotFoundError:
                pytest.skip(f"{self.package} is not installed (pip install '.[{self.extra}]')")
            return Path(distribution.locate_file(self.relative_path))
        spec = importlib.util.find_spec(self.package)
        if spec is None or not spec.submodule_search_locations:
            pytest.skip(f"{self.package} is not installed (pip install '.[{self.extra}]')")
        return Path(next(iter(spec.submodule_search_locations))) / self.relative_path


MODELS = {
    "gymnasium_humanoid": ExternalModel(
        package="gymnasium",
        relative_path="envs/mujoco/assets/humanoid.xml",
        rate=1.0 / 0.003,
        hand=("left_lower_arm", (0.18, 0.18, 0.18)),  # the left_hand sphere of that body
        contacts=("left_foot", "right_foot"),
        base_position=(0.0, 0.0, 1.298),
        joint_names=("abdomen_z", "right_knee", "left_elbow"),
        joints={"right_knee": -0.1, "left_knee": -0.1},  # zero is outside [-160°, -2°]
        extra="dev",
        feet_refused="stands on a sphere geom",
    ),
    "cmu_humanoid": ExternalModel(
        package="dm_control",
        relative_path="suite/humanoid_CMU.xml",
        rate=500.0,
        hand=("lhand", (0.0, 0.0, 0.0)),
        contacts=("lfoot", "rfoot"),
        base_position=(0.0, 0.0, 0.9307),
        joint_names=("lfemurrz", "ltibiarx", "headrx"),
        joints={"ltibiarx": 0.1, "rtibiarx": 0.1},  # zero is outside [1°, 170°]
        feet_refused="stands on a capsule geom",
    ),
    "g1_urdf": ExternalModel(
        package="example-robot-data",
        relative_path=(
            "cmeel.prefix/share/example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"
        ),
        rate=500.0,
        hand=("left_rubber_hand", (0.0, 0.0, 0.0)),
        contacts=("left_ankle_roll_link", "right_ankle_roll_link"),
        base_position=(0.0, 0.0, 0.7634),
        joint_names=("left_hip_pitch_joint", "waist_yaw_joint", "right_wrist_yaw_joint"),
        # Knees bent: with straight legs the feet's support directions are nearly singular.
        joints={
            f"{side}_{joint}": value
            for side in ("left", "right")
            for joint, value in (
                ("hip_pitch_joint", -0.3),
                ("knee_joint", 0.6),
                ("ankle_pitch_joint", -0.3),
            )
        },
        data_package=True,
    ),
}


def wbc(*args: str | Path):
    return CliRunner().invoke(cli.app, [str(arg) for arg in args])


def write_file(folder: Path, name: str, document: dict) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def reach_file(folder: Path, model: ExternalModel, name: str) -> Path:
    """The left hand 5 cm forward and 5 cm up in 1 s (minimum jerk), held 0.5 s; posture held."""
    frame, point = model.hand
    return write_file(
        folder,
        f"{name}_reach",
        {
            "name": f"{name}_reach",
            "robot": str(model.path()),
            "base": "fixed",
            "duration": 1.5,
            "initial": {"joints": dict(model.joints)},
            "behaviors": [
                {
                    "name": "left_hand",
                    "type": "position",
                    "frame": frame,
                    "point": list(point),
                    "priority": 0,
                    "gains": {"frequency": 3.0, "damping_ratio": 1.0},
                    "target": {
                        "relative": True,
                        "waypoints": [{"time": 1.0, "value": [0.05, 0.0, 0.05]}],
                    },
                },
                {
                    "name": "posture",
                    "type": "posture",
                    "priority": 1,
                    "gains": {"frequency": 1.0, "damping_ratio": 1.0},
                    "target": "hold",
                },
            ],
        },
    )


def balance_file(folder: Path, model: ExternalModel, name: str, duration: float) -> Path:
    """Standing on both feet: centre of mass held over them, posture held."""
    return write_file(
        folder,
        f"{name}_balance",
        {
            "name": f"{name}_balance",
            "robot": str(model.path()),
            "base": "floating",
            "duration": duration,
            "contacts": list(model.contacts),
            "initial": {"base_position": list(model.base_position), "joints": dict(model.joints)},
            "behaviors": [
                {"name": "balance", "type": "com", "priority": 0, "target": "hold"},
                {
                    "name": "posture",
                    "type": "posture",
                    "priority": 1,
                    "gains": {"frequency": 1.0, "damping_ratio": 1.0},
                    "target": "hold",
                },
            ],
        },
    )


def run_metrics(path: Path) -> dict:
    """`wbc run FILE --no-record --metrics`: its metrics, after checking it ran to the end."""
    metrics_path = path.with_suffix(".json")
    result = wbc("run", path, "--no-record", "--quiet", "--metrics", metrics_path)
    assert result.exit_code == 0, result.output
    metrics = json.loads(metrics_path.read_text())
    assert metrics["diverged"] is False, result.output
    for behavior in metrics["behaviors"]:
        assert all(
            math.isfinite(behavior[key]) for key in ("rms_error", "max_error", "final_error")
        )
    return metrics


@pytest.fixture(params=sorted(MODELS), scope="module")
def model_name(request) -> str:
    return request.param


@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_inspect_lists_the_model(model_name: str, base: str) -> None:
    model = MODELS[model_name]
    result = wbc("inspect", model.path(), "--base", base)
    assert result.exit_code == 0, result.output
    assert f"base {base}" in result.stdout
    for joint in model.joint_names:
        assert joint in result.stdout


@pytest.mark.slow
def test_reach_holds_the_hand_on_a_fixed_base(model_name: str, tmp_path: Path) -> None:
    model = MODELS[model_name]
    path = reach_file(tmp_path, model, model_name)
    check = wbc("check", path)
    assert check.exit_code == 0, check.output
    metrics = run_metrics(path)
    hand = next(b for b in metrics["behaviors"] if b["name"] == "left_hand")
    assert hand["max_error"] < HAND_TOLERANCE, hand
    assert metrics["saturated_ticks"] == 0
    assert metrics["control_dt_s"] == pytest.approx(1.0 / model.rate)
    assert metrics["ticks"] == round(1.5 * model.rate)


def test_floating_base_takes_or_refuses_the_feet_as_soles(model_name: str, tmp_path: Path):
    """A foot that is no flat sole is refused, saying what it found (a sphere, capsules off the
    frame's plane); the G1's four sphere soles 35 mm below its ankle frames are taken as one."""
    model = MODELS[model_name]
    path = balance_file(tmp_path, model, model_name, duration=0.2)
    result = wbc("check", path)
    if not model.feet_refused:
        assert result.exit_code == 0, result.output
        return
    assert result.exit_code == 1, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == len(model.contacts), lines
    for line, foot in zip(lines, model.contacts, strict=True):
        assert f"'{foot}'" in line and model.feet_refused in line, line


@pytest.mark.slow
def test_the_urdf_humanoid_stands_five_seconds(tmp_path: Path) -> None:
    model = MODELS["g1_urdf"]
    """Its feet's soles are four 5 mm spheres 35 mm below the ankle frames, and its ankle links
    weigh 0.07 kg (no rotor inertia in the URDF): it stands, the CoM held within a millimetre."""
    metrics = run_metrics(balance_file(tmp_path, model, "g1_urdf", duration=5.0))
    assert metrics["fell"] is False
    assert metrics["duration_s"] == pytest.approx(5.0)
    balance = next(b for b in metrics["behaviors"] if b["name"] == "balance")
    assert balance["max_error"] < 1e-3, balance
    assert metrics["supports"]["unilateral_violation_ticks"] == 0


ROBOTS_FOLDER = "cmeel.prefix/share/example-robot-data/robots/"
# More URDFs of example-robot-data: loaded, or refused in one line that says why.
OTHER_URDFS = {
    # Meshes with no enclosed volume: the URDF's inertias are used, so they compile.
    "alex_description/urdf/alex_nub_hands.urdf": None,
    "talos_data/robots/talos_reduced.urdf": "'arm_left_1_joint', 'arm_left_2_joint'",
    "panda_description/urdf/panda.urdf": "joint #0 ('panda_finger_joint2' and 'panda_finger_joint1')",
    "baxter_description/urdf/baxter.urdf": "meshes MuJoCo cannot read",
    # 19 massless links between its joints, folded into the links they move.
    "human_description/robots/human.urdf": None,
}


@pytest.mark.parametrize("relative_path", sorted(OTHER_URDFS))
def test_other_urdfs_load_or_say_why_not(relative_path: str) -> None:
    model = ExternalModel(
        package="example-robot-data",
        relative_path=ROBOTS_FOLDER + relative_path,
        rate=500.0,
        hand=("", (0.0, 0.0, 0.0)),
        contacts=("", ""),
        base_position=(0.0, 0.0, 0.0),
        joint_names=(),
        data_package=True,
    )
    result = wbc("inspect", model.path(), "--base", "floating")
    expected = OTHER_URDFS[relative_path]
    if expected is None:
        assert result.exit_code == 0, result.output
        return
    assert result.exit_code == 1
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    assert expected in lines[0], lines[0]


def write_behavior_files(folder: Path) -> list[Path]:
    """The behavior files of these tests, for the installed models, into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, model in MODELS.items():
        try:
            written.append(reach_file(folder, model, name))
            written.append(balance_file(folder, model, name, 5.0 if name == "g1_urdf" else 1.0))
        except pytest.skip.Exception as skipped:
            print(f"{name}: {skipped.msg}")
    return written


if __name__ == "__main__":
    import sys

    # `python tests/test_external_models.py FOLDER` writes the files the README's figures use.
    for path in write_behavior_files(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/external")):
        print(path)
