"""Shared test helpers and hypothesis strategies."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; before mujoco is imported

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st

from lipgym.lip import PiecewisePolynomial


@pytest.fixture(scope="module")
def robot():
    """The G1, loaded once per test module (a module may change its model)."""
    from lipgym.robots import G1, load_model

    return load_model(G1)


@pytest.fixture(scope="package")
def trained_run(tmp_path_factory):
    """A 2048-step PPO run of ``train.py`` (2 envs, one process), shared by every test."""
    from runtools import TRAIN_ARGS

    from agents.training import cli as train_cli

    run = tmp_path_factory.mktemp("train") / "run"
    train_cli.main([*TRAIN_ARGS, "--run-dir", str(run)])
    return run


settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True)
settings.load_profile("ci")


@st.composite
def piecewise_polynomials(draw, max_pieces: int = 6, max_degree: int = 5, tail_degree: int = 1):
    """Random ZMP-like piecewise polynomials: jumps, degree <= 5, final constant or ramp."""
    n = draw(st.integers(1, max_pieces))
    t0 = draw(st.floats(-1.0, 1.0))
    durations = draw(st.lists(st.floats(0.05, 1.0), min_size=n - 1, max_size=n - 1))
    breaks = t0 + np.concatenate([[0.0], np.cumsum(durations)])
    coeff = st.floats(-1.0, 1.0)
    rows = []
    for j in range(n):
        deg = draw(st.integers(0, tail_degree if j == n - 1 else max_degree))
        rows.append(draw(st.lists(coeff, min_size=deg + 1, max_size=deg + 1)))
    return PiecewisePolynomial(breaks, rows)


def five_point_derivative(f, t, h=1e-3):
    """Fourth-order central difference of f at t (away from breaks)."""
    return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)


@pytest.fixture(scope="session")
def ray_head():
    """A Ray head on 127.0.0.1 (2 CPUs, a free port), started on first use and stopped after
    the tests (:func:`ray_cluster.ray_node`)."""
    from ray_cluster import ray_node

    with ray_node(2) as head:
        yield head
