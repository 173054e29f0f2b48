"""Checkpoints of a training run: periodic saves, a clean stop on SIGINT/SIGTERM, and resuming.

A run folder's ``checkpoints/`` holds the latest checkpoint only (a long run would otherwise fill the disk)::

    checkpoints/model.zip          the SB3 model (policy, optimiser state, num_timesteps)
    checkpoints/vecnormalize.pkl   the VecNormalize statistics, when the run normalises
    checkpoints/replay_buffer.pkl  the replay buffer of an off-policy model, when asked (it can be large)
    checkpoints/checkpoint.json    num_timesteps, wall time, which files belong to it, and why it was written

Every file is written to a temporary name first and renamed, and ``checkpoint.json`` last, so a run killed while
saving leaves the previous complete checkpoint (``checkpoint.json`` names the step its files belong to).

:func:`checkpoint_callback` returns the SB3 callback that saves every ``every`` steps and, after
:class:`StopOnSignal` caught SIGINT or SIGTERM, ends ``learn`` at the next step (SB3 stops when a callback's
``_on_step`` returns False); the trainer then writes a final checkpoint (:func:`save_checkpoint`) and exits
normally. :func:`load_checkpoint` rebuilds the model on a fresh VecEnv of the same configuration, with the
normalisation statistics (and the replay buffer) restored; the trainer continues with
``learn(total - model.num_timesteps, reset_num_timesteps=False)``, so the resumed run ends at the same total step
count. SB3 and torch are imported only when a callback or a model is built.
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import time
from types import FrameType
from typing import Any

#: Sub-folder of the run folder that holds the latest checkpoint.
CHECKPOINT_DIR = "checkpoints"
#: The checkpoint's index file (written last).
INDEX = "checkpoint.json"


class StopOnSignal:
    """Context manager: SIGINT/SIGTERM set :attr:`requested` instead of killing the process.

    A second signal of the same kind while a stop is pending raises KeyboardInterrupt (the user insists), so a
    stuck save can still be interrupted. The previous handlers are restored on exit. Outside the main thread
    (where Python cannot install handlers) it does nothing.
    """

    def __init__(self, signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self.signals = signals
        self.requested: str | None = None
        self._old: dict[int, Any] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested is not None:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name

    def __enter__(self) -> StopOnSignal:
        try:
            for s in self.signals:
                self._old[s] = signal.signal(s, self._handle)
        except ValueError:  # not the main thread: leave the default behaviour
            self._old.clear()
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()


def checkpoint_dir(run_dir: str | pathlib.Path) -> pathlib.Path:
    """``<run_dir>/checkpoints``."""
    return pathlib.Path(run_dir) / CHECKPOINT_DIR


def save_checkpoint(model: Any, run_dir: str | pathlib.Path, replay_buffer: bool = False,
                    reason: str = "periodic") -> pathlib.Path:
    """Write the model (and VecNormalize statistics, and optionally the replay buffer) to ``run_dir/checkpoints``.

    Args:
        model: The SB3 model; its env (``model.get_env()``) is searched for a VecNormalize wrapper.
        run_dir: The run folder.
        replay_buffer: Also save an off-policy model's replay buffer.
        reason: Why (``"periodic"``, ``"signal SIGINT"``, ``"final"``), recorded in ``checkpoint.json``.

    Returns:
        The checkpoint folder.
    """
    folder = checkpoint_dir(run_dir)
    folder.mkdir(parents=True, exist_ok=True)
    files = ["model.zip"]
    atomic_write(folder / "model.zip", lambda p: model.save(p))
    vn = find_vecnormalize(model.get_env())
    if vn is not None:
        atomic_write(folder / "vecnormalize.pkl", lambda p: vn.save(str(p)))
        files.append("vecnormalize.pkl")
    if replay_buffer and getattr(model, "replay_buffer", None) is not None:
        atomic_write(folder / "replay_buffer.pkl", lambda p: model.save_replay_buffer(p))
        files.append("replay_buffer.pkl")
    index = {"num_timesteps": int(model.num_timesteps), "files": files, "reason": reason, "time": time.time()}
    atomic_write(folder / INDEX, lambda p: pathlib.Path(p).write_text(json.dumps(index, indent=2)))
    return folder


def read_checkpoint(run_dir: str | pathlib.Path) -> dict[str, Any]:
    """The index of the run's checkpoint.

    Raises:
        FileNotFoundError: The run folder has no complete checkpoint (naming what is missing).
    """
    folder = checkpoint_dir(run_dir)
    index_path = folder / INDEX
    if not index_path.is_file():
        raise FileNotFoundError(f"resume: {pathlib.Path(run_dir)} has no checkpoint ({index_path} is missing); "
                                "train with --checkpoint-every N to write one")
    index: dict[str, Any] = json.loads(index_path.read_text())
    missing = [f for f in index.get("files", []) if not (folder / f).is_file()]
    if missing:
        raise FileNotFoundError(f"resume: the checkpoint in {folder} is incomplete: missing {missing}")
    return index


def load_checkpoint(run_dir: str | pathlib.Path, algo_cls: Any, venv: Any) -> Any:
    """The checkpointed model on ``venv`` (a freshly built VecEnv of the run's configuration).

    VecNormalize statistics are copied into the VecNormalize wrapper of ``venv`` (which must exist exactly when
    the checkpoint has them), and the replay buffer is loaded when the checkpoint has one.

    Args:
        run_dir: The run folder.
        algo_cls: The SB3 class (e.g. ``stable_baselines3.SAC``).
        venv: The training VecEnv.

    Raises:
        FileNotFoundError: No complete checkpoint.
        ValueError: The checkpoint and ``venv`` disagree about normalisation.
    """
    index = read_checkpoint(run_dir)
    folder = checkpoint_dir(run_dir)
    vn = find_vecnormalize(venv)
    has_vn = "vecnormalize.pkl" in index["files"]
    if has_vn != (vn is not None):
        raise ValueError(f"resume: the checkpoint {'has' if has_vn else 'has no'} VecNormalize statistics but the "
                         f"rebuilt env {'has none' if vn is None else 'normalises'}; the run's config changed?")
    if vn is not None:
        from stable_baselines3.common.vec_env import VecNormalize

        saved = VecNormalize.load(str(folder / "vecnormalize.pkl"), vn.venv)
        vn.obs_rms, vn.ret_rms, vn.clip_obs, vn.clip_reward = saved.obs_rms, saved.ret_rms, saved.clip_obs, \
            saved.clip_reward
    model = algo_cls.load(folder / "model.zip", env=venv, device="cpu")
    if "replay_buffer.pkl" in index["files"]:
        model.load_replay_buffer(folder / "replay_buffer.pkl")
    return model


def find_vecnormalize(venv: Any) -> Any:
    """The VecNormalize wrapper in a chain of VecEnv wrappers, or None."""
    while venv is not None:
        if hasattr(venv, "obs_rms") and hasattr(venv, "ret_rms"):
            return venv
        venv = getattr(venv, "venv", None)
    return None


def checkpoint_callback(run_dir: str | pathlib.Path, every: int | None, stop: StopOnSignal | None = None,
                        replay_buffer: bool = False) -> Any:
    """The SB3 callback that checkpoints every ``every`` steps and ends ``learn`` after a caught signal.

    Args:
        run_dir: The run folder.
        every: Steps between checkpoints (counted in env steps of all sub-envs); None or 0: only on a signal.
        stop: The active :class:`StopOnSignal`; None: signals are not watched.
        replay_buffer: Also save the replay buffer (off-policy algorithms).
    """
    from stable_baselines3.common.callbacks import BaseCallback

    if every is not None and not (isinstance(every, int) and every >= 0):
        raise ValueError(f"checkpoint_every must be an integer >= 0 (0: off), got {every!r}")

    class Checkpoint(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next: int | None = None

        def _on_training_start(self) -> None:
            # Resumed runs start at their checkpoint's count: the next save is one period later.
            self.next = self.num_timesteps + every if every else None

        def _on_step(self) -> bool:
            if stop is not None and stop.requested:
                return False  # the trainer writes the final checkpoint after learn() returns
            if self.next is not None and self.num_timesteps >= self.next:
                save_checkpoint(self.model, run_dir, replay_buffer)
                assert every
                self.next += every
            return True

    return Checkpoint()


def snapshot_callback(run_dir: str | pathlib.Path, every: int) -> Any:
    """The SB3 callback that keeps a copy of the model every ``every`` steps, for learning curves.

    Snapshots go to ``<run_dir>/snapshots/<num_timesteps>/`` (model.zip, and vecnormalize.pkl when the run
    normalises) and are evaluated after training (the learning curve of ``results/agents.md``), so training never
    waits for an evaluation and the curve's seeds never influence the run.

    Args:
        run_dir: The run folder.
        every: Steps between snapshots (>= 1).
    """
    from stable_baselines3.common.callbacks import BaseCallback

    if not (isinstance(every, int) and not isinstance(every, bool) and every >= 1):
        raise ValueError(f"snapshot_every must be an integer >= 1, got {every!r}")

    class Snapshot(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next = every

        def _on_training_start(self) -> None:
            self.next = (self.num_timesteps // every + 1) * every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                folder = pathlib.Path(run_dir) / "snapshots" / str(int(self.num_timesteps))
                folder.mkdir(parents=True, exist_ok=True)
                self.model.save(folder / "model.zip")
                vn = find_vecnormalize(self.model.get_env())
                if vn is not None:
                    vn.save(str(folder / "vecnormalize.pkl"))
                self.next += every
            return True

    return Snapshot()


def snapshots(run_dir: str | pathlib.Path) -> list[tuple[int, pathlib.Path]]:
    """The run's snapshots as (num_timesteps, folder), in step order."""
    root = pathlib.Path(run_dir) / "snapshots"
    found = [(int(p.name), p) for p in root.iterdir() if p.is_dir() and p.name.isdigit()] if root.is_dir() else []
    return sorted(found)


def atomic_write(path: pathlib.Path, write: Any) -> None:
    """``write(tmp)`` then rename onto ``path`` (SB3 appends .zip to a name without it, so keep the suffix)."""
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    write(tmp)
    os.replace(tmp, path)
