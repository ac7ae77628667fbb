"""A checkpoint format that holds no pickle: loading it never runs code from it.

Beside every SB3 model zip ``<stem>.zip`` (kept for ``--resume``: it holds the optimizer state)
:func:`write_safe` writes

- ``<stem>.safetensors``: the policy's weights (``policy.*``) and the observation and return
  normalization statistics (``obs_rms.mean``, ``obs_rms.var``, ``ret_rms.mean``,
  ``ret_rms.var``, float64), in the safetensors format (a JSON header and raw tensors);
- ``<stem>.json``: the format version, the algorithm, the policy's constructor options
  (``net_arch``, the activation by name, ``log_std_init``, ...), the observation and action
  spaces (shape, bounds), the normalization settings (clip, epsilon, counts), the env steps
  trained and the SHA-256 of the tensor file, so a truncated or edited one is refused.

:func:`load_safe` rebuilds the SB3 policy (``ActorCriticPolicy`` for PPO, ``SACPolicy`` for SAC)
from them with plain JSON and safetensors reads: its actions are those of the SB3 model, bit
for bit, and :meth:`SafePolicy.normalize_obs` is VecNormalize's for evaluation.

Pickle-based files (an SB3 zip, a VecNormalize pickle, an rl-zoo3 run) are loaded only from a
run this machine wrote (:func:`sign_run`: its ``config.json`` carries an HMAC under a key that
never leaves this machine, :func:`written_here`) or when the user says so (``--trust-pickle``);
:func:`require_trusted` is the check, and ``python -m agents.tools.convert`` turns such a run
into this format.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from lipgym.errors import CheckpointError

__all__ = [
    "FORMAT",
    "SafePolicy",
    "has_safe",
    "load_safe",
    "require_trusted",
    "safe_paths",
    "sign_run",
    "write_safe",
    "written_here",
]

FORMAT = "lipgym-safe-1"
#: activations a safe checkpoint may name (``torch.nn.<name>``); anything else is refused
_ACTIVATIONS = ("ReLU", "ELU", "Tanh", "LeakyReLU", "SiLU", "GELU", "Sigmoid")
#: policy constructor options a safe checkpoint may set (JSON values only)
_POLICY_KWARGS = (
    "net_arch",
    "activation_fn",
    "log_std_init",
    "ortho_init",
    "squash_output",
    "use_sde",
    "full_std",
    "share_features_extractor",
    "n_critics",
)
_KEY_ENV = "LIPGYM_KEY_FILE"  # where this machine's signing key lives (default below)


def safe_paths(model_path: str | Path) -> tuple[Path, Path]:
    """``(<stem>.safetensors, <stem>.json)`` of a model path (``.zip`` or ``.safetensors``)."""
    stem = Path(model_path).with_suffix("")
    return stem.with_suffix(".safetensors"), stem.with_suffix(".json")


def has_safe(model_path: str | Path) -> bool:
    """Whether the safe files of a model path exist."""
    return all(p.exists() for p in safe_paths(model_path))


def _atomic_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _space(space: spaces.Box) -> dict[str, Any]:
    if not isinstance(space, spaces.Box):
        raise CheckpointError(f"the safe format holds Box spaces only, got {space}")
    return {
        "shape": list(space.shape),
        "low": space.low.tolist(),
        "high": space.high.tolist(),
        "dtype": str(space.dtype),
    }


def _box(d: dict[str, Any]) -> spaces.Box:
    if d.get("dtype") not in ("float32", "float64"):
        raise CheckpointError(f"unsupported space dtype {d.get('dtype')!r}")
    dtype = np.float32 if d["dtype"] == "float32" else np.float64
    low = np.asarray(d["low"], dtype=dtype).reshape(d["shape"])
    high = np.asarray(d["high"], dtype=dtype).reshape(d["shape"])
    return spaces.Box(low, high, dtype=dtype)


def _policy_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in kwargs.items():
        if k not in _POLICY_KWARGS:
            raise CheckpointError(f"policy option {k!r} cannot be stored in the safe format")
        if k == "activation_fn":
            v = v.__name__
        out[k] = v
    return json.loads(json.dumps(out))  # JSON values only (lists for tuples)


def write_safe(model: Any, path: str | Path) -> tuple[Path, Path]:
    """Write ``model``'s safe files for the model path ``path`` (see the module docstring),
    atomically; returns their paths."""
    tensors_path, meta_path = safe_paths(path)
    tensors = {
        f"policy.{k}": v.detach().cpu().contiguous() for k, v in model.policy.state_dict().items()
    }
    venv = model.get_vec_normalize_env()
    normalize = None
    if venv is not None:
        for name in ("obs_rms", "ret_rms"):
            rms = getattr(venv, name)
            tensors[f"{name}.mean"] = torch.as_tensor(np.asarray(rms.mean, dtype=np.float64))
            tensors[f"{name}.var"] = torch.as_tensor(np.asarray(rms.var, dtype=np.float64))
        normalize = {
            "norm_obs": bool(venv.norm_obs),
            "norm_reward": bool(venv.norm_reward),
            "clip_obs": float(venv.clip_obs),
            "clip_reward": float(venv.clip_reward),
            "epsilon": float(venv.epsilon),
            "gamma": float(venv.gamma),
            "obs_count": float(venv.obs_rms.count),
            "ret_count": float(venv.ret_rms.count),
        }
    from safetensors.torch import save as save_tensors

    data = save_tensors(tensors, metadata={"format": FORMAT})
    algo = type(model).__name__.lower()
    meta = {
        "format": FORMAT,
        "algo": algo,
        "policy_kwargs": _policy_kwargs(model.policy_kwargs),
        "observation_space": _space(model.observation_space),
        "action_space": _space(model.action_space),
        "normalize": normalize,
        "num_timesteps": int(model.num_timesteps),
        "sha256": hashlib.sha256(data).hexdigest(),
    }
    _atomic_bytes(tensors_path, data)
    _atomic_bytes(meta_path, json.dumps(meta, indent=1).encode())
    return tensors_path, meta_path


@dataclass
class RunningStats:
    """Mean, variance and count of a VecNormalize running statistic (what warm starts copy)."""

    mean: np.ndarray
    var: np.ndarray
    count: float


@dataclass
class SafePolicy:
    """A policy loaded from the safe format: SB3's ``predict`` and VecNormalize's frozen
    ``normalize_obs``, without the algorithm (no optimizer, no replay buffer).

    Attributes:
        policy: the SB3 policy module (``ActorCriticPolicy`` or ``SACPolicy``), eval mode.
        algo: ``"ppo"`` or ``"sac"``.
        observation_space, action_space: the spaces it was trained on.
        num_timesteps: env steps trained.
        normalize: the normalization settings (None: trained without VecNormalize).
        obs_rms, ret_rms: the normalization statistics (None without).
    """

    policy: Any
    algo: str
    observation_space: spaces.Box
    action_space: spaces.Box
    num_timesteps: int
    normalize: dict[str, Any] | None = None
    obs_rms: RunningStats | None = None
    ret_rms: RunningStats | None = None
    path: Path | None = field(default=None, repr=False)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict``: ``(action, state)``."""
        return self.policy.predict(observation, state, episode_start, deterministic)

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """VecNormalize's ``normalize_obs`` with the stored statistics (frozen)."""
        if self.normalize is None or not self.normalize["norm_obs"]:
            return obs
        eps, clip = self.normalize["epsilon"], self.normalize["clip_obs"]
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + eps)
        return np.clip(z, -clip, clip).astype(np.float32)  # as VecNormalize returns it


