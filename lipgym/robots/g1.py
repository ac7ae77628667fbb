"""The Unitree G1 (29-DoF, rev 1.0) from MuJoCo Menagerie, as the default :class:`RobotSpec`.

Model facts (Menagerie ``unitree_g1/g1.xml``, MuJoCo 4.0.1): 500 Hz (``timestep`` 0.002 s),
``implicitfast``; mass 33.34 kg; every joint has a ``position`` actuator (kp 500, dampratio 1),
armature 0.01 and frictionloss 0.3; torque limits are the joints' ``actuatorfrcrange``. Each foot
(``*_ankle_roll_link``) has four contact spheres (r 5 mm) at x ∈ {−0.05, 0.12}, y ±0.025 (heel) and
±0.03 (toe), z −0.03: the sole plane is 3.5 cm below the ankle-roll origin, the sole 0.17 × 0.06 m
centred 3.5 cm ahead of it.

The crouch (``crouch_leg_qpos``) was solved with :func:`lipgym.robots.model.solve_crouch`: pelvis
upright, hip roll/yaw and ankle roll 0 (feet straight under the hip-roll joints, 0.237 m apart),
arms as in the Menagerie ``stand`` keyframe, hip pitch / knee / ankle pitch such that the feet are
flat, the whole-body CoM is 0.62 m above the sole plane and straight above the sole centres.
"""

from __future__ import annotations

from lipgym.robots.spec import RobotSpec

__all__ = ["G1"]

_LEG = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")

G1 = RobotSpec(
    name="unitree_g1",
    mjcf="unitree_g1/scene.xml",
    pelvis_body="pelvis",
    floor_geom="floor",
    leg_joints=(
        tuple(f"left_{j}_joint" for j in _LEG),
        tuple(f"right_{j}_joint" for j in _LEG),
    ),
    foot_bodies=("left_ankle_roll_link", "right_ankle_roll_link"),
    foot_sites=("left_foot", "right_foot"),
    leg_pitch_indices=(0, 3, 4),
    # hip pitch, hip roll, hip yaw, knee, ankle pitch, ankle roll (rad)
    crouch_leg_qpos=(-0.514144, 0.0, 0.0, 1.097114, -0.582969, 0.0),
    crouch_other_qpos=(
        ("left_shoulder_pitch_joint", 0.2),
        ("left_shoulder_roll_joint", 0.2),
        ("left_elbow_joint", 1.28),
        ("right_shoulder_pitch_joint", 0.2),
        ("right_shoulder_roll_joint", -0.2),
        ("right_elbow_joint", 1.28),
    ),
    crouch_pelvis_height=0.6988,
    com_height=0.62,
    leg_kp=(500.0, 500.0, 500.0, 500.0, 500.0, 500.0),
    leg_kd=(30.0, 30.0, 30.0, 30.0, 15.0, 15.0),
    leg_torque_limits=(88.0, 139.0, 88.0, 139.0, 50.0, 50.0),
    sole_size=(0.17, 0.06),
)
