"""Lanes sharded over several (forced host) devices give the results of one device."""

import os
import subprocess
import sys
import textwrap

import jax

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCRIPT = textwrap.dedent(
    """
    import sys, jax
    sys.path.insert(0, {tests!r})
    jax.config.update("jax_compilation_cache_dir", {cache!r})  # the test run's cache (conftest.py)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    from tiny import tiny_run
    from airhockey_jax.running.runner import Runner, use_partitioner
    from airhockey_jax.sweep import execute
    import dataclasses
    assert jax.device_count() == 4, jax.devices()
    one = dataclasses.replace(tiny_run(), n_devices=1)
    four = dataclasses.replace(tiny_run(), n_devices=4)
    execute(one, sys.argv[1], log=lambda s: None)
    for partitioner, out in (("gspmd", sys.argv[2]), ("shardy", sys.argv[3])):
        run = dataclasses.replace(four, cpu_partitioner=partitioner)
        use_partitioner(run)
        assert jax.config.jax_use_shardy_partitioner == (partitioner == "shardy")
        r = Runner(run)
        assert len(r.conditions.task.x_m.sharding.device_set) == 4  # the lanes really are spread
        execute(run, out, log=lambda s: None, runner=r)
    # n_devices=0: the most of the 4 devices that the lanes divide over (2 x 3 = 6 lanes: 3)
    assert Runner(dataclasses.replace(tiny_run(), n_seeds=3)).mesh.size == 3
    """
)


def test_sharded_run_equals_single_device(tmp_path):
    # the test run's XLA flags (conftest.py), so the one-device run's programs are those the
    # other tests compiled, and four forced host devices
    flags = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4"
    env = dict(os.environ, XLA_FLAGS=flags.strip(), JAX_PLATFORMS="cpu")
    a, b, c = tmp_path / "one", tmp_path / "four_gspmd", tmp_path / "four_shardy"
    code = SCRIPT.format(tests=os.path.join(ROOT, "tests"), cache=jax.config.jax_compilation_cache_dir)
    proc = subprocess.run([sys.executable, "-c", code, str(a), str(b), str(c)], env=env, cwd=ROOT, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows_a = (a / "episodes.csv").read_text().splitlines()
    rows_b = (b / "episodes.csv").read_text().splitlines()
    assert len(rows_a) == len(rows_b) > 1
    for ra, rb in zip(rows_a[1:], rows_b[1:]):
        ca, cb = ra.split(","), rb.split(",")
        assert ca[:4] == cb[:4] and ca[5] == cb[5]  # condition, seed, episode, success, length
        assert abs(float(ca[4]) - float(cb[4])) < 1e-3  # return, within float tolerance
    # the partitioners' programs compute alike: the same file
    assert (c / "episodes.csv").read_text() == (b / "episodes.csv").read_text()
