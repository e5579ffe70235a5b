"""Live training curves: per-chunk scalars to TensorBoard or Weights & Biases (off by default).

    python -m airhockey_jax.sweep +experiment=smoke logger=tensorboard   # RUN_DIR/tensorboard/
    tensorboard --logdir outputs/smoke/tensorboard

`LOGGERS` maps the `logger` config value to an implementation of one interface
(`scalars(step, values)`, `text(tag, value)`, `close()`), chosen once per run. The scalars of a
chunk (`chunk_scalars`), keyed `<condition>/<statistic>`: success, return and episode length
over the chunk's episodes (mean and inter-quartile range over seeds), the learning rule's mean
update norm ||W_after - W_before||_F per update and mean P(forward) over the chunk's control
steps, and throughput (episodes and control steps per second). The step is episodes done.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from airhockey_jax.config import ConfigError


class NullLogger:
    """`logger=none`: writes nothing (and `active` False spares the run computing the scalars)."""

    active = False

    def __init__(self, run, out_dir: str):
        del run, out_dir

    def scalars(self, step: int, values: dict) -> None:
        pass

    def text(self, tag: str, value: str) -> None:
        pass

    def close(self) -> None:
        pass


class TensorBoardLogger(NullLogger):
    """`logger=tensorboard`: event files under RUN_DIR/tensorboard (tensorboardX)."""

    active = True

    def __init__(self, run, out_dir: str):
        try:
            from tensorboardX import SummaryWriter
        except ImportError:
            raise ConfigError("logger=tensorboard needs tensorboardX: pip install -e '.[tensorboard]'") from None
        self.writer = SummaryWriter(os.path.join(out_dir, "tensorboard"))

    def scalars(self, step: int, values: dict) -> None:
        for tag, v in values.items():
            self.writer.add_scalar(tag, v, step)
        self.writer.flush()

    def text(self, tag: str, value: str) -> None:
        self.writer.add_text(tag, value)

    def close(self) -> None:
        self.writer.close()


class WandbLogger(NullLogger):
    """`logger=wandb`: a Weights & Biases run named after the run (its mode and project from
    the WANDB_* environment variables; WANDB_MODE=offline writes under RUN_DIR/wandb)."""

    active = True

    def __init__(self, run, out_dir: str):
        try:
            import wandb
        except ImportError:
            raise ConfigError("logger=wandb needs wandb: pip install -e '.[wandb]'") from None
        self.run = wandb.init(project=os.environ.get("WANDB_PROJECT", "airhockey_jax"), name=run.name,
                              dir=out_dir, config=dataclasses.asdict(run))

    def scalars(self, step: int, values: dict) -> None:
        self.run.log(values, step=step)

    def text(self, tag: str, value: str) -> None:
        self.run.summary[tag] = value

    def close(self) -> None:
        self.run.finish()


LOGGERS = {"none": NullLogger, "tensorboard": TensorBoardLogger, "wandb": WandbLogger}


def make_logger(run, out_dir: str):
    return LOGGERS[run.logger](run, out_dir)


def _mean_iqr(prefix: str, per_seed: np.ndarray) -> dict:
    q25, q75 = np.percentile(per_seed, [25, 75])
    return {f"{prefix}_mean": float(per_seed.mean()), f"{prefix}_q25": float(q25), f"{prefix}_q75": float(q75)}


def chunk_scalars(names, m: dict, weights_before: np.ndarray, weights_after: np.ndarray, updates: int,
                  seconds: float) -> dict:
    """The scalars of one chunk. m: the chunk's metrics, (C, S, episodes) per field (success,
    ret, length, p_forward_sum); weights: (C, S, N, 2) before and after the chunk."""
    out = {}
    norm = np.sqrt(((np.asarray(weights_after, np.float64) - weights_before) ** 2).sum((-2, -1))) / updates  # (C, S)
    for c, name in enumerate(names):
        out.update(_mean_iqr(f"{name}/success", m["success"][c].mean(-1)))
        out.update(_mean_iqr(f"{name}/return", m["ret"][c].mean(-1)))
        out.update(_mean_iqr(f"{name}/episode_length", m["length"][c].mean(-1)))
        out[f"{name}/update_norm"] = float(norm[c].mean())
        out[f"{name}/p_forward"] = float(m["p_forward_sum"][c].sum() / max(m["length"][c].sum(), 1))
    out["throughput/episodes_per_s"] = float(m["success"].size / seconds)
    out["throughput/control_steps_per_s"] = float(m["length"].sum() / seconds)
    return out
