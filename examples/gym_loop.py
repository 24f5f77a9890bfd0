"""MT3 through a plain Gymnasium loop, beside the bench's own evaluation of the same episodes.

    MUJOCO_GL=egl .venv/bin/python examples/gym_loop.py [--skills "open drawer,pick up mug"] [--store /tmp/gym-demos]

Records one scripted demo per seen task of the skills, teaches MT3, then runs evaluation rollout 0 of
every task twice: through `env.reset()` / `env.step()` with a `PolicyAgent`, and with the bench's
`evaluate_episode`; prints both successes per task (they should agree).
"""
from __future__ import annotations

import argparse
import tempfile

import gymnasium as gym

import mt3.tasks.env  # noqa: F401  (registers mt3/SimTabletop-v0)
from mt3.api import default_components, derived_workspace, embed_store
from mt3.data.store import DemoStore
from mt3.errors import MT3Error
from mt3.eval.evaluation import EpisodeSetup, evaluate_episode
from mt3.policies.gym_agent import PolicyAgent
from mt3.policies.registry import make_policy
from mt3.tasks.demonstrator import record_demo
from mt3.tasks.suite import SuiteConfig


def gym_episode(env, agent: PolicyAgent, task_id: str, rollout: int) -> tuple[bool, str | None]:
    """One episode through the gym loop: (success, the stage of a pipeline error or None)."""
    obs, info = env.reset(options={"task": task_id, "rollout": rollout})
    try:
        action = agent.reset(obs)
    except MT3Error as exc:          # the decision refused: nothing moved
        return False, type(exc).__name__
    for _ in range(900):
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return bool(reward), info.get("error_stage")
        action = agent.act(obs)
    return False, "execution"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skills", default="open drawer,press button")
    ap.add_argument("--store", default=None, help="demo store directory (default: a temporary one)")
    args = ap.parse_args()
    config = SuiteConfig(seed=0, skills=tuple(args.skills.split(",")), indices=(0, 4))
    env = gym.make("mt3/SimTabletop-v0", suite=config.to_dict(), action_mode="pose", max_steps=900,
                   depth_noise=True, planning_scene="observed").unwrapped
    suite = env.suite
    store = DemoStore(args.store or tempfile.mkdtemp(prefix="mt3-gym-"))
    for task in suite:
        if task.split == "seen":
            store.add(record_demo(task, suite.scene_rng(task, 0), depth_noise=True))
    workspace = derived_workspace(store)
    parts = default_components(workspace=workspace)
    embed_store(store, parts["encoder"])
    agent = PolicyAgent(make_policy("mt3", store, **parts))
    bench = make_policy("mt3", store, **parts)
    print(f"{'task':40s} {'gym loop':>9s} {'bench':>6s}")
    for task in suite:
        ok, stage = gym_episode(env, agent, task.id, 0)
        record = evaluate_episode(bench, "mt3", suite, task, 0, store, EpisodeSetup(workspace=None))
        print(f"{task.id:40s} {str(ok):>9s} {str(record['success']):>6s}  {stage or ''}")
    env.close()


if __name__ == "__main__":
    main()
