"""MJCF scene of the block-stacking task (paper Section 3, Figure 2 left).

N free 4 cm cubes on a floor plane, no robot: the agent moves the cubes directly through
four motor actuators per cube (x, y, z force and yaw torque on the cube's free joint).
Constants are the authors' (StableCRL's `builderbench/creative_cube.py`, its scene XML and
`create_task_data.py`; docs/reference.md lists each with its source). One builder serves
every N in 1..9.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from repro.task import MAX_CUBES

HALF_SIZE = 0.02  # m; 4 cm cubes
DENSITY = 1240.0  # kg / m^3
CUBE_MASS = DENSITY * (2 * HALF_SIZE) ** 3  # about 0.0794 kg
JOINT_DAMPING = 0.1
JOINT_ARMATURE = 0.001
SOLREF = (0.01, 1.0)
"""Cube contact solref. The floor keeps MuJoCo's default (0.02, 1), as in the authors' scene;
MuJoCo averages the two solrefs of a contact pair, so cube-floor contacts use (0.015, 1)."""
SIM_DT = 0.005  # s, physics step
CONTROL_DT = 0.02  # s, one raw control step = 4 physics steps
GRAVITY = 9.81

# Actuator control ranges (docs/reference.md): x, y force, z force, yaw torque.
FORCE_XY = (-0.1, 0.1)
FORCE_Z = (0.0, 1.0)
TORQUE_YAW = (-0.1, 0.1)
CTRL_RANGES = (FORCE_XY, FORCE_XY, FORCE_Z, TORQUE_YAW)

# The authors' workspace box (creative_cube.py `_workspace_bounds`): PD waypoints span it,
# and with early termination a cube centre leaving it ends the episode.
WORKSPACE_LO = (-0.05, -0.35, 0.0)
WORKSPACE_HI = (0.45, 0.35, 0.5)
# Reset distribution (create_task_data.py, creative-N task 1): cube k's start box is
# x in START_X, y = (k - (N - 1) / 2) * START_SLOT, z = HALF_SIZE; boxes are permuted over
# the cubes at every reset. Goal: a vertical tower whose base is uniform in the box below.
START_X = (0.05, 0.10)
START_SLOT = 0.08
GOAL_BASE_LO = (0.22, -0.1)
GOAL_BASE_HI = (0.32, 0.1)


@dataclass(frozen=True)
class SolverOptions:
    """Simulation options that trade accuracy for speed (tuned against the tower test)."""

    iterations: int = 4
    ls_iterations: int = 8
    cone: str = "pyramidal"
    jacobian: str = "dense"
    eulerdamp: bool = False


def check_num_cubes(num_cubes: int) -> None:
    if not isinstance(num_cubes, int) or not 1 <= num_cubes <= MAX_CUBES:
        raise ValueError(f"num_cubes must be an integer in 1..{MAX_CUBES}, got {num_cubes!r}")


def build_mjcf(num_cubes: int, solver: SolverOptions = SolverOptions()) -> str:
    """The MJCF XML of a scene with `num_cubes` cubes (initial poses are set at reset)."""
    check_num_cubes(num_cubes)
    h = HALF_SIZE
    flags = "" if solver.eulerdamp else ' eulerdamp="disable"'
    bodies, actuators = [], []
    for i in range(num_cubes):
        bodies.append(
            f'    <body name="cube{i}" pos="{0.08 * i:.3f} 0 {h}">\n'
            f'      <joint name="cube{i}" type="free" />\n'
            f'      <geom name="cube{i}" type="box" size="{h} {h} {h}" density="{DENSITY}"'
            f' solref="{SOLREF[0]} {SOLREF[1]}" rgba="{0.2 + 0.08 * i:.2f} 0.4 0.8 1" />\n'
            "    </body>"
        )
        for axis, (lo, hi), gear in (
            ("x", FORCE_XY, "1 0 0 0 0 0"),
            ("y", FORCE_XY, "0 1 0 0 0 0"),
            ("z", FORCE_Z, "0 0 1 0 0 0"),
            ("yaw", TORQUE_YAW, "0 0 0 0 0 1"),
        ):
            actuators.append(
                f'    <motor name="cube{i}_{axis}" joint="cube{i}" gear="{gear}"'
                f' ctrllimited="true" ctrlrange="{lo} {hi}" />'
            )
    return f"""<mujoco model="stacking_{num_cubes}">
  <option timestep="{SIM_DT}" integrator="implicitfast" iterations="{solver.iterations}"
          ls_iterations="{solver.ls_iterations}" cone="{solver.cone}" jacobian="{solver.jacobian}">
    <flag{flags} />
  </option>
  <default>
    <joint damping="{JOINT_DAMPING}" armature="{JOINT_ARMATURE}" />
  </default>
  <visual><global offwidth="640" offheight="480" /></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".9 .9 .9" rgb2=".7 .7 .7" width="256" height="256" />
    <material name="grid" texture="grid" texrepeat="8 8" />
  </asset>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true" />
    <geom name="floor" type="plane" pos="0.2 0 0" size="0.5 0.5 0.05" material="grid" />
    <camera name="overview" pos="0.75 -0.55 0.45" xyaxes="0.707 0.707 0 -0.3 0.3 0.9" />
{chr(10).join(bodies)}
  </worldbody>
  <actuator>
{chr(10).join(actuators)}
  </actuator>
</mujoco>
"""


def build_model(num_cubes: int, solver: SolverOptions = SolverOptions()):
    """A compiled `mujoco.MjModel` of the scene."""
    return mujoco.MjModel.from_xml_string(build_mjcf(num_cubes, solver))
