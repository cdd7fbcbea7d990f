"""The backends agree: the same seeds give the same repetitions on the local pool and on Ray."""

from __future__ import annotations

import dataclasses

import pytest

from teachrl.errors import UserError
from teachrl.experiments.backends import BACKENDS, get_backend
from teachrl.experiments.paper import deterministic_part
from teachrl.experiments.runner import run_experiment


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for the module (starting Ray takes seconds)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_backends_are_a_registry():
    assert set(BACKENDS) >= {"local", "ray"}
    with pytest.raises(UserError, match="choose from local, ray"):
        get_backend("slurm")


def test_local_pool_and_ray_give_the_same_results(local_ray, make_config, tmp_path, monkeypatch):
    local = run_experiment(make_config(tmp_path / "local", backend="local", workers=2))
    made = []  # the Ray tasks the backend made: it ran them on Ray, not on another backend

    def remote(*args, **kwargs):
        made.append(kwargs)
        return real_remote(*args, **kwargs)

    real_remote = local_ray.remote
    monkeypatch.setattr(local_ray, "remote", remote)
    ray = run_experiment(make_config(tmp_path / "ray", backend="ray", workers=2))
    monkeypatch.undo()
    assert made == [{"num_cpus": 1, "max_retries": 0}]
    assert local.ran == ray.ran == 6
    assert local_ray.is_initialized()  # the backend used the running instance, left it running
    assert [deterministic_part(r) for r in local.records] == [
        deterministic_part(r) for r in ray.records
    ]
    # In-process (one worker) is a third way to run them, and agrees too.
    inline = run_experiment(make_config(tmp_path / "inline", workers=1), report=False)
    assert [deterministic_part(r) for r in inline.records] == [
        deterministic_part(r) for r in local.records
    ]
    for key in ("rl", "hd-s-rl", "hd-s-rl-fb"):
        a, b = local.results["conditions"][key], ray.results["conditions"][key]
        assert a["total_robot_time_s"] == b["total_robot_time_s"]
        assert a["test"] == b["test"]


def test_a_killed_worker_is_a_one_line_error_and_running_again_finishes(make_config, tmp_path):
    """A worker killed from outside (the OOM killer, a stray kill) ends the run with a one-line
    error saying to run again, not a BrokenProcessPool traceback; running again finishes it."""
    import multiprocessing
    import os
    import signal
    import threading
    import time

    config = make_config(tmp_path / "exp", episodes=40)
    outcome: dict[str, object] = {}

    def run() -> None:
        try:
            run_experiment(config, report=False)
        except UserError as exc:
            outcome["error"] = str(exc)

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.monotonic() + 60
    while not multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # let the workers take their first jobs
    victim = multiprocessing.active_children()[0]
    assert victim.pid is not None
    os.kill(victim.pid, signal.SIGKILL)
    thread.join(120)
    assert "died" in str(outcome.get("error")) and "run the same command again" in str(
        outcome["error"]
    )
    assert "\n" not in str(outcome["error"])
    again = run_experiment(config, report=False)
    assert len(again.records) == 6  # running again finishes it (resuming what was done)


def test_a_users_mistake_in_a_ray_worker_is_one_line(local_ray, make_config, tmp_path):
    from teachrl.experiments.backends import run_ray

    config = dataclasses.replace(make_config(tmp_path / "ray", backend="ray"), task="nowhere")
    with pytest.raises(UserError) as raised:
        list(run_ray(config, [("rl", 0)]))  # the worker cannot build the task
    assert "unknown task 'nowhere'" in str(raised.value)
    assert "\n" not in str(raised.value)  # not Ray's traceback
