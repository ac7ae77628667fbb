"""The environments' perturbations: pushes at the pelvis, domain randomization of the simulated
model (never of the controller's nominal model), one-tick latency and the rough heightfield
terrain."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from envtools import (
    PUSH,
    make,
    zeros,
)

from lipgym.control import measure_contacts
from lipgym.envs import PerturbationConfig
from lipgym.envs.perturbations import PushSchedule, RoughTerrain, subtree_masses


def model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Copies of every array field of a model (to compare two models, or one over time)."""
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        try:
            value = getattr(model, name)
        except Exception:  # some attributes need arguments or are write-only
            continue
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
    opt = model.opt
    out["opt"] = np.array([opt.timestep, opt.impratio, *opt.gravity, opt.tolerance])
    return out


def differing(a: dict, b: dict) -> list[str]:
    return sorted(
        k for k in a if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k], equal_nan=True)
    )


def com_velocity(u) -> np.ndarray:
    """Whole-robot CoM velocity of the env's current state (exact: on a copy, after forward)."""
    d = mujoco.MjData(u.model)
    mujoco.mj_copyData(d, u.model, u.data)
    mujoco.mj_forward(u.model, d)
    mujoco.mj_subtreeVel(u.model, d)
    return d.subtree_linvel[u.robot.pelvis_id].copy()


# --- 10. pushes ----------------------------------------------------------------------------------


def test_push_schedule_delivers_the_nominal_impulse():
    cfg = PerturbationConfig(
        push=True,
        push_impulse_range=(5.0, 5.0),
        push_interval_range=(1.0, 1.0),
        push_angle_range=(0.5, 0.5),
    )
    sched = PushSchedule(cfg)
    rng = np.random.default_rng(0)
    sched.reset(rng, 0.0)
    dt, total, active = 0.002, np.zeros(2), []
    for k in range(1000):
        f = sched.force_at(k * dt, dt, 0.3, rng)
        total += f * dt
        active.append(sched.current is not None)
    (push,) = sched.history
    assert push.t_start == pytest.approx(1.0, abs=dt)
    assert push.impulse == pytest.approx(5.0, rel=1e-12)
    assert push.delivered == pytest.approx(5.0, abs=1e-9)
    assert np.hypot(*total) == pytest.approx(5.0, abs=1e-9)
    assert sum(active) == 50 - 1  # 0.1 s of 2 ms steps; not active after its last one
    assert math.atan2(push.force[1], push.force[0]) == pytest.approx(0.3 + 0.5)  # heading + angle
    assert sched.next_time == pytest.approx(push.t_start + 0.1 + 1.0)


