"""lipgym: humanoid walking on a stable-inversion LIP gait, with residual RL on top.

``import lipgym`` registers the Gymnasium ids ``lipgym/G1Walk-v0`` and ``lipgym/G1WalkPush-v0``;
``gym.make("lipgym:lipgym/G1Walk-v0")`` works in a fresh interpreter (Gymnasium imports the module
named before the colon).
"""

__version__ = "0.1.0"


#: the packages the envs need beyond the math layer's numpy/scipy: without them ``import lipgym``
#: still gives ``lipgym.lip`` and ``lipgym.gait``, and registers no env
_ENV_DEPENDENCIES = ("gymnasium", "mujoco")


def _register() -> None:
    try:
        from lipgym.envs import register_envs
    except ModuleNotFoundError as exc:  # only a missing env dependency; a real bug raises
        if exc.name not in _ENV_DEPENDENCIES:
            raise
        return
    register_envs()


_register()