def _build_policy(meta: dict[str, Any]):
    kwargs = dict(meta.get("policy_kwargs") or {})
    unknown = set(kwargs) - set(_POLICY_KWARGS)
    if unknown:
        raise CheckpointError(f"unknown policy options {sorted(unknown)}")
    if "activation_fn" in kwargs:
        name = kwargs["activation_fn"]
        if name not in _ACTIVATIONS:
            raise CheckpointError(f"activation {name!r} is not one of {_ACTIVATIONS}")
        kwargs["activation_fn"] = getattr(torch.nn, name)
    obs_space, act_space = _box(meta["observation_space"]), _box(meta["action_space"])
    if meta["algo"] == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy as cls
    elif meta["algo"] == "sac":
        from stable_baselines3.sac.policies import SACPolicy as cls
    else:
        raise CheckpointError(f"unknown algo {meta['algo']!r} (known: ppo, sac)")
    return cls(obs_space, act_space, lambda _: 0.0, **kwargs), obs_space, act_space


def load_safe(path: str | Path) -> SafePolicy:
    """Load the safe files of the model path ``path``; :class:`CheckpointError` naming the file
    if one is missing, unreadable, of another format, edited or truncated."""
    tensors_path, meta_path = safe_paths(path)
    for p in (tensors_path, meta_path):
        if not p.exists():
            raise CheckpointError(f"safe checkpoint file {p} does not exist")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"cannot read {meta_path}: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CheckpointError(f"{meta_path} is not a {FORMAT} checkpoint description")
    data = tensors_path.read_bytes()
    if hashlib.sha256(data).hexdigest() != meta.get("sha256"):
        raise CheckpointError(
            f"{tensors_path} does not match the SHA-256 in {meta_path.name}: the weights file "
            "was truncated or edited"
        )
    from safetensors.torch import load as load_tensors

    try:
        tensors = load_tensors(data)
    except Exception as exc:  # safetensors raises its own error types on a bad header
        raise CheckpointError(f"cannot read the weights {tensors_path}: {exc}") from exc
    policy, obs_space, act_space = _build_policy(meta)
    state = {k.removeprefix("policy."): v for k, v in tensors.items() if k.startswith("policy.")}
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{tensors_path} does not fit its policy description: {exc}") from exc
    policy.set_training_mode(False)
    stats = {}
    normalize = meta.get("normalize")
    if normalize is not None:
        for name in ("obs_rms", "ret_rms"):
            stats[name] = RunningStats(
                tensors[f"{name}.mean"].numpy(),
                tensors[f"{name}.var"].numpy(),
                float(normalize[f"{name.split('_')[0]}_count"]),
            )
    return SafePolicy(
        policy=policy,
        algo=meta["algo"],
        observation_space=obs_space,
        action_space=act_space,
        num_timesteps=int(meta["num_timesteps"]),
        normalize=normalize,
        obs_rms=stats.get("obs_rms"),
        ret_rms=stats.get("ret_rms"),
        path=tensors_path,
    )


