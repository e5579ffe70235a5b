"""A run's output directory: its lock, its fingerprint, its completeness marker.

Everything here runs before anything is compiled, so a rerun that cannot go on is refused in
one line and leaves the directory as it was:

* `.lock` is held (an `flock`, released by the kernel when the process ends, also on kill -9)
  by the one process that writes into the directory; it names that process once it writes.
* `fingerprint.json` is the configuration that determines the results (`result_config`); a
  rerun with another one is refused, naming the keys that differ. Only `n_episodes` may grow:
  the run is then extended from its last checkpoint (the training loop does not depend on it).
* `COMPLETE` is written last, after every result file; a rerun of a complete run with the same
  configuration reports it and exits without compiling. A run is complete only while its
  results (`COMPLETE_FILES`) are all there and match it (`damaged_results`: a truncated table, a
  damaged summary): with one missing or damaged, a rerun rebuilds them from the last checkpoint.
* A directory whose run never finished anything (a fingerprint, no checkpoint, no result: a
  failure while starting or compiling) holds nothing to lose: any configuration may start there.

Analysis commands read a run's configuration through `run_config`: the fingerprint's, never the
editable `config.yaml`'s, for every key that determines results.
"""

from __future__ import annotations

import dataclasses
import fcntl
import gzip
import json
import math
import os
import socket
import sys
import time
import typing
from typing import Any, Optional

from airhockey_jax.config import ConfigError, RunConfig

LOCK, FINGERPRINT, COMPLETE, CHECKPOINTS = ".lock", "fingerprint.json", "COMPLETE", "checkpoints"
# files a run writes: a directory holding any of them without a fingerprint is another run's
RESULT_FILES = ("episodes.csv", "summary.json", "config.yaml", "paper_comparison.md", CHECKPOINTS)
# the results every complete run holds (COMPLETE is written after them)
COMPLETE_FILES = ("episodes.csv", "summary.json", "config.yaml")
# keys of the run config that do not change results (chunking, evaluation count, devices, cache)
NOT_RESULTS = ("chunk_episodes", "eval_episodes", "name", "n_devices", "distributed", "compilation_cache_dir", "cpu_partitioner", "logger",
               "mlp", "ppo")
# result options whose default is not the behaviour of the runs written before the option
# existed: a fingerprint without the key means this value
VALUE_BEFORE_OPTION = {"agent.reservoir.input_product": "weights"}


def result_config(run_dict: dict) -> dict:
    """The parts of a run's config (as `experiment.to_dict` gives it) that determine results."""
    return {k: v for k, v in run_dict.items() if k not in NOT_RESULTS}


def flatten(d, prefix=""):
    """{'a.b': leaf, 'c[0].d': leaf, 'c.len': n} of a nested config dict."""
    if isinstance(d, dict):
        out = {}
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else k))
        return out
    if isinstance(d, list) and d and all(isinstance(v, dict) for v in d):
        out = {f"{prefix}.len": len(d)}
        for i, v in enumerate(d):
            out.update(flatten(v, f"{prefix}[{i}]"))
        return out
    return {prefix: d}


def differing_keys(old: dict, new: dict) -> list:
    """['key (old -> new)', ...] for every leaf that differs between two config dicts. A leaf
    that `old` lacks and `new` holds at the behaviour that wrote `old` is the same: the code's
    default (`field_default`) for an option added later, or its `VALUE_BEFORE_OPTION`."""
    a, b = flatten(old), flatten(new)
    before = lambda k: VALUE_BEFORE_OPTION[k] if k in VALUE_BEFORE_OPTION else field_default(k)
    same = lambda k: a.get(k, "<absent>") == b.get(k, "<absent>") or (k not in a and b[k] == before(k))
    shown = lambda k: repr(a[k]) if k in a else f"'<absent: {VALUE_BEFORE_OPTION[k]}>'" if k in VALUE_BEFORE_OPTION else "'<absent>'"
    return [f"{k} ({shown(k)} -> {b.get(k, '<absent>')!r})" for k in sorted(set(a) | set(b)) if not same(k)]


class Lock:
    """Exclusive hold of a run directory; `holder` is written into the lock file."""

    def __init__(self, out_dir: str):
        self.path = os.path.join(out_dir, LOCK)
        self.fd: Optional[int] = None

    def acquire(self) -> "Lock":
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 4096).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise ConfigError(f"{os.path.dirname(self.path)} is in use by {holder}; wait for that run to end "
                              "or choose another output directory (hydra.run.dir=...)") from None
        self.fd = fd
        return self

    def claim(self) -> None:
        """Name this process as the holder in the lock file (once it is going to write)."""
        os.ftruncate(self.fd, 0)
        holder = f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}"
        os.pwrite(self.fd, f"{holder} ({' '.join(sys.argv)})\n".encode(), 0)

    def release(self) -> None:
        if self.fd is not None:
            os.ftruncate(self.fd, 0)  # the holder's name goes with its hold
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


