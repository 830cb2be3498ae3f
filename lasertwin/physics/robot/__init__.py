"""The Franka Panda that holds the CO2-laser fibre: a MuJoCo twin driven by a Pinocchio IK.

What it models
--------------
The fibre is held vertical over a spot of the specimen and moved along its own axis; the
distance d_f from the fibre tip to the tissue plane (along the beam axis) sets the spot size.  The
controller of the twin commands d_f at 100 Hz.  For scanning a region (lasertwin.tasks.region) the spot's
lateral position can be commanded too (:meth:`PandaTwin.command_tip_xy`: a streamed path point
and its velocity, followed under the same speed and acceleration limits on the lateral path;
the beam stays vertical); here

* a 1-D trapezoidal profile limits the fibre's Cartesian speed and acceleration (defaults 0.3 m/s
  and 2.4 m/s^2: the limits the lab's own Panda controller applies, comet-lab/Laser-Stylus-MQP;
  Franka's hardware limits 1.7 m/s and 13 m/s^2 bound what may be configured);
* a damped-least-squares IK on a Pinocchio model of the same URDF turns the profile into joint
  targets, one per IK period (default 10 ms, the command rate), holding the beam axis vertical over
  the target spot, with joint-limit clamping and a nullspace pull toward the home posture;
* MuJoCo runs the arm at 1 kHz (Franka's control rate): per joint an ``intvelocity`` servo
  (proportional) whose activation integrates the commanded joint velocity, so the position target
  is interpolated linearly inside ``mj_step(..., nstep=k)`` with no Python per 1 kHz step, and a
  ``velocity`` actuator (the servo's damping, on the velocity error) whose reference also carries
  the feedforward torque (joint damping, inertia and Coriolis torque of the reference motion, from
  Pinocchio's RNEA at the IK rate).  Splitting P and D keeps each actuator's force small, so the
  Franka torque limits (87 / 12 N m) stay meaningful.  Gravity is compensated exactly by MuJoCo's body ``gravcomp`` (Franka's controller also
  compensates gravity internally, so a position servo need not fight it).

What reaches the optics is the *measured* fibre-tip pose from MuJoCo (``data.site_xpos``), with
the servo's lag.

Chosen values and where they come from
--------------------------------------
* URDF, meshes, joint limits, effort and velocity limits: example-robot-data's ``panda.urdf``
  (franka_description), collision STL meshes only (MuJoCo cannot read the DAE visuals).
* Armature 0.1 kg m^2 and damping 1 N m s/rad per arm joint: mujoco_menagerie's
  franka_emika_panda (the URDF's damping 0.003 is a placeholder).
* Servo bandwidth 20 Hz, damping ratio 1: a stiff position-controlled arm (Franka's joint
  impedance controller is far below its internal loop); gains are set per joint from the joint-space
  inertia at the home posture, kp = (2 pi f)^2 M_ii, kv = 2 zeta (2 pi f) M_ii.
* Fibre holder: a 10 mm radius aluminium tube gripped by the fingers, tip 0.18 m from the flange
  (models/panda_laser/fibre_holder.xml; our design, the paper gives none).
* Reachable range: minimum d_f = holder clearance (10 mm); maximum from a sweep with the fibre
  vertical over the target, stopping where a joint comes within ``joint_limit_margin_rad`` of its
  limit, the IK no longer converges, the manipulability falls under the IK's damping threshold, or
  the fibre's maximum speed would need more than 80 % of a joint's velocity limit.  For the
  default layout (spot at the specimen centre, 0.5 m in front of the base) this gives
  d_f in [0.010, 0.548] m; the upper end is set by joint 4's speed as the arm stretches, far from
  any joint's position limit.

Bench poses (specimen, camera) come from lasertwin.physics.layout only.
"""

from lasertwin.exceptions import UnreachableError
from .config import FRANKA_MAX_ACCEL_M_PER_S2, FRANKA_MAX_SPEED_M_PER_S, RobotConfig
from .model import ARM_JOINTS, FINGER_JOINTS, HOLDER_PATH, MODELS_DIR, SCENE_PATH, build_pinocchio_model, panda_urdf_path
from .profile import clip_focus, trapezoid_advance
from .scene import build_spec, load_model, scene_paths
from .panda import FocusCommand, LateralCommand, PandaTwin
from .delay import CommandPath, command_arrival_s, newest_arrived

__all__ = [
    "RobotConfig",
    "CommandPath",
    "command_arrival_s",
    "newest_arrived",
    "FocusCommand",
    "LateralCommand",
    "PandaTwin",
    "ARM_JOINTS",
    "MODELS_DIR",
    "SCENE_PATH",
    "FRANKA_MAX_SPEED_M_PER_S",
    "FRANKA_MAX_ACCEL_M_PER_S2",
    "panda_urdf_path",
    "clip_focus",
    "trapezoid_advance",
    "build_spec",
    "load_model",
    "build_pinocchio_model",
    "scene_paths",
    "FINGER_JOINTS",
    "HOLDER_PATH",
    "UnreachableError",
]
