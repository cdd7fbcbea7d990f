"""The web teaching console, measured in a real browser (Debian's chromium, headless).

Prints three figures, each measured in this run:

1. click to reward applied: the wall time from a click on a qualifier button to the page being
   told the loop applied it (credited in the Q-table and committed to the SQLite record), p50 and
   p95 over ``--clicks`` clicks at the teaching speed (target p95 <= 100 ms);
2. pictures per second in each of 3 tabs while the robot learns on Fetch (target >= 10), over
   the window and over the part of it the robot moved (``navigation``: the same for the
   navigation task's top view);
3. a scripted browser teacher (Playwright, clicks only) teaching hd-rl-fb on the kinematic
   simulator for ``--episodes`` episodes (80: about 1.5 minutes of robot time), then the
   downloaded policy's success on 100 unseen tasks (evaluation seeds, never used in training;
   target >= 95%); ``--keep DIR`` keeps the policy, the JSON has each episode's interventions.

    python benchmarks/bench_console.py            # all three
    python benchmarks/bench_console.py --only latency,frames,navigation
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.console.browser import launch_chromium
from teachrl.console.server import ConsoleServer, ServeConfig
from teachrl.console.worker import ConsoleConfig
from teachrl.session.evaluation import EvaluateConfig, evaluate
from teachrl.storage.policies import load_policy_file
from teachrl.teachers.protocol import TEACHING_SPEED

# Clicks a qualifier and resolves with the milliseconds until its timeline entry shows the
# loop's outcome; null when the robot asked meanwhile (feedback then waits for the answer).
CLICK_JS = """(phrase) => new Promise((done) => {
  const timeline = document.getElementById("timeline");
  const box = document.getElementById("question");
  let asked = !box.hidden;
  if (asked) { done(null); return; }
  const watch = new MutationObserver(() => { if (!box.hidden) asked = true; });
  watch.observe(box, { attributes: true });
  const before = new Set(timeline.querySelectorAll("li[data-outcome='reward']"));
  const start = performance.now();
  const finish = (value) => { observer.disconnect(); watch.disconnect(); done(value); };
  const observer = new MutationObserver(() => {
    for (const li of timeline.querySelectorAll("li[data-outcome='reward']")) {
      if (!before.has(li)) { finish(asked ? null : performance.now() - start); return; }
    }
  });
  observer.observe(timeline, { subtree: true, childList: true, attributes: true });
  document.querySelector(`#qualifiers button[data-phrase='${phrase}']`).click();
  setTimeout(() => finish(null), 10000);
})"""

# Answers any question with its first option, so a benchmark never stalls on one (also one that
# was open before this ran).
AUTO_ANSWER_JS = """() => {
  let last = null;
  setInterval(() => {
    const box = document.getElementById("question");
    const b = box.querySelector("#options button");
    if (box.hidden || !b || b === last) return;
    last = b; b.click();
  }, 50);
}"""


def _launch(playwright: Any, profile: Path) -> Any:
    return launch_chromium(playwright, profile)


def _server(tmp: Path, **options: Any) -> ConsoleServer:
    config = ConsoleConfig(store=tmp / "sessions.sqlite", demos_dir=tmp / "demos", **options)
    return ConsoleServer(config, ServeConfig(port=0)).start()


def latency(playwright: Any, tmp: Path, clicks: int, env: str) -> dict[str, Any]:
    """Click-to-applied times at the teaching speed, one tab."""
    server = _server(tmp / f"latency-{env}", env=env, speed=TEACHING_SPEED, ask_timeout=5.0)
    context = _launch(playwright, tmp / f"profile-latency-{env}")
    try:
        page = context.new_page()
        page.goto(server.url)
        page.wait_for_selector("#qualifiers button[data-phrase='good']")
        page.evaluate(AUTO_ANSWER_JS)
        times: list[float] = []
        skipped = 0
        rng = np.random.default_rng(0)
        while len(times) < clicks and skipped < clicks:
            time.sleep(float(rng.uniform(0.15, 0.4)))  # clicks at random phases of a step
            ms = page.evaluate(CLICK_JS, "good" if rng.random() < 0.5 else "bad")
            if ms is None:
                skipped += 1
            else:
                times.append(float(ms))
    finally:
        context.close()
        server.stop()
    times.sort()
    return {
        "env": env,
        "clicks": len(times),
        "skipped_while_asking": skipped,
        "p50_ms": statistics.median(times),
        "p95_ms": times[max(0, int(np.ceil(0.95 * len(times))) - 1)],
        "max_ms": times[-1],
    }


def frames(
    playwright: Any,
    tmp: Path,
    seconds: float,
    speed: float,
    tabs: int,
    env: str = "fetch",
    task: str = "pickplace",
) -> dict[str, Any]:
    """Pictures per second received by each of ``tabs`` tabs while the robot learns on ``env``:
    over the whole window, and over the part of it the robot moved (not standing still for an
    answer: there is nothing new to show then)."""
    server = _server(
        tmp / f"frames-{env}-{speed}", task=task, env=env, speed=speed, ask_timeout=5.0
    )
    context = _launch(playwright, tmp / f"profile-frames-{env}-{speed}")
    try:
        pages = []
        for n in range(tabs):
            page = context.new_page()
            page.goto(server.url)
            page.wait_for_selector("#qualifiers button")
            if n == 0:
                page.evaluate(AUTO_ANSWER_JS)
            pages.append(page)
        time.sleep(2.0)
        count = "() => Number(document.getElementById('view').dataset.frames || 0)"
        worker = server.worker
        pictures = worker.pictures
        assert pictures is not None
        rendered0, asked0 = worker.frames, worker.waited("answer")
        busy0 = pictures.render_seconds
        start = [p.evaluate(count) for p in pages]
        t0 = time.monotonic()
        time.sleep(seconds)
        elapsed = time.monotonic() - t0
        end = [p.evaluate(count) for p in pages]
        rendered = worker.frames - rendered0
        busy = pictures.render_seconds - busy0
        # Robot seconds standing still are wall seconds (the robot clock counts waits 1:1).
        asking = min(worker.waited("answer") - asked0, elapsed)
        episodes = worker.state()["episodes"]
    finally:
        context.close()
        server.stop()
    per_tab = [(b - a) / elapsed for a, b in zip(start, end, strict=True)]
    moving = max(elapsed - asking, 1e-9)
    return {
        "env": env,
        "speed": speed,
        "tabs": tabs,
        "seconds": round(elapsed, 1),
        "per_tab_fps": [round(f, 1) for f in per_tab],
        "per_tab_fps_moving": [round((b - a) / moving, 1) for a, b in zip(start, end, strict=True)],
        "rendered_fps": round(rendered / elapsed, 1),
        "ms_per_picture": round(1000 * busy / max(rendered, 1), 1),
        "asking_seconds": round(asking, 1),
        "episodes_finished": episodes,
    }


def scripted_teacher(
    playwright: Any,
    tmp: Path,
    episodes: int,
    speed: float,
    seed: int,
    keep: Path | None = None,
) -> dict[str, Any]:
    """A scripted person at the page: reads the robot's frame from it and clicks the expert's
    command when the robot's last r-action was not the expert's, "good" now and then when it
    was, and the expert's r-action when asked. Then the policy is downloaded from the page and
    evaluated on 100 unseen tasks."""
    server = _server(
        tmp / "teacher",
        env="kinematic",
        condition="hd-rl-fb",
        speed=speed,
        episodes=episodes,
        seed=seed,
        ask_timeout=30.0,
    )
    task, vocabulary = server.worker.task, server.worker.vocabulary
    context = _launch(playwright, tmp / "profile-teacher")
    clicks = {"command": 0, "good": 0, "answer": 0}
    rng = np.random.default_rng(seed)
    started = time.monotonic()
    try:
        page = context.new_page()
        page.goto(server.url)
        page.wait_for_selector("#commands button")
        read = """() => ({frame: document.getElementById('view').dataset.frame,
            step: document.getElementById('view').dataset.step || '',
            rule: document.getElementById('rule').textContent,
            asking: !document.getElementById('question').hidden,
            done: document.getElementById('run').dataset.control})"""
        last_step, last_frame = "", None
        while server.worker.state()["episodes"] < episodes:
            seen = page.evaluate(read)
            frame = _frame(seen["frame"])
            if seen["asking"]:
                options = page.locator("#options button").all_inner_texts()
                want = str(task.expert(frame))
                choice = want if want in options else options[0]
                page.click(f"#options button[data-action='{choice}']")
                clicks["answer"] += 1
                page.wait_for_timeout(100)
                continue
            if seen["step"] != last_step and last_frame is not None and seen["rule"]:
                did = seen["rule"].rsplit(" Then ", 1)[-1]
                right = str(task.expert(last_frame))
                if did != right:
                    phrase = vocabulary.commands_for(task.expert(frame))[0].phrase
                    page.click(f"#commands button[data-phrase='{phrase}']")
                    clicks["command"] += 1
                elif rng.random() < 0.2:
                    page.click("#qualifiers button[data-phrase='good']")
                    clicks["good"] += 1
            last_step, last_frame = seen["step"], frame
            page.wait_for_timeout(60)
        teaching_wall = time.monotonic() - started
        with page.expect_download() as download:
            page.click("#download")
        policy = tmp / "taught.json"
        download.value.save_as(policy)
        if keep is not None:
            keep.mkdir(parents=True, exist_ok=True)
            shutil.copy(policy, keep / f"taught-seed{seed}-{time.strftime('%H%M%S')}.json")
        curve = list(server.worker.curve)
    finally:
        context.close()
        server.stop()
    task2, table, _ = load_policy_file(policy)
    result = evaluate(table, task2, EvaluateConfig(env="kinematic", episodes=100, seed=seed))
    return {
        "episodes_taught": len(curve),
        "teaching_wall_s": round(teaching_wall, 1),
        "robot_time_s": round(curve[-1]["robot_time"], 1) if curve else 0.0,
        "clicks": clicks,
        "taught_success_last_10": float(np.mean([c["success"] for c in curve[-10:]])),
        "unseen_tasks": result.episodes,
        "unseen_success": result.success,
        "unseen_incomplete": result.incomplete,
        "unseen_failed": result.failed,
        "per_episode": [
            {"success": c["success"], "interventions": c["interventions"]} for c in curve
        ],
    }


def _frame(raw: str | None) -> dict[str, Any]:
    data = json.loads(raw or "{}")
    return {k: np.asarray(v, dtype=float) if isinstance(v, list) else v for k, v in data.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default="latency,frames,teacher")
    parser.add_argument("--clicks", type=int, default=60)
    parser.add_argument("--seconds", type=float, default=15.0, help="frames: measuring window")
    parser.add_argument("--tabs", type=int, default=3)
    parser.add_argument("--speeds", default=f"{TEACHING_SPEED},0.5,1.0", help="frames: speeds")
    parser.add_argument("--episodes", type=int, default=80, help="teacher: episodes taught")
    parser.add_argument("--teacher-speed", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--keep", type=Path, help="teacher: keep the downloaded policy here")
    args = parser.parse_args(argv)
    wanted = set(args.only.split(","))
    from playwright.sync_api import sync_playwright

    results: dict[str, Any] = {"load_average": list(os.getloadavg()), "cpus": os.cpu_count()}
    print(f"load average {os.getloadavg()} on {os.cpu_count()} CPUs", flush=True)
    with tempfile.TemporaryDirectory() as tmp_name, sync_playwright() as playwright:
        tmp = Path(tmp_name)
        if "latency" in wanted:
            for env in ("kinematic", "fetch"):
                r = latency(playwright, tmp, args.clicks, env)
                results[f"latency_{env}"] = r
                print(
                    f"click -> reward applied ({env}, speed {TEACHING_SPEED}): p50 "
                    f"{r['p50_ms']:.0f} ms, p95 {r['p95_ms']:.0f} ms, max {r['max_ms']:.0f} ms "
                    f"over {r['clicks']} clicks ({r['skipped_while_asking']} skipped: the robot "
                    f"was asking)  target p95 <= 100 ms",
                    flush=True,
                )
        if "frames" in wanted:
            for speed in [float(v) for v in args.speeds.split(",")]:
                r = frames(playwright, tmp, args.seconds, speed, args.tabs)
                results[f"frames_{speed}"] = r
                print(
                    f"Fetch pictures/s at speed {speed} with {r['tabs']} tabs: per tab "
                    f"{r['per_tab_fps']} over {r['seconds']} s, {r['per_tab_fps_moving']} while "
                    f"the robot moved ({r['asking_seconds']} s of it waiting for answers); "
                    f"rendered {r['rendered_fps']}/s at {r['ms_per_picture']} ms each, "
                    f"{r['episodes_finished']} episodes  target >= 10",
                    flush=True,
                )
        if "navigation" in wanted:
            r = frames(
                playwright, tmp, args.seconds, TEACHING_SPEED, args.tabs, "irsim", "navigation"
            )
            results["frames_navigation"] = r
            print(
                f"navigation top view pictures/s at speed {TEACHING_SPEED} with {r['tabs']} tabs: "
                f"per tab {r['per_tab_fps']} ({r['per_tab_fps_moving']} while moving); rendered "
                f"{r['rendered_fps']}/s at {r['ms_per_picture']} ms each",
                flush=True,
            )
        if "teacher" in wanted:
            r = scripted_teacher(
                playwright, tmp, args.episodes, args.teacher_speed, args.seed, args.keep
            )
            results["teacher"] = r
            print(
                f"scripted browser teacher, hd-rl-fb on kinematic: {r['episodes_taught']} "
                f"episodes ({r['robot_time_s']} robot s, {r['teaching_wall_s']} wall s, clicks "
                f"{r['clicks']}), last 10 {r['taught_success_last_10']:.0%}; downloaded policy on "
                f"{r['unseen_tasks']} unseen tasks: {r['unseen_success']:.0%} success, "
                f"{r['unseen_incomplete']:.0%} incomplete, {r['unseen_failed']:.0%} failed  "
                "target >= 95%",
                flush=True,
            )
    print(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