# ---------------------------------------------------------------------- runs this machine wrote
def _key() -> bytes:
    """This machine's signing key (created on first use, readable by its owner only)."""
    path = Path(os.environ.get(_KEY_ENV, Path.home() / ".config" / "lipgym" / "signing.key"))
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(secrets.token_hex(32))
    return path.read_text().strip().encode()


def _signed_fields(config: dict[str, Any]) -> bytes:
    fields = {k: config.get(k) for k in ("env", "algo", "seed", "started", "git_commit")}
    return json.dumps(fields, sort_keys=True, default=str).encode()


def sign_run(config: dict[str, Any]) -> None:
    """Mark ``config`` (a run's config.json) as written on this machine: an HMAC of its
    identity under this machine's key (``config["written_here"]``)."""
    config["written_here"] = hmac.new(_key(), _signed_fields(config), "sha256").hexdigest()


def written_here(config: dict[str, Any]) -> bool:
    """Whether ``config`` carries this machine's signature (:func:`sign_run`)."""
    sig = config.get("written_here")
    if not isinstance(sig, str):
        return False
    want = hmac.new(_key(), _signed_fields(config), "sha256").hexdigest()
    return hmac.compare_digest(sig, want)


def require_trusted(path: Path, config: dict[str, Any] | None, trust_pickle: bool) -> None:
    """Raise :class:`CheckpointError` unless the pickle-based ``path`` may be loaded: the run
    was written on this machine (``config``), or ``trust_pickle``."""
    if trust_pickle or (config is not None and written_here(config)):
        return
    raise CheckpointError(
        f"{path} is a pickle-based checkpoint (an SB3 zip / VecNormalize pickle) that this "
        "machine did not write; loading it could run code from it. If you trust its source, "
        "convert it once to the safe format (python -m agents.tools.convert RUN_DIR "
        "--trust-pickle) or pass --trust-pickle"
    )