def test_pushes_are_delivered(robot, monkeypatch):
    """A 5 N·s push: the delivered impulse is the nominal one, the physics received it (momentum
    balance with the ground reaction), and the CoM velocity change is of the size J / m."""
    impulse, angle, t_push = 5.0, 2.0, 0.4  # N·s, rad from the heading, s
    acc = {"push": np.zeros(2), "ground": np.zeros(2)}
    real_step = mujoco.mj_step

    def step_and_account(m, d, nstep=1):
        for _ in range(nstep):  # the env steps runs of substeps with equal forces at once
            f_push = d.xfrc_applied[robot.pelvis_id, :2].copy()
            real_step(m, d)
            # after mj_step, contact/efc hold the forces this step integrated
            ground = measure_contacts(robot.model, d, robot).total_force[:2]
            acc["push"] += f_push * m.opt.timestep
            acc["ground"] += ground * m.opt.timestep

    monkeypatch.setattr(mujoco, "mj_step", step_and_account)
    runs = {}
    for push in (True, False):  # the same walk without the push: the baseline
        env = make(
            robot,
            push=push,
            push_impulse_range=(impulse, impulse),
            push_interval_range=(t_push, t_push),
            push_angle_range=(angle, angle),
        )
        u = env.unwrapped
        env.reset(seed=1, options={"command": (0.2, 0.0, 0.1)})
        for _ in range(round(t_push / 0.02)):
            _, _, _, _, info = env.step(zeros(env))
            assert not info["push_active"] and info["push_count"] == 0
        p0 = u.robot.mass * com_velocity(u)[:2]
        acc["push"][:], acc["ground"][:] = 0.0, 0.0
        active = []
        for _ in range(5):  # the 0.1 s push
            _, _, terminated, _, info = env.step(zeros(env))
            active.append(info["push_active"])
            assert not terminated
        p1 = u.robot.mass * com_velocity(u)[:2]
        runs[push] = (p1 - p0, acc["push"].copy(), acc["ground"].copy(), info, active, u)

    dp, j_push, j_ground, info, active, u = runs[True]
    dt = u.model.opt.timestep
    force = impulse / u.config.perturbation.push_duration
    assert active == [True] * 4 + [False]  # ends with the 5th env step
    assert info["push_count"] == 1
    assert info["push_nominal_Ns"] == pytest.approx(impulse, rel=1e-12)
    assert abs(info["push_impulse_Ns"] - impulse) <= force * dt + 1e-9
    assert np.hypot(*j_push) == pytest.approx(impulse, abs=force * dt + 1e-9)
    (p,) = u.pushes.history
    heading = u.controller.planner.reference(p.t_start).pelvis_yaw
    direction = math.atan2(p.force[1], p.force[0])
    assert math.remainder(direction - heading - angle, 2 * math.pi) == pytest.approx(0, abs=1e-9)
    # momentum balance: Δp = J_push + J_ground (measured ≈ 4e-4 N·s off)
    np.testing.assert_allclose(dp, j_push + j_ground, atol=0.01 * impulse)
    # the push's own effect on the CoM velocity, against the baseline walk
    dv = (dp - runs[False][0]) / u.robot.mass
    expected = impulse / u.robot.mass
    ratio = np.hypot(*dv) / expected
    cos = np.dot(dv, p.force) / (np.hypot(*dv) * np.hypot(*p.force))
    # measured 0.60–0.62 at the end of the push: the stance legs and ankles push back on the
    # ground (ΔJ_ground ≈ −0.38 J), so "≈ J/m within 30 %" does not hold on the ground
    assert 0.45 < ratio < 1.0
    assert cos > 0.98
    # without the ground's share the balance says it is all the push's
    dg = j_ground - runs[False][2]
    np.testing.assert_allclose(dv * u.robot.mass - dg, j_push, atol=0.01 * impulse)


def test_push_probability_sets_the_share_of_pushed_episodes():
    def pushed_share(p: float, n: int = 2000) -> float:
        sched = PushSchedule(PerturbationConfig(push=True, push_probability=p))
        rng = np.random.default_rng(1)
        count = 0
        for _ in range(n):
            sched.reset(rng, 0.0)
            count += math.isfinite(sched.next_time)
        return count / n

    assert pushed_share(1.0) == 1.0 and pushed_share(0.0) == 0.0
    assert pushed_share(0.3) == pytest.approx(0.3, abs=0.03)
    # p = 1 draws nothing extra: the same pushes as before the option existed
    a, b = np.random.default_rng(2), np.random.default_rng(2)
    PushSchedule(PerturbationConfig(push=True)).reset(a, 0.0)
    b.uniform(*PerturbationConfig().push_interval_range)  # the one draw of the first interval
    assert a.uniform() == b.uniform()
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="push_probability"):
            PerturbationConfig(push_probability=bad)


def test_no_pushes_when_off(robot):
    env = make(robot, push_interval_range=(0.1, 0.1))  # push=False
    env.reset(seed=0)
    for _ in range(30):
        _, _, _, _, info = env.step(zeros(env))
        assert info["push_count"] == 0 and info["push_impulse_Ns"] == 0.0
    np.testing.assert_array_equal(env.unwrapped.data.xfrc_applied, 0.0)


def test_observation_noise_does_not_change_the_pushes(robot):
    """Observation noise draws from its own stream: the same seed gives the same pushes
    whatever the observation size (joint vs plan action) or noise level."""
    kw = dict(
        push=True,
        push_impulse_range=(1.0, 3.0),
        push_interval_range=(0.2, 0.4),
        vx_range=(0.2, 0.2),
    )
    histories = []
    for extra in ({"obs_noise": 1.0}, {"obs_noise": 1.0, "action": "plan"}, {"obs_noise": 0.0}):
        env = make(robot, **kw, **extra)
        env.reset(seed=7)
        for _ in range(60):
            env.step(zeros(env))
        pushes = env.unwrapped.pushes.history
        histories.append([(p.t_start, p.impulse, *p.force.tolist()) for p in pushes])
    assert len(histories[0]) >= 3
    assert histories[0] == histories[1] == histories[2]


# --- 11. domain randomization --------------------------------------------------------------------


