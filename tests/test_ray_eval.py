"""Evaluation episodes as Ray tasks (``evaluate.py --ray``): on a Ray instance started by the
command and on a Ray head of the tests' own, the results of the local pool for the same seeds;
a worker killed mid-episode is retried and reported, nothing lost or counted twice. Short
episodes (``--max-episode-steps``) keep it fast."""

from __future__ import annotations

import json
import shutil

import pytest
from raytools import WorkerKiller, run

from agents.evaluation import runner

FLAT = ["--suite", "flat", "--episodes", "2", "--seed", "3", "--quiet"]


def _evaluate_cmd(ckpt, out, *extra: str) -> list[str]:
    return ["evaluate.py", str(ckpt), *FLAT, "--json", str(out), *extra]


def _as_json(report: dict) -> dict:
    """A report as its JSON file holds it (tuples as lists)."""
    return json.loads(json.dumps(report))


def _pickles_only(run_dir):
    """The run without its safe files: evaluation ships its (trusted) SB3 zip and VecNormalize."""
    for stem in (run_dir / "final_model", run_dir / "best" / "best_model"):
        for suffix in (".safetensors", ".json"):
            stem.with_suffix(suffix).unlink(missing_ok=True)
    return run_dir


def test_without_ray_nothing_of_it_is_imported(trained_run):
    code = (
        "import sys; from agents.evaluation import cli; "
        f"cli.main([{str(trained_run)!r}, '--suite', 'flat', '--episodes', '1', "
        "'--max-episode-steps', '5', '--workers', '2', '--quiet']); "
        "assert 'ray' not in sys.modules, 'ray was imported'"
    )
    run(["-c", code])


def test_the_episode_task_is_sent_by_reference_so_a_worker_sets_its_context_up_once():
    """Ray pickles the task's function; sent by value it would carry a copy of the module's
    ``_WORKER``, and every task would load the robot and the policies again."""
    code = (
        "import ray.cloudpickle as cp; from agents.evaluation import ray_executor as rx; "
        "fn = rx._episode_task._function; "
        "assert fn is rx._episode; "
        "assert cp.loads(cp.dumps(fn)) is fn, 'the task function was pickled by value'"
    )
    run(["-c", code])


def test_local_ray_gives_the_pool_results_and_extends_push_sweeps(trained_run, tmp_path):
    """``--ray`` alone: a Ray instance started by the command, 2 CPUs; the push benchmark's
    levels are extended per agent (two levels without a survivor) as with the pool."""
    out = tmp_path / "ray.json"
    push = ["--suite", "push", "--push-episodes", "1", "--seed", "3", "--quiet"]
    run(["evaluate.py", str(trained_run), *push, "--json", str(out), "--ray", "--workers", "2"])
    local = runner.evaluate([trained_run], suite="push", push_episodes=1, seed=3, workers=2)
    got = json.loads(out.read_text())
    assert got["results"] == _as_json(local)["results"]
    assert all(len(r["push_levels_Ns"]) > 4 for r in got["results"])  # past the first round
    ex = got["executor"]
    assert ex["kind"] == "ray" and ex["address"] == "local" and ex["cpus"] == 2
    assert ex["retries"] == 0 and ex["attempts"] == ex["tasks"] > 8
    assert local["executor"] == {"kind": "pool", "workers": 2, "batch": 16}  # batched episodes


def test_a_cluster_evaluation_ships_pickled_checkpoints_and_gives_the_local_results(
    ray_head, trained_run, tmp_path
):
    """On the tests' Ray head: a run with only its SB3 zip and VecNormalize pickle (this
    machine wrote it), its files shipped through the object store."""
    ckpt = _pickles_only(shutil.copytree(trained_run, tmp_path / "run"))
    out = tmp_path / "ray.json"
    run(_evaluate_cmd(ckpt, out, "--max-episode-steps", "40", "--ray", ray_head.address))
    local = runner.evaluate([ckpt], suite="flat", episodes=2, seed=3, max_episode_steps=40)
    got = json.loads(out.read_text())
    assert got["results"] == _as_json(local)["results"]
    assert got["agents"][1]["pickle_allowed"] and got["executor"]["address"] == ray_head.address
    assert got["executor"]["tasks"] == 2 * 2 and got["executor"]["nodes"] == 1


def test_a_worker_killed_mid_episode_is_retried_and_reported(ray_head, trained_run, tmp_path):
    """One worker process SIGKILLed while it runs an episode: Ray runs that task again, the
    report counts the retry, and the results are complete and equal to the local ones."""
    out = tmp_path / "ray.json"
    steps = ["--max-episode-steps", "150"]
    killer = WorkerKiller(ray_head, "_episode", after_s=0.3)
    killer.start()
    try:
        run(_evaluate_cmd(trained_run, out, *steps, "--ray", ray_head.address))
    finally:
        killer.stop.set()
        killer.join()
    assert killer.killed is not None, "no worker was killed: the episodes ended too soon"
    local = runner.evaluate([trained_run], suite="flat", episodes=2, seed=3, max_episode_steps=150)
    got = json.loads(out.read_text())
    assert got["results"] == _as_json(local)["results"]
    assert all(r["episodes"] == 2 for r in got["results"])
    ex = got["executor"]
    assert ex["tasks"] == 4 and ex["retries"] == 1 and ex["attempts"] == 5
    (retried,) = ex["retried"]
    assert killer.killed in retried["pids"] and retried["attempts"] == 2


def test_the_printed_report_says_which_episodes_were_retried():
    from agents.evaluation.cli import executor_line

    retried = [{"job": [1, 0, None, 3], "attempts": 2}]
    info = {"kind": "ray", "address": "HEAD:6379", "nodes": 2, "cpus": 4.0, "tasks": 6,
            "attempts": 7, "retries": 1, "retried": retried}  # fmt: skip
    assert executor_line(info) == (
        "episodes: 6 Ray tasks on HEAD:6379 (2 node(s), 4 CPUs), 7 attempts; 1 retried after "
        "its worker died (jobs (1, 0, None, 3))"
    )
    assert executor_line({"kind": "pool", "workers": 2}) == "episodes: pool, 2 worker(s)"
    assert (
        executor_line({"kind": "pool", "workers": 2, "batch": 16})
        == "episodes: pool, 2 worker(s), up to 16 at once"
    )


def test_an_empty_ray_address_is_exit_2(capsys):
    from agents.evaluation import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["--ray", " ", "--suite", "flat"])
    assert exc.value.code == 2 and "--ray" in capsys.readouterr().err
