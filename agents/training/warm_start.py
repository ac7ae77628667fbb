"""Warm start: a new PPO policy initialised from a trained one, across action spaces.

A joint residual already walks; a hybrid policy (``action="hybrid"``: the 12 joint offsets, then
the 4 plan-space offsets) trained from scratch has to learn that walk again together with
stepping, and the one trained here did so at the cost of the walking itself.
:func:`warm_start` copies a trained policy into the new one so that, at step 0, the new policy
acts as the old one on the old action entries and outputs exactly 0 (the plan-only behaviour)
on the new ones:

- the observation blocks are the same except ``last_action`` (its size is the action size): the
  first layer's columns of every shared entry are copied, those of new ``last_action`` entries are
  zero (they cannot change the output);
- the action head's rows of the shared action entries are copied, the new rows and their biases
  are zero; ``log_std`` of the new entries keeps the new model's initial value;
- the value network is copied the same way (its first layer is remapped like the policy's);
- the VecNormalize statistics are copied entry by entry (new ``last_action`` entries: mean 0,
  variance 1), and the return statistics as they are.

Action spaces map as ``joint → hybrid[:12]``, ``plan → hybrid[12:]``, and any space to itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from lipgym.envs.config import ACTION_SIZES
from lipgym.envs.observation import ObservationLayout

__all__ = ["action_index_map", "observation_index_map", "warm_start"]

_SIZE_TO_ACTION = {n: name for name, n in ACTION_SIZES.items()}


def action_index_map(src_action: str, dst_action: str) -> np.ndarray:
    """Indices into the ``dst_action`` vector of the ``src_action`` entries, in order."""
    for name, value in (("src_action", src_action), ("dst_action", dst_action)):
        if value not in ACTION_SIZES:
            raise ValueError(f"{name} must be one of {tuple(ACTION_SIZES)}, got {value!r}")
    if src_action == dst_action:
        return np.arange(ACTION_SIZES[src_action])
    if dst_action == "hybrid" and src_action == "joint":
        return np.arange(ACTION_SIZES["joint"])
    if dst_action == "hybrid" and src_action == "plan":
        return ACTION_SIZES["joint"] + np.arange(ACTION_SIZES["plan"])
    raise ValueError(
        f"cannot warm-start action={dst_action!r} from action={src_action!r}: allowed are "
        "the same action, joint -> hybrid and plan -> hybrid"
    )


def observation_index_map(src_action: str, dst_action: str) -> np.ndarray:
    """Indices into the ``dst_action`` observation of each ``src_action`` observation entry."""
    amap = action_index_map(src_action, dst_action)
    src = ObservationLayout.for_action(ACTION_SIZES[src_action]).slices
    dst = ObservationLayout.for_action(ACTION_SIZES[dst_action]).slices
    out = []
    for name, s in src.items():
        d = dst[name]
        if name == "last_action":
            out.append(d.start + amap)
        else:
            out.append(np.arange(d.start, d.stop))
        assert len(out[-1]) == s.stop - s.start
    return np.concatenate(out)


def _action_of(size: int, what: str) -> str:
    if size not in _SIZE_TO_ACTION:
        raise ValueError(f"{what} has {size} actions; known sizes are {_SIZE_TO_ACTION}")
    return _SIZE_TO_ACTION[size]


@torch.no_grad()
def warm_start(dst_model: Any, src_model: Any, dst_norm: Any = None, src_norm: Any = None) -> dict:
    """Copy ``src_model``'s policy (SB3 PPO, MLP) into ``dst_model`` as described above.

    ``dst_norm``/``src_norm``: the two VecNormalize wrappers (both or neither). Returns a summary
    (``src_action``, ``dst_action``, the copied observation and action entries).
    """
    if (dst_norm is None) != (src_norm is None):  # before anything is changed
        raise ValueError("give both VecNormalize wrappers or neither")
    src_action = _action_of(src_model.action_space.shape[0], "the source policy")
    dst_action = _action_of(dst_model.action_space.shape[0], "the new policy")
    amap = torch.as_tensor(action_index_map(src_action, dst_action))
    omap = torch.as_tensor(observation_index_map(src_action, dst_action))
    n_obs_dst = dst_model.observation_space.shape[0]
    dst_layout = ObservationLayout.for_action(ACTION_SIZES[dst_action])
    if src_model.observation_space.shape[0] != len(omap) or n_obs_dst != dst_layout.size:
        raise ValueError("observation sizes do not match the observation layout of their actions")
    sp, dp = src_model.policy, dst_model.policy
    src_sd, dst_sd = sp.state_dict(), dp.state_dict()
    if set(src_sd) != set(dst_sd):
        raise ValueError("the two policies have different architectures (net_arch must match)")
    first = {
        k
        for k in dst_sd
        if k.endswith(".0.weight") and ("policy_net" in k or "value_net" in k) and "mlp" in k
    }
    new_sd = {}
    for k, dst in dst_sd.items():
        src = src_sd[k]
        if k in first:  # first layer: remap the observation columns
            w = torch.zeros_like(dst)
            w[:, omap] = src
            new_sd[k] = w
        elif k.startswith("action_net."):
            out = torch.zeros_like(dst)
            out[amap] = src
            new_sd[k] = out
        elif k == "log_std":
            out = dst.clone()
            out[amap] = src
            new_sd[k] = out
        else:
            if src.shape != dst.shape:
                raise ValueError(f"parameter {k}: shape {tuple(src.shape)} vs {tuple(dst.shape)}")
            new_sd[k] = src.clone()
    dp.load_state_dict(new_sd)
    if dst_norm is not None:
        om = omap.numpy()
        mean = np.zeros(n_obs_dst)
        var = np.ones(n_obs_dst)
        mean[om] = src_norm.obs_rms.mean
        var[om] = src_norm.obs_rms.var
        dst_norm.obs_rms.mean = mean
        dst_norm.obs_rms.var = var
        dst_norm.obs_rms.count = float(src_norm.obs_rms.count)
        dst_norm.ret_rms.mean = np.copy(src_norm.ret_rms.mean)
        dst_norm.ret_rms.var = np.copy(src_norm.ret_rms.var)
        dst_norm.ret_rms.count = float(src_norm.ret_rms.count)
    return {
        "src_action": src_action,
        "dst_action": dst_action,
        "observation_entries": len(omap),
        "action_entries": len(amap),
    }