def test_randomization_draws_and_applies(robot):
    nominal_before = model_arrays(robot.model)
    env = make(robot, PUSH)
    u = env.unwrapped
    infos = []
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        infos.append(info["randomization"])
        m, r = u.model, info["randomization"]
        nom = robot.model
        assert set(r) == {"friction", "mass_scale_mean", "torso_mass_offset", "kp_scale"}
        assert not np.array_equal(m.body_mass, nom.body_mass)
        assert not np.array_equal(m.body_inertia, nom.body_inertia)
        assert not np.array_equal(m.geom_friction, nom.geom_friction)
        leg = robot.leg_actuator_ids
        np.testing.assert_allclose(
            m.actuator_gainprm[leg, 0], nom.actuator_gainprm[leg, 0] * r["kp_scale"]
        )
        np.testing.assert_allclose(
            m.actuator_biasprm[leg, 1:3], nom.actuator_biasprm[leg, 1:3] * r["kp_scale"]
        )
        torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso_link")
        assert 0.9 * nom.body_mass[torso] + r["torso_mass_offset"] <= m.body_mass[torso]
        # the subtree masses follow: MuJoCo's whole-robot CoM stays the mass-weighted mean
        np.testing.assert_allclose(m.body_subtreemass, subtree_masses(m), rtol=1e-12)
        d = u.data
        mujoco.mj_forward(m, d)
        com = (m.body_mass[1:, None] * d.xipos[1:]).sum(axis=0) / m.body_mass[1:].sum()
        np.testing.assert_allclose(d.subtree_com[robot.pelvis_id], com, atol=1e-9)
        # the sampled friction is the one the foot–floor contacts get
        for _ in range(3):
            env.step(zeros(env))
        floor = robot.floor_geom_id
        mu = [c.friction[0] for c in d.contact[: d.ncon] if floor in c.geom]
        assert mu and np.allclose(mu, r["friction"])
    assert all(infos[0][k] != infos[1][k] for k in infos[0])
    # same seed, same draw
    _, info = env.reset(seed=0)
    assert info["randomization"] == infos[0]
    assert differing(model_arrays(robot.model), nominal_before) == []  # nominal untouched


def test_no_randomization_keeps_the_nominal_model(robot):
    nominal_before = model_arrays(robot.model)
    env = make(robot)  # randomize=False
    _, info = env.reset(seed=0)
    assert info["randomization"] == {}
    sim = env.unwrapped.model
    assert sim is not robot.model  # a copy: the sim never writes into the nominal model
    assert differing(model_arrays(sim), model_arrays(robot.model)) == []
    # a randomized episode, then an unrandomized one on the same sim model: restored exactly
    env_r = make(robot, randomize=True)
    u = env_r.unwrapped
    env_r.reset(seed=3)
    u.randomizer.config = PerturbationConfig()  # randomize off from now on
    env_r.reset(seed=4)
    assert differing(model_arrays(u.model), model_arrays(robot.model)) == []
    assert differing(model_arrays(robot.model), nominal_before) == []


@pytest.mark.parametrize("latency", [True, False])
def test_latency_applies_the_previous_ticks_ctrl(robot, latency):
    env = make(robot, latency=latency)
    u = env.unwrapped
    env.reset(seed=0)
    env.step(zeros(env))
    applied, outputs = [], []
    real = u.controller.step

    def spy(data, zmp_offset=None):
        applied.append(data.ctrl.copy())  # what was applied during the previous tick
        out = real(data, zmp_offset=zmp_offset)
        outputs.append(out.ctrl.copy())
        return out

    u.controller.step = spy
    for _ in range(3):
        env.step(zeros(env))
    lag = 2 if latency else 1  # tick k applies the output of tick k − 1 (latency) or k
    assert len(outputs) == 3 * u.n_ticks
    for k in range(len(outputs) - lag):
        np.testing.assert_array_equal(applied[k + lag], outputs[k])


# --- rough terrain -------------------------------------------------------------------------------