@dataclasses.dataclass(frozen=True)
class Prior:
    """What a run directory already holds for this configuration."""

    episodes_done: int = 0  # episodes of the newest checkpoint (0: none)
    run_episodes: int = 0  # n_episodes of the run the directory holds (0: none)
    complete: bool = False  # COMPLETE is there and the fingerprints are equal
    damaged: tuple = ()  # result files of a complete run that do not match it (`damaged_results`): rebuilt


def damaged_results(out_dir: str, n_rows: int) -> list:
    """The complete run's result files that are not what the run wrote: an `episodes.csv` that is
    not its header and n_rows rows of 6 fields (truncated, cut mid-row), a `summary.json` that is
    not a JSON object, an empty `config.yaml`. Results are verified, not trusted by presence."""
    bad = []
    try:
        with open(os.path.join(out_dir, "episodes.csv")) as f:
            header = f.readline().strip().split(",")
            rows = 0
            for line in f:
                if line.count(",") != 5 or not line.endswith("\n"):
                    rows = -1
                    break
                rows += 1
        if len(header) != 6 or rows != n_rows:
            bad.append("episodes.csv")
    except (OSError, UnicodeDecodeError):
        bad.append("episodes.csv")
    try:
        with open(os.path.join(out_dir, "summary.json")) as f:
            if not isinstance(json.load(f), dict):
                bad.append("summary.json")
    except (OSError, ValueError):
        bad.append("summary.json")
    try:
        if os.path.getsize(os.path.join(out_dir, "config.yaml")) == 0:
            bad.append("config.yaml")
    except OSError:
        bad.append("config.yaml")
    return bad


def checkpoint_steps(out_dir: str) -> list:
    """Episodes done of each checkpoint in the directory, newest first (orbax's step folders)."""
    d = os.path.join(out_dir, CHECKPOINTS)
    if not os.path.isdir(d):
        return []
    return sorted((int(f) for f in os.listdir(d) if f.isdigit() and os.path.isdir(os.path.join(d, f))), reverse=True)


def resume_advice(n_episodes: int, done: int, trials_per_update: int) -> str:
    """The chunk sizes a run of n_episodes may resume with after `done`: they must divide both
    n_episodes (`RunConfig.validate`) and the remaining episodes, and hold whole updates."""
    g = math.gcd(n_episodes, n_episodes - done)
    fits = [c for c in range(g, 0, -1) if g % c == 0 and c % trials_per_update == 0]
    if not fits:
        return (f"no chunk_episodes divides both n_episodes={n_episodes} and the remaining {n_episodes - done} in "
                f"whole updates of {trials_per_update} trials; extend the run (a larger n_episodes) instead")
    return (f"resume with a chunk_episodes that divides both n_episodes={n_episodes} and the remaining "
            f"{n_episodes - done}: chunk_episodes={fits[0]}" + (f" (or {', '.join(map(str, fits[1:]))})" if fits[1:] else ""))


def read_fingerprint(out_dir: str) -> dict:
    """The run's fingerprint (`result_config` of its configuration); ConfigError if it is damaged."""
    fp_path = os.path.join(out_dir, FINGERPRINT)
    try:
        old = json.loads(open(fp_path).read())
    except (OSError, ValueError) as e:
        raise ConfigError(f"{fp_path} is unreadable ({e}); choose another output directory") from None
    if not isinstance(old, dict) or not isinstance(old.get("n_episodes"), int) or isinstance(old["n_episodes"], bool):
        raise ConfigError(f"{fp_path} is damaged (not a run's configuration with an integer n_episodes); "
                          "choose another output directory")
    return old


def check_output(path: str, directory: bool) -> None:
    """ConfigError now, before any work, where `path` cannot be written: a directory wanted where a
    file is (or a file where a directory is), or a file on the way to it."""
    p = os.path.abspath(path)
    if os.path.exists(p) and os.path.isdir(p) != directory:
        want = "a directory" if directory else "a file"
        raise ConfigError(f"{path} must be {want}, but it exists and is not one")
    parent = p if directory else os.path.dirname(p)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ConfigError(f"{path} cannot be written: {parent} is a file, not a directory")


def run_config(out_dir: str, warn=None) -> dict:
    """The configuration of the run in out_dir, as `experiment.to_dict` writes it: the
    fingerprint's keys (those that determine results), the other keys (name, chunking,
    evaluation count, devices, cache, logger) from `config.yaml`. A result key edited in
    `config.yaml` is ignored, and `warn` (if given) is told which."""
    config = os.path.join(out_dir, "config.yaml")
    if not os.path.isdir(out_dir):
        raise ConfigError(f"{out_dir}: no such run directory")
    if not os.path.exists(config):
        raise ConfigError(f"{out_dir} has no config.yaml: not a sweep output directory")
    import yaml

    try:
        written = yaml.safe_load(open(config))
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f"{config} is unreadable ({e})") from None
    if not isinstance(written, dict):
        raise ConfigError(f"{config} is not a run's configuration")
    if not os.path.exists(os.path.join(out_dir, FINGERPRINT)):
        raise ConfigError(f"{out_dir} has no {FINGERPRINT}: the configuration that made its results is unknown")
    fingerprint = read_fingerprint(out_dir)
    edited = differing_keys(fingerprint, result_config(written))
    if edited and warn is not None:
        warn(f"warning: {config} differs from {FINGERPRINT} in {'; '.join(edited)}; using the run's own "
             f"configuration ({FINGERPRINT})")
    return {**{k: v for k, v in written.items() if k in NOT_RESULTS}, **fingerprint}


