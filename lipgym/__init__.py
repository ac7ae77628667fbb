"""lipgym: humanoid walking on a stable-inversion LIP gait, with residual RL on top.

``import lipgym`` registers the Gymnasium ids ``lipgym/G1Walk-v0`` and ``lipgym/G1WalkPush-v0``;
``gym.make("lipgym:lipgym/G1Walk-v0")`` works in a fresh interpreter (Gymnasium imports the module
named before the colon).
"""

__version__ = "0.1.0"


def _register() -> None:
    try:
        from lipgym.envs import register_envs
    except ImportError:  # a layer below the envs is used without gymnasium/mujoco
        return
    register_envs()


_register()