def test_rough_terrain_is_a_heightfield_floor(robot):
    nominal_before = model_arrays(robot.model)
    env = make(robot, terrain="rough", rough_amplitude=0.03)
    u = env.unwrapped
    terrain = u.terrain
    floor = robot.floor_geom_id
    assert isinstance(terrain, RoughTerrain) and u.model is terrain.model
    assert u.model.geom_type[floor] == mujoco.mjtGeom.mjGEOM_HFIELD
    assert robot.model.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE
    assert u.model.ngeom == robot.model.ngeom
    np.testing.assert_array_equal(u.model.geom_bodyid, robot.model.geom_bodyid)
    assert make(robot).unwrapped.terrain is None  # flat by default

    heights = []
    for seed in (0, 1, 0):
        env.reset(seed=seed)
        h = terrain.heights.copy()
        heights.append(h)
        assert np.max(np.abs(h)) == pytest.approx(0.03)
        assert h.min() < -0.01 and h.max() > 0.01
        assert terrain.height(0.0, 0.0) == 0.0  # flat where the robot starts
        # MuJoCo's heightfield is where the heights say (a ray down onto grid nodes)
        rng = np.random.default_rng(seed)
        step = 2 * terrain.half_extent / (terrain.n - 1)
        geom = np.zeros(1, dtype=np.int32)
        for _ in range(10):
            i, j = rng.integers(0, terrain.n, size=2)
            x, y = -terrain.half_extent + j * step, -terrain.half_extent + i * step
            dist = mujoco.mj_ray(
                u.model, u.data, np.array([x, y, 1.0]), np.array([0, 0, -1.0]), None, 1, -1, geom
            )
            assert geom[0] == floor
            assert 1.0 - dist == pytest.approx(h[i, j], abs=1e-5)
    assert not np.array_equal(heights[0], heights[1])  # new bumps per episode ...
    np.testing.assert_array_equal(heights[0], heights[2])  # ... from the env's RNG
    assert differing(model_arrays(robot.model), nominal_before) == []


def test_rough_terrain_flat_start_and_extent(robot):
    terrain = RoughTerrain(robot, 0.02, half_extent=4.0)
    terrain.regenerate(np.random.default_rng(0))
    axis = np.linspace(-4.0, 4.0, terrain.n)
    r = np.hypot(*np.meshgrid(axis, axis))
    assert np.all(terrain.heights[r <= terrain.flat_radius] == 0.0)
    assert np.max(np.abs(terrain.heights[r > terrain.flat_radius + terrain.blend])) > 0.015
    flat = RoughTerrain(robot, 0.0, half_extent=2.0)
    flat.regenerate(np.random.default_rng(0))
    np.testing.assert_array_equal(flat.heights, 0.0)
    # the env sizes the heightfield for the farthest an episode can walk
    env = make(robot, terrain="rough", vx_range=(0.5, 0.5), max_episode_steps=1000)
    assert env.unwrapped.terrain.half_extent >= 0.5 * 1000 * 0.02


def test_heightfield_contacts_are_floor_contacts(robot):
    env = make(robot, terrain="rough", rough_amplitude=0.03)
    u = env.unwrapped
    env.reset(seed=2, options={"command": (0.3, 0.0, 0.0)})
    _, contacts, _, _ = u.controller.observe(u.data)
    assert np.all(contacts.n_foot_contacts > 0) and not contacts.non_foot_contact
    assert contacts.total_fz == pytest.approx(robot.mass * 9.81, rel=0.05)  # standing on it
    # walk onto the bumps: the feet touch the heightfield at its height
    off_flat = []
    for _ in range(250):
        _, _, terminated, _, _ = env.step(zeros(env))
        assert not terminated
        d = u.data
        m = measure_contacts(robot.model, d, robot)
        assert m.n_contacts == sum(robot.floor_geom_id in c.geom for c in d.contact[: d.ncon])
        for c in d.contact[: d.ncon]:
            h = u.terrain.height(c.pos[0], c.pos[1])
            assert c.pos[2] == pytest.approx(h, abs=0.01)
            off_flat.append(abs(h))
    assert max(off_flat) > 0.01  # it did stand on bumps


def test_rough_terrain_rendering_follows_the_new_heights(robot):
    kw = {"terrain": "rough", "rough_amplitude": 0.1, "render_mode": "rgb_array"}
    env = make(robot, **kw)
    env.reset(seed=0)
    first = env.render()
    env.reset(seed=1)  # new bumps: uploaded to the existing renderer
    second = env.render()
    fresh = make(robot, **kw)
    fresh.reset(seed=1)
    expected = fresh.render()  # a new renderer, made after the terrain was drawn
    assert not np.array_equal(first, second)
    np.testing.assert_array_equal(second, expected)
    env.close()
    fresh.close()
