"""Run the plan-only (analytical) walking controller in MuJoCo and measure it.

    python -m lipgym.walk --speed 0.3 [--lateral 0] [--yaw-rate 0] --duration 60 --seed 0
        [--preset classic] [--push-impulse N_s --push-dir x|y|-x|-y|DEG
        (--push-time s | --push-phase P [--push-step K])] [--no-step-adjust]
        [--joystick SEED [--joystick-ranges VX0 VX1 VY0 VY1 YAW0 YAW1]]
        [--json metrics.json] [--video walk.mp4] [--plot walk.png] [--plot-velocity v.png]

The robot starts standing in the crouch (the seed perturbs the joint angles slightly), walks with
the command for ``--duration`` seconds, then stops and stands for ``--stand`` seconds. A push is
one constant force at the pelvis for 0.1 s; ``--push-phase P`` starts it at the fraction ``P`` of
the stride from the lift-off of step ``--push-step`` (default 4; the push benchmark's phase),
``--push-dir`` takes a direction in degrees from the forward axis (counter-clockwise) or one of
the axes. ``--preset`` picks the controller (default: the registered ``cadence``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

import mujoco
import numpy as np

from lipgym.control import DEFAULT_PRESET, AnalyticalController, ControllerConfig, controller_preset
from lipgym.control.controller import pelvis_tilt
from lipgym.control.stabilizer import clip_to_support
from lipgym.gait import Command, check_plannable
from lipgym.gait.cadence import check_range_plannable
from lipgym.metrics import path_length
from lipgym.render import TrackingRenderer
from lipgym.robots import G1, LoadedRobot, load_model, reset_to_crouch
from lipgym.walk_plot import plot_velocity, plot_walk
from lipgym.walk_scenario import (
    JOYSTICK_RANGES,
    WalkResult,
    WalkScenario,
    joystick_commands,
    push_phase_time,
    push_unit,
)

__all__ = [
    "WalkResult",
    "WalkScenario",
    "joystick_commands",
    "main",
    "path_length",
    "plot_walk",
    "push_phase_time",
    "simulate_walk",
]


def is_fallen(data: mujoco.MjData, robot: LoadedRobot, non_foot_contact: bool) -> bool:
    """Fallen: pelvis below 0.45 m, tilted more than 0.7 rad, or a non-foot body on the floor."""
    if non_foot_contact:
        return True
    root = int(robot.model.body_jntadr[robot.pelvis_id])
    qadr = int(robot.model.jnt_qposadr[root])
    dadr = int(robot.model.jnt_dofadr[root])
    tilt, _ = pelvis_tilt(data, qadr, dadr)
    return bool(data.xpos[robot.pelvis_id][2] < 0.45 or np.max(np.abs(tilt)) > 0.7)


def _zmp_outside(out, robot: LoadedRobot, data: mujoco.MjData) -> bool | None:
    c = out.contacts
    if not np.all(np.isfinite(c.zmp)):
        return None
    loaded = c.loaded
    if not loaded.any():
        return None
    yaws = np.array(
        [
            math.atan2(data.xmat[leg.foot_body_id][3], data.xmat[leg.foot_body_id][0])
            for leg in robot.legs
        ]
    )
    half = robot.legs[0].sole.half_size
    inside = clip_to_support(c.zmp, c.sole_centre[:, :2], yaws, half, loaded, 0.0)
    return bool(np.hypot(*(inside - c.zmp)) > 1e-3)


def simulate_walk(
    scenario: WalkScenario,
    robot: LoadedRobot | None = None,
    config: ControllerConfig | None = None,
    video_frames: list | None = None,
    renderer: TrackingRenderer | None = None,
    fps: int = 30,
) -> WalkResult:
    """Run one scenario with the plan-only controller; returns its metrics.

    ``video_frames`` (a list) collects RGB frames from ``renderer`` at ``fps``.
    """
    import time

    robot = load_model(G1) if robot is None else robot
    config = ControllerConfig() if config is None else config
    if scenario.step_adjust is not None:
        config = dataclasses.replace(
            config,
            step_adjust=dataclasses.replace(config.step_adjust, enabled=scenario.step_adjust),
        )
    model = robot.model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(scenario.seed)
    reset_to_crouch(model, data, robot, rng=rng, noise=scenario.init_noise)
    data.ctrl[:] = robot.crouch_ctrl
    for _ in range(round(scenario.settle / model.opt.timestep)):
        mujoco.mj_step(model, data)
    ctl = AnalyticalController(robot, config)
    ctl.reset(data, Command(scenario.speed, scenario.lateral, scenario.yaw_rate))
    start = np.array(data.subtree_com[robot.pelvis_id][:2])  # for a run too short to smooth
    dt_phys = model.opt.timestep
    push_force = np.zeros(6)
    dx, dy = push_unit(scenario.push_dir)
    if scenario.push_impulse > 0 and scenario.push_duration > 0:
        f = scenario.push_impulse / scenario.push_duration
        push_force[:2] = (f * dx, f * dy)
    delivered = 0.0
    n_phys = 0  # physics steps since walking started
    push_first = round(scenario.push_time / dt_phys)
    push_steps = round(scenario.push_duration / dt_phys) if scenario.push_impulse > 0 else 0
    if push_steps:
        push_force[:2] *= scenario.push_duration / (push_steps * dt_phys)  # exact impulse
    com_err, zmp_err, outside, torque_ratio = [], [], [], 0.0
    limits = np.concatenate([leg.torque_limits for leg in robot.legs])
    leg_dofs = robot.leg_dof_adr
    keys = ("t", "com", "com_ref", "zmp", "zmp_ref", "zmp_des", "dcm", "dcm_ref", "contact", "next")
    keys += ("cmd", "com_vel", "heading")
    series: dict[str, list] = {k: [] for k in keys}
    feet_log: list = []
    com_path: list = []
    fell, fall_time, stopped = False, None, False
    tick_times: list[float] = []
    total = scenario.duration + scenario.stand
    frame_every = max(1, round(1.0 / (fps * config.control_dt)))
    n_tick = 0
    wall0 = time.perf_counter()
    schedule = list(scenario.commands)
    command = (scenario.speed, scenario.lateral, scenario.yaw_rate)
    while ctl.time(data) < total - 1e-9:
        t = ctl.time(data)
        while schedule and not stopped and t >= schedule[0][0] - 1e-9:
            command = schedule.pop(0)[1:]
            ctl.set_command(Command(*command), data)
        if not stopped and t >= scenario.duration:
            ctl.stop(data)
            stopped = True
        out = ctl.step(data)
        tick_times.append(out.tick_time)
        data.ctrl[:] = out.ctrl
        for _ in range(ctl.substeps):
            # the push covers whole physics steps, counted (no float time comparison)
            if push_first <= n_phys < push_first + push_steps:
                data.xfrc_applied[robot.pelvis_id] = push_force
                delivered += float(np.hypot(*push_force[:2])) * dt_phys
            else:
                data.xfrc_applied[robot.pelvis_id] = 0.0
            mujoco.mj_step(model, data)
            n_phys += 1
        n_tick += 1
        com_err.append(np.sum((out.com[:2] - out.ref.com_pos) ** 2))
        com_path.append(out.com[:2].copy())
        if np.all(np.isfinite(out.contacts.zmp)):
            zmp_err.append(np.sum((out.contacts.zmp - out.ref.zmp) ** 2))
        o = _zmp_outside(out, robot, data)
        if o is not None:
            outside.append(o)
        torque_ratio = max(
            torque_ratio, float(np.max(np.abs(data.qfrc_actuator[leg_dofs]) / limits))
        )
        if scenario.record:
            series["t"].append(t)
            series["com"].append(out.com[:2].copy())
            series["com_ref"].append(out.ref.com_pos.copy())
            series["zmp"].append(out.contacts.zmp.copy())
            series["zmp_ref"].append(out.ref.zmp.copy())
            series["zmp_des"].append(out.stab.zmp_desired.copy())
            series["dcm"].append(out.com[:2] + out.com_vel[:2] / config.gait.omega)
            series["dcm_ref"].append(out.ref.dcm.copy())
            series["contact"].append(out.contacts.fz > 20.0)
            series["next"].append(out.ref.next_footsteps[:, :2].copy())
            series["cmd"].append((0.0, 0.0, 0.0) if stopped else command)
            series["com_vel"].append(out.com_vel[:2].copy())
            rot = data.xmat[robot.pelvis_id]
            series["heading"].append(math.atan2(rot[3], rot[0]))  # pelvis yaw (rad)
            feet_log.append(out.ref.feet[:, :3].copy())
        if video_frames is not None and renderer is not None and n_tick % frame_every == 0:
            video_frames.append(renderer.render(data))
        if is_fallen(data, robot, out.contacts.non_foot_contact):
            fell, fall_time = True, ctl.time(data)
            break
    wall = time.perf_counter() - wall0
    end = np.array(data.subtree_com[robot.pelvis_id][:2])
    sim_time = ctl.time(data)
    distance = path_length(
        np.array(com_path), round(2 * config.gait.step_duration / config.control_dt)
    )
    if not com_path:
        distance = float(np.hypot(*(end - start)))
    walk_time = min(sim_time, scenario.duration) if scenario.duration > 0 else sim_time
    ticks_per_20ms = 0.02 / config.control_dt
    med = float(np.median(tick_times)) if tick_times else 0.0
    plan = ctl.planner.plan
    res = WalkResult(
        distance_m=distance,
        mean_speed_mps=distance / walk_time if walk_time > 0 else 0.0,
        fell=fell,
        fall_time_s=fall_time,
        duration_s=sim_time,
        com_rms_m=float(np.sqrt(np.mean(com_err))) if com_err else float("nan"),
        zmp_rms_m=float(np.sqrt(np.mean(zmp_err))) if zmp_err else float("nan"),
        zmp_outside_fraction=float(np.mean(outside)) if outside else float("nan"),
        max_torque_ratio=torque_ratio,
        steps=plan.first_index + sum(1 for t in plan.t_land if -math.inf < t <= sim_time),
        controller_us_per_tick=med * 1e6,
        controller_us_per_20ms=med * 1e6 * ticks_per_20ms,
        realtime_factor=sim_time / wall if wall > 0 else float("inf"),
        push_delivered_Ns=delivered,
        step_adjustments=ctl.adjuster.n_adjustments,
    )
    if scenario.record:
        res.series = {k: np.array(v) for k, v in series.items()}
        res.series["feet"] = np.array(feet_log)
        res.series["push"] = np.array(
            [scenario.push_time, scenario.push_time + scenario.push_duration, dx, dy]
            if push_steps
            else []
        )
        res.series["recovery"] = np.array(
            [[d.t, *d.shifts.ravel(), *d.sooner, float(d.stop)] for d in ctl.recovery.decisions]
        ).reshape(-1, 8)
    return res


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(prog="python -m lipgym.walk", description=__doc__.split("\n")[0])
    p.add_argument("--speed", type=float, default=0.25, help="forward speed (m/s)")
    p.add_argument("--lateral", type=float, default=0.0, help="lateral speed (m/s)")
    p.add_argument("--yaw-rate", type=float, default=0.0, help="turning rate (rad/s)")
    p.add_argument("--duration", type=float, default=10.0, help="walking time (s)")
    p.add_argument("--stand", type=float, default=2.0, help="standing time after the stop (s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--push-impulse", type=float, default=0.0, help="pelvis push (N·s)")
    p.add_argument(
        "--push-dir", default="x", help="x, -x, y, -y or an angle in degrees from forward"
    )
    p.add_argument("--push-time", type=float, default=3.0, help="push start (s of walking)")
    p.add_argument(
        "--push-phase",
        type=float,
        help="push start as the fraction in [0, 1) of the stride from the lift-off of step "
        "--push-step (replaces --push-time)",
    )
    p.add_argument(
        "--push-step",
        type=int,
        default=4,
        help="the stride of --push-phase starts at this step's lift-off (1: the first swing; "
        "the push benchmark's is 4 on 0.8 s steps, 5 on the registered 0.49 s steps)",
    )
    p.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        help=f"controller preset (default: {DEFAULT_PRESET}, the registered one)",
    )
    p.add_argument(
        "--stop-and-stand",
        action="store_true",
        help="recovery stepping may end the walk where a stop beats walking on "
        "(controller.recovery.stop_and_stand)",
    )
    p.add_argument("--no-step-adjust", action="store_true", help="disable step adjustment")
    p.add_argument("--step-adjust", action="store_true", help="enable step adjustment")
    p.add_argument("--json", help="write the metrics to this JSON file")
    p.add_argument("--video", help="write an mp4 (offscreen; MUJOCO_GL=egl)")
    p.add_argument("--plot", help="write a PNG of ZMP/CoM tracking and the footprints")
    p.add_argument(
        "--joystick",
        type=int,
        metavar="SEED",
        help="a random joystick instead of the fixed command: vx, vy, yaw rate redrawn every "
        "3–5 s within --joystick-ranges (joystick_commands, seeded)",
    )
    p.add_argument(
        "--joystick-ranges",
        type=float,
        nargs=6,
        default=tuple(x for r in JOYSTICK_RANGES.values() for x in r),
        metavar=("VX0", "VX1", "VY0", "VY1", "YAW0", "YAW1"),
        help="the joystick's ranges (m/s, m/s, rad/s)",
    )
    p.add_argument("--plot-velocity", help="write a PNG of the velocity against the command")
    args = p.parse_args(argv)
    step_adjust = False if args.no_step_adjust else (True if args.step_adjust else None)
    try:
        config = controller_preset(args.preset)
        if args.stop_and_stand:
            stop = dataclasses.replace(config.recovery, stop_and_stand=True)
            config = dataclasses.replace(config, recovery=stop)
        push_time = args.push_time
        if args.push_phase is not None:
            push_time = push_phase_time(config, args.push_phase, args.push_step)
        push_unit(args.push_dir)
        commands = ()
        if args.joystick is None:  # a command the gait cannot plan is refused, never clipped
            command = Command(args.speed, args.lateral, args.yaw_rate)
            check_plannable(command, config.gait, "--speed, --lateral, --yaw-rate")
        else:
            r = args.joystick_ranges
            check_range_plannable(r[0:2], r[2:4], r[4:6], config.gait, "--joystick-ranges")
            commands = joystick_commands(
                args.duration, args.joystick, vx=r[0:2], vy=r[2:4], yaw_rate=r[4:6]
            )
    except ValueError as e:  # ConfigError is one too
        p.error(str(e))
    scenario = WalkScenario(
        speed=args.speed,
        lateral=args.lateral,
        yaw_rate=args.yaw_rate,
        duration=args.duration,
        stand=args.stand,
        seed=args.seed,
        push_impulse=args.push_impulse,
        push_dir=args.push_dir,
        push_time=push_time,
        step_adjust=step_adjust,
        record=bool(args.plot or args.plot_velocity),
        commands=commands,
    )
    robot = load_model(G1)
    frames: list | None = None
    renderer = None
    if args.video:
        frames = []
        renderer = TrackingRenderer(robot)
    result = simulate_walk(scenario, robot, config, video_frames=frames, renderer=renderer)
    metrics = result.metrics()
    for k, v in metrics.items():
        print(f"{k:>24}: {v:.4g}" if isinstance(v, float) else f"{k:>24}: {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(metrics, fh, indent=2)
    if args.plot:
        plot_walk(result, args.plot)
    if args.plot_velocity:
        plot_velocity(result, args.plot_velocity, 2.0 * config.gait.step_duration)
    if args.video and frames:
        import imageio.v3 as iio

        iio.imwrite(args.video, np.stack(frames), fps=30, codec="libx264")
    return metrics


if __name__ == "__main__":
    main(sys.argv[1:])