def inspect(out_dir: str, fingerprint: dict, n_episodes: int, chunk_episodes: int, trials_per_update: int) -> Prior:
    """Check that a run of `fingerprint` may write into out_dir; raises ConfigError otherwise."""
    fp_path = os.path.join(out_dir, FINGERPRINT)
    present = [f for f in RESULT_FILES if os.path.exists(os.path.join(out_dir, f))]
    if not os.path.exists(fp_path):
        if present:
            raise ConfigError(f"{out_dir} holds {', '.join(present)} but no {FINGERPRINT}, so the configuration "
                              "that made them is unknown; choose another output directory or delete them")
        return Prior()
    old = read_fingerprint(out_dir)
    old_episodes, new_episodes = old["n_episodes"], fingerprint.get("n_episodes")
    diff = differing_keys({**old, "n_episodes": 0}, {**fingerprint, "n_episodes": 0})
    steps = checkpoint_steps(out_dir)
    if diff and not steps and not present:  # a start that failed before any result: nothing to keep
        return Prior()
    old_names = [c.get("name") for c in old.get("conditions", ())]
    new_names = [c.get("name") for c in fingerprint.get("conditions", ())]
    if diff and old_names != new_names:  # one line, not every field of every condition that moved
        raise ConfigError(f"{out_dir} holds a run of another condition list: {old_names} -> {new_names}; choose "
                          "another output directory (hydra.run.dir=...)")
    if diff:
        raise ConfigError(f"{out_dir} holds a run of a different configuration, which differs in "
                          f"{'; '.join(diff)}; choose another output directory (hydra.run.dir=...)")
    done = steps[0] if steps else 0
    if new_episodes < old_episodes:
        raise ConfigError(f"{out_dir} holds a run of {old_episodes} episodes; n_episodes={new_episodes} would "
                          f"shorten it (a run can only be extended: n_episodes >= {old_episodes})")
    complete = (new_episodes == old_episodes and os.path.exists(os.path.join(out_dir, COMPLETE))
                and all(os.path.exists(os.path.join(out_dir, f)) for f in COMPLETE_FILES))
    damaged = ()
    if complete:
        damaged = tuple(damaged_results(out_dir, len(fingerprint.get("conditions", ())) * fingerprint.get("n_seeds", 0)
                                        * new_episodes))
        complete = not damaged
    if not complete and (n_episodes - done) % chunk_episodes:
        raise ConfigError(f"{out_dir} holds a checkpoint after {done} episodes: the remaining {n_episodes - done} "
                          f"are not a whole number of chunks of chunk_episodes={chunk_episodes}; "
                          + resume_advice(n_episodes, done, trials_per_update))
    return Prior(episodes_done=done, run_episodes=old_episodes, complete=complete, damaged=damaged)


def begin(out_dir: str, fingerprint: dict) -> None:
    """Record the fingerprint (before the first result is written) and clear the COMPLETE marker."""
    marker = os.path.join(out_dir, COMPLETE)
    if os.path.exists(marker):
        os.remove(marker)
    atomic_write(os.path.join(out_dir, FINGERPRINT), json.dumps(fingerprint, sort_keys=True))


def finish(out_dir: str, record: dict) -> None:
    """Write the COMPLETE marker: the last file of a finished run."""
    atomic_write(os.path.join(out_dir, COMPLETE), json.dumps(record, indent=1))


def atomic_write(path: str, text: str, compress: bool = False) -> None:
    """Write via a temporary file and an atomic rename: a reader never sees half a file.
    `compress`: gzip the text (the caller names the path `*.gz`)."""
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with (gzip.open(tmp, "wt", compresslevel=9) if compress else open(tmp, "w")) as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:  # a full disk or an interrupt leaves no half-written temporary behind
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


_NO_DEFAULT = object()


def field_default(path: str, root: type = RunConfig) -> Any:
    """The code's default of the config leaf at a flattened path such as `env.primitives.commit`
    or `conditions[3].mismatch_cv` (a list entry by its element type's defaults), as `to_dict`
    writes it (tuples as lists); `_NO_DEFAULT` where the path names no leaf of the defaults."""
    obj: Any = root()
    for part in path.split("."):
        name = part.split("[")[0]
        if not dataclasses.is_dataclass(obj) or name not in {f.name for f in dataclasses.fields(obj)}:
            return _NO_DEFAULT
        if "[" in part:  # an entry of a tuple of dataclasses
            obj = typing.get_args(typing.get_type_hints(type(obj))[name])[0]()
        else:
            obj = getattr(obj, name)
    plain = lambda x: [plain(v) for v in x] if isinstance(x, tuple) else x
    return _NO_DEFAULT if dataclasses.is_dataclass(obj) else plain(obj)
