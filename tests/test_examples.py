"""The README's example of a new task learns, so the example stays true."""

import importlib.util
from pathlib import Path
from types import ModuleType

import pytest

CORRIDOR = Path(__file__).parent.parent / "examples" / "corridor_task.py"


def corridor(name: str) -> ModuleType:
    """The README's example task, imported as module ``name`` (it registers ``corridor``)."""
    spec = importlib.util.spec_from_file_location(name, CORRIDOR)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_corridor_task_learns_from_scratch() -> None:
    module = corridor("corridor_task")
    assert module.main(episodes=300, seed=0) >= 0.9


def test_a_users_r_action_lasts_until_the_r_state_changes() -> None:
    # The corridor defines no blending: its moves still last (r-steps of several primitive
    # steps), as its demonstrations are merged and as the paper's r-actions do.
    import numpy as np

    from teachrl.core import RQConfig, RQLearner
    from teachrl.session.loop import LoopConfig, TeachingSession
    from teachrl.tasks import get_task, make_env

    corridor("corridor_task_lasts")
    task = get_task("corridor")
    learner = RQLearner(RQConfig(epsilon=0.3))
    steps: list[int] = []
    learn = learner.learn
    learner.learn = lambda t, w=1.0: (steps.append(t.steps), learn(t, w))[1]  # type: ignore[method-assign]
    session = TeachingSession(task, make_env(task, "sim"), learner, np.random.default_rng(0))
    for _ in range(20):
        session.run_episode()
    assert max(steps) > 1
    session.config = LoopConfig(raction_lasts=False)  # the switch still makes every step one
    steps.clear()
    for _ in range(5):
        session.run_episode()
    assert steps and max(steps) == 1


def test_corridor_task_is_registered_and_learn_accepts_it() -> None:
    module = corridor("corridor_task_registry")
    result = module.learn_by_name(episodes=10)
    assert isinstance(result.task, module.CorridorTask)
    assert len(result.episodes) == 10 and len(result.learner.table) > 0


def test_the_command_finds_a_users_task_named_in_teachrl_tasks(tmp_path: Path) -> None:
    import os
    import shutil
    import subprocess
    import sys

    shutil.copy(CORRIDOR, tmp_path)
    src = Path(__file__).parent.parent / "src"
    env = {**os.environ, "PYTHONPATH": str(src), "TEACHRL_TASKS": "corridor_task:CorridorTask"}

    def teachrl(*args: str, **extra: str) -> subprocess.CompletedProcess[str]:
        command = [sys.executable, "-c", "from teachrl.cli import main; main()", *args]
        return subprocess.run(
            command, cwd=tmp_path, env={**env, **extra}, capture_output=True, text=True
        )

    learned = teachrl("learn", "--task", "corridor", "--condition", "rl", "--episodes", "30",
                      "--out", "p.json", "--no-record")  # fmt: skip
    assert learned.returncode == 0, learned.stderr
    shown = teachrl("policy", "show", "p.json")  # the file names the task: found by name
    assert shown.returncode == 0 and "task corridor" in shown.stdout, shown.stderr
    # Without it, or with a module that is not there, one line says where to name it.
    for extra in ({"TEACHRL_TASKS": ""}, {"TEACHRL_TASKS": "nowhere:Task"}):
        refused = teachrl("policy", "show", "p.json", **extra)
        assert refused.returncode == 2 and "TEACHRL_TASKS" in refused.stderr
        assert len(refused.stderr.strip().splitlines()) == 1, refused.stderr
    # A script (or a Ray worker) that imports teachrl's experiments first finds it too.
    script = "import teachrl.experiments.paper\nfrom teachrl.tasks import get_task\n"
    found = subprocess.run(
        [sys.executable, "-c", script + "print(get_task('corridor').name)"],
        cwd=tmp_path, env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert found.stdout.strip() == "corridor", found.stderr
    demos = teachrl("demos", "make", "--task", "corridor", "--out", "d")
    assert demos.returncode == 2 and "define demonstrate(env, count, rng)" in demos.stderr
    assert "Traceback" not in demos.stderr
    # The way on it names is one demos make has (not the learners' --demos-from, --demos 0).
    assert "teachrl demos record --task corridor" in demos.stderr and "--demos" not in (
        demos.stderr.replace("demos record", "").replace("demos make", "")
    )
    # Its advice is taken: --demos 0 needs no demonstrator.
    none = teachrl("learn", "--task", "corridor", "--condition", "hd-rl", "--demos", "0",
                   "--episodes", "2", "--out", "none.json", "--no-record")  # fmt: skip
    assert none.returncode == 0, none.stderr
    # Named otherwise (name=module:Factory), the task takes that name, and its files find it.
    alias = {"TEACHRL_TASKS": "hall=corridor_task:CorridorTask"}
    learned = teachrl("learn", "--task", "hall", "--condition", "rl", "--episodes", "3",
                      "--out", "hall.json", "--no-record", **alias)  # fmt: skip
    assert learned.returncode == 0, learned.stderr
    shown = teachrl("policy", "show", "hall.json", **alias)
    assert shown.returncode == 0 and "task hall" in shown.stdout, shown.stderr
    # A factory function named without a name: its tasks' own name finds the task.
    (tmp_path / "hall_factory.py").write_text(
        "from corridor_task import CorridorTask\ndef make_hall():\n    return CorridorTask()\n"
    )
    shown = teachrl("policy", "show", "p.json", TEACHRL_TASKS="hall_factory:make_hall")
    assert shown.returncode == 0 and "task corridor" in shown.stdout, shown.stderr
    # A name that is no class or factory is no task, and the unknown task's line says why.
    constant = teachrl("policy", "show", "hall.json", TEACHRL_TASKS="hall=corridor_task:STEP")
    assert constant.returncode == 2 and "is a dict, not a task class or factory" in (
        constant.stderr
    ), constant.stderr
    # A predicate that returns a bare string (or numpy's bool for a variable) is the user's
    # mistake: one line naming it, in the command and in an experiment's worker alike.
    (tmp_path / "bad_task.py").write_text(
        "from corridor_task import CorridorTask, dist\n"
        "from teachrl.core import PredicateSet, predicate\n"
        "side = predicate('dock', 'Side')(lambda frame: 'left')\n"
        "class BadTask(CorridorTask):\n"
        "    name = 'bad'\n"
        "    predicates = PredicateSet([side, dist])\n"
    )
    tasks = {"TEACHRL_TASKS": "corridor_task:CorridorTask,bad_task:BadTask"}
    for run in (
        ("learn", "--task", "bad", "--condition", "rl", "--episodes", "2", "--no-record",
         "--out", "bad.json"),
        ("experiment", "paper", "--task", "bad", "--reps", "1", "--episodes", "2",
         "--conditions", "rl", "--out", "exp", "--workers", "1"),
    ):  # fmt: skip
        bad = teachrl(*run, **tasks)
        assert bad.returncode == 2 and "Traceback" not in bad.stderr, bad.stderr
        assert bad.stderr.strip().splitlines() == [
            "error: predicate dock(Side) returned 'left': no list of argument tuples; "
            "return [(...,)]"
        ]


def test_a_task_without_a_vocabulary_gets_the_shipped_ones_that_fit() -> None:
    from teachrl.storage.vocabulary import load_vocabulary

    module = corridor("corridor_task_words")
    words = load_vocabulary(task=module.CorridorTask())
    assert words.lookup("good") and words.lookup("stop")  # qualifiers and controls: any task's
    assert str(words.lookup("left").command) == "move(left)"  # its own r-actions' commands
    assert words.lookup("forward") is None and words.lookup("grab") is None  # not its r-actions


def test_demos_record_refuses_a_task_that_cannot_store_frames_before_recording(
    tmp_path: Path,
) -> None:
    """The README's task has no frame encoding: demos record says so before a person spends
    minutes demonstrating (it said so at the end, and kept nothing)."""
    from teachrl.errors import UserError
    from teachrl.session.recording import RecordConfig, record_demonstrations

    corridor("corridor_task_record")

    class Never:
        def __getattr__(self, name: str) -> object:
            raise AssertionError("the keyboard was used before the task was checked")

    with pytest.raises(UserError, match="no demonstration format for task 'corridor'"):
        record_demonstrations(
            RecordConfig(task="corridor", out=tmp_path / "d"),
            keyboard=Never(),  # type: ignore[arg-type]
        )


def test_a_step_limit_cuts_a_users_environment_that_takes_no_option() -> None:
    """`teach --steps` and `demos record --steps` on a user's environment whose factory knows
    no ``max_episode_steps`` (it was passed one, and raised a TypeError)."""
    import numpy as np

    from teachrl.tasks import get_task, make_limited_env

    corridor("corridor_task_steps")
    env = make_limited_env(get_task("corridor"), "sim", 3)
    env.reset(seed=0)
    ends = [env.step(np.array([0.01, -1.0]))[3] for _ in range(3)]
    assert ends == [False, False, True]

    # A factory of **options that its env does not take is cut by the wrapper too.
    class Forwarding(type(get_task("corridor"))):  # type: ignore[misc]
        envs = {"sim": lambda **options: type(env.unwrapped)(**options)}

    forwarded = make_limited_env(Forwarding(), "sim", 2)
    forwarded.reset(seed=0)
    assert [forwarded.step(np.array([0.01, -1.0]))[3] for _ in range(2)] == [False, True]
    shipped = make_limited_env(get_task("pickplace"), "kinematic", 7)
    assert shipped.unwrapped.max_episode_steps == 7  # its own limit, not a wrapper over it


def test_a_users_frame_is_described_in_three_decimals_arrays_too() -> None:
    import numpy as np

    module = corridor("corridor_task_describe")
    frame = {"x": 9.703206539154053, "pos": np.array([3.67882265, 6.61919043]), "n": 3}
    assert module.CorridorTask().describe(frame) == "x=9.703, pos=[3.679 6.619], n=3"


def test_a_users_task_that_returns_the_wrong_kind_is_told_what_to_return() -> None:
    """Each ended in a traceback deep in the loop (a scalar has no astype; a string no name),
    or a StopIteration for a task with no environment."""
    from teachrl.errors import TaskLacks
    from teachrl.session.training import LearnConfig, learn
    from teachrl.tasks import register_task

    module = corridor("corridor_task_kinds")

    class Scalar(module.CorridorTask):  # type: ignore[name-defined,misc]
        name = "corridor-scalar"

        def instantiate(self, atom, frame, rng):  # type: ignore[no-untyped-def]
            return 1.0

    class Named(module.CorridorTask):  # type: ignore[name-defined,misc]
        name = "corridor-named"

        def abstract_action(self, frame, command):  # type: ignore[no-untyped-def]
            return "dock"

    class Nowhere(module.CorridorTask):  # type: ignore[name-defined,misc]
        name = "corridor-nowhere"
        envs: dict[str, object] = {}

    for task in (Scalar, Named, Nowhere):
        register_task(task.name, task)
    cases = {
        "corridor-scalar": "random_primitive's command is 1.0, where the environment takes",
        "corridor-named": "abstract_action returned 'dock'; return an Atom",
        "corridor-nowhere": "has no environment: give its class envs",
    }
    for name, message in cases.items():
        with pytest.raises(TaskLacks, match=message):
            learn(LearnConfig(task=name, condition="rl", demos=0, episodes=2, seed=0))


@pytest.mark.parametrize("condition", ["tamer", "coach", "rl-fb"])
def test_a_task_without_an_expert_is_refused_before_an_episode_ends(condition: str) -> None:
    """The README's corridor has no expert. TAMER never asks, so its simulated teacher used to
    find that out only when it first spoke, an episode or two in on some seeds, and the
    interrupted run's checkpoint told the user to resume into the same error."""
    from teachrl.errors import TaskLacks
    from teachrl.session.training import LearnConfig, learn

    corridor("corridor_task_no_expert")
    ended: list[object] = []
    for seed in range(3):
        with pytest.raises(TaskLacks, match="has no expert"):
            learn(
                LearnConfig(task="corridor", condition=condition, demos=0, episodes=3, seed=seed),
                on_episode=ended.append,
            )
    assert ended == []


def test_an_experiment_on_a_task_without_a_demonstrator_names_its_own_way_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The advice was learn's (``--demos-from``), an option the experiment does not have."""
    from checks import assert_one_line_error

    from teachrl.cli import main

    corridor("corridor_task_experiment")
    args = ["experiment", "paper", "--task", "corridor", "--reps", "1", "--episodes", "2"]
    with pytest.raises(SystemExit) as stop:
        main([*args, "--conditions", "rl,hd-rl", "--workers", "1", "--out", str(tmp_path / "x")])
    message = "has no scripted demonstrator: define demonstrate(env, count, rng) on it, or "
    assert_one_line_error(int(str(stop.value.code)), capsys.readouterr().err, message)


def test_a_wrong_factory_in_teachrl_tasks_is_said_even_when_its_module_registers_the_task(
    tmp_path: Path,
) -> None:
    """``corridor_task:Nope`` imports the module, which registers ``corridor`` itself, so the
    task was found and the wrong name never said."""
    import os
    import subprocess
    import sys

    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(CORRIDOR.parent), os.environ.get("PYTHONPATH", "")]),
        "TEACHRL_TASKS": "corridor_task:Nope",
    }
    args = ["learn", "--task", "corridor", "--condition", "rl", "--episodes", "1", "--no-record"]
    done = subprocess.run(
        [sys.executable, "-m", "teachrl", *args, "--out", str(tmp_path / "c.json")],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    notes = [line for line in done.stderr.splitlines() if line.startswith("note: ")]
    assert notes == [
        "note: TEACHRL_TASKS: cannot load corridor_task:Nope (module 'corridor_task' has no "
        "attribute 'Nope')"
    ], done.stderr


def test_one_task_object_under_two_names_keeps_each_its_own() -> None:
    from teachrl.tasks import get_task, register_task

    module = corridor("corridor_task_shared")
    shared = module.CorridorTask()
    register_task("hall-a", lambda: shared)
    register_task("hall-b", lambda: shared)
    assert (get_task("hall-a").name, get_task("hall-b").name) == ("hall-a", "hall-b")
    assert shared.name == "corridor"  # renamed copies, not the factory's own object


def test_a_factory_that_fails_or_wants_arguments_is_one_line() -> None:
    """A user's factory that raises ended in a traceback; one that needs arguments
    (``json:loads``) was refused as taking "no option " (with none given)."""
    import json

    from teachrl.errors import UserError
    from teachrl.tasks import get_task, register_task

    def broken() -> None:
        raise RuntimeError("boom in my task")

    register_task("broken-factory", broken)
    with pytest.raises(UserError) as failed:
        get_task("broken-factory")
    assert str(failed.value) == (
        "task broken-factory: making it failed (RuntimeError: boom in my task); fix its factory"
    )
    register_task("json-loads", json.loads)
    with pytest.raises(UserError, match=r"loads cannot be called with no arguments") as called:
        get_task("json-loads")
    assert "\n" not in str(called.value)


def test_a_users_task_defined_wrong_is_told_what_to_define(tmp_path: Path) -> None:
    """Each ended in a traceback (a dict() of an array, a bare NotImplementedError, a float
    unpacked, a string with no .atom, a Trace iterated), or, for an expert naming no r-action,
    in a run whose simulated teacher blamed every step, silently."""
    import numpy as np
    from checks import assert_one_line_error

    from teachrl.core import Atom, RAction, TaskDefinitionError
    from teachrl.core.demonstrations import Trace, tried_episode
    from teachrl.errors import TaskLacks, UserError
    from teachrl.session.training import LearnConfig, learn
    from teachrl.tasks import get_task, make_env, register_task
    from teachrl.tasks.base import BaseTask, scripted_demonstrations

    module = corridor("corridor_task_defined")
    base = module.CorridorTask

    class NoFrame(base):  # type: ignore[valid-type,misc]
        name = "corridor-noframe"
        frame = BaseTask.frame

    class NoReward(base):  # type: ignore[valid-type,misc]
        name = "corridor-noreward"
        task_reward = BaseTask.task_reward

    class NumberReward(base):  # type: ignore[valid-type,misc]
        name = "corridor-number"

        def task_reward(self, frame, next_frame):  # type: ignore[no-untyped-def]
            return -1.0

    class Strings(base):  # type: ignore[valid-type,misc]
        name = "corridor-strings"
        actions = ("move(left)", "move(right)", "dock")

    class OneTrace(base):  # type: ignore[valid-type,misc]
        name = "corridor-onetrace"

        def demonstrate(self, env, count, rng):  # type: ignore[no-untyped-def]
            return Trace([{"x": 0.0, "dock": 3.0}], [], [0.0])

    class Lost(base):  # type: ignore[valid-type,misc]
        name = "corridor-lost"

        def expert(self, frame):  # type: ignore[no-untyped-def]
            return "dock"

    class ShowsNoFrame(NoFrame):
        name = "corridor-showsnoframe"

        def demonstrate(self, env, count, rng):  # type: ignore[no-untyped-def]
            return [self.frame(env.reset()[0], 0.0)]

    for task in (NoFrame, NoReward, NumberReward, Strings, OneTrace, Lost, ShowsNoFrame):
        register_task(task.name, task)
    with pytest.raises(TaskLacks, match="observation, of type ndarray, is no mapping; define fr"):
        learn(LearnConfig(task="corridor-noframe", condition="rl", demos=0, episodes=1))
    frame = {"x": 0.0, "dock": 3.0}
    with pytest.raises(TaskLacks, match=r"has no task_reward\(frame, next_frame\)"):
        get_task("corridor-noreward").task_reward(frame, frame)
    moved = Trace([frame, {"x": 1.0, "dock": 3.0}], [np.array([1.0, -1.0])], [0.0, 0.04])
    with pytest.raises(TaskDefinitionError, match=r"returned -1.0; return a pair \(reward, do"):
        tried_episode(moved, get_task("corridor-number"))
    with pytest.raises(UserError, match=r"hold 'move\(left\)', a str; .*RAction.parse\('move"):
        get_task("corridor-strings")
    one = get_task("corridor-onetrace")
    with pytest.raises(UserError, match="demonstrate returned Trace; return a list of Trace"):
        scripted_demonstrations(one, make_env(one), 1, np.random.default_rng(0))
    with pytest.raises(TaskLacks, match="expert returned 'dock', which is none of its r-actions"):
        learn(LearnConfig(task="corridor-lost", condition="rl-fb", demos=0, episodes=3))
    # From the command: one line, and its session is recorded as failed, with the error.
    from typer.testing import CliRunner

    from teachrl.cli import app
    from teachrl.storage.sessions import list_sessions

    db = tmp_path / "s.sqlite"
    run = CliRunner().invoke(
        app,
        [
            *("learn", "--task", "corridor-lost", "--condition", "rl-fb", "--demos", "0"),
            *("--episodes", "3", "--out", str(tmp_path / "p.json"), "--store", str(db)),
        ],
    )
    assert_one_line_error(run.exit_code, run.output, "expert returned 'dock'")
    (session,) = list_sessions(db)
    assert session["status"] == "failed"
    # A demonstrator that fails is not called missing (demos make said "no demonstrator").
    out = str(tmp_path / "d")
    run = CliRunner().invoke(
        app, ["demos", "make", "--task", "corridor-showsnoframe", "--out", out]
    )
    assert_one_line_error(run.exit_code, run.output, "is no mapping; define frame(observation")
    # What they should be still works: the right kinds are accepted.
    assert get_task("corridor").actions[2] == RAction(Atom("dock"))


def test_a_users_task_code_that_raises_or_returns_no_frame_is_one_line_naming_it(
    tmp_path: Path,
) -> None:
    """A new user's predicate that read a missing key, a demonstrator that stepped its own env
    with a wrong command, and a ``frame`` that returned a list each ended in a traceback; a
    ``draw`` that returned a grey image was blamed on MuJoCo's OpenGL."""
    import numpy as np
    from checks import assert_one_line_error
    from typer.testing import CliRunner

    from teachrl.cli import app
    from teachrl.core import PredicateSet, TaskDefinitionError, predicate
    from teachrl.session.evaluation import EvaluateConfig
    from teachrl.session.training import LearnConfig, learn
    from teachrl.session.video import record_evaluation
    from teachrl.tasks import get_task, register_task

    module = corridor("corridor_task_raises")
    base = module.CorridorTask

    @predicate("dock", "Side")
    def misread(frame):  # type: ignore[no-untyped-def]
        return [("left",)] if frame["pos"] < 0 else []

    class Misreads(base):  # type: ignore[valid-type,misc]
        name = "corridor-misreads"
        predicates = PredicateSet([misread, module.dist])

    class Listed(base):  # type: ignore[valid-type,misc]
        name = "corridor-listed"

        def frame(self, observation, time):  # type: ignore[no-untyped-def]
            return [float(observation[0]), float(observation[1])]

    class Stumbles(base):  # type: ignore[valid-type,misc]
        name = "corridor-stumbles"

        def demonstrate(self, env, count, rng):  # type: ignore[no-untyped-def]
            env.reset(seed=0)
            return [np.zeros(1)[3]]

    class Grey(base):  # type: ignore[valid-type,misc]
        name = "corridor-grey"

        def draw(self, frame):  # type: ignore[no-untyped-def]
            return np.zeros((40, 200))

    for task in (Misreads, Listed, Stumbles, Grey):
        register_task(task.name, task)
    with pytest.raises(
        TaskDefinitionError, match=r"predicate dock\(Side\) raised KeyError: 'pos' at test_exa"
    ):
        learn(LearnConfig(task="corridor-misreads", condition="rl", demos=0, episodes=1))
    with pytest.raises(TaskDefinitionError, match=r"frame\(observation, time\) returned list; r"):
        learn(LearnConfig(task="corridor-listed", condition="rl", demos=0, episodes=1))
    with pytest.raises(
        TaskDefinitionError,
        match=r"corridor-stumbles's demonstrate raised IndexError: index 3 is out of bounds .* "
        r"at test_examples.py:\d+; fix it",
    ):
        learn(LearnConfig(task="corridor-stumbles", condition="hd-rl", demos=1, episodes=1))
    learned = learn(LearnConfig(task="corridor-grey", condition="rl", demos=0, episodes=2))
    with pytest.raises(TaskDefinitionError, match=r"draw\(frame\) returned an array of shape \(4"):
        record_evaluation(
            learned.learner.table,
            get_task("corridor-grey"),
            EvaluateConfig(episodes=1, seed=0),
            tmp_path / "v.mp4",
        )
    # From the command, one line each; and a run with nothing to learn from is refused before
    # it saves a policy that nothing could act on.
    out = tmp_path / "p.json"
    for args, said in (
        (["--task", "corridor-misreads", "--condition", "rl"], "predicate dock(Side) raised"),
        (["--task", "corridor", "--condition", "rl", "--episodes", "0"], "--episodes 0: con"),
        (
            ["--task", "corridor", "--condition", "hd-rl", "--demos", "0", "--episodes", "0"],
            "has nothing to learn from before its first episode",
        ),
    ):
        run = CliRunner().invoke(app, ["learn", *args, "--no-record", "--out", str(out)])
        assert_one_line_error(run.exit_code, run.output, said)
    assert not out.exists()


def test_teachrl_tasks_takes_its_entries_separated_by_commas_or_spaces(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Entries separated by a space were read as one, and refused as a factory named
    ``CorridorTask b=corridor_task:CorridorTask``."""
    import teachrl.tasks as tasks

    monkeypatch.setattr(tasks, "_plugins_loaded", False)
    monkeypatch.setattr(tasks, "TASKS", dict(tasks.TASKS))
    monkeypatch.setattr(tasks, "PLUGIN_PROBLEMS", [])
    monkeypatch.syspath_prepend(str(CORRIDOR.parent))
    entries = "a=corridor_task:CorridorTask  b=corridor_task:CorridorTask,\n c=corridor_task:Corr"
    monkeypatch.setenv("TEACHRL_TASKS", entries + "idorTask")
    tasks.load_plugins()
    assert tasks.PLUGIN_PROBLEMS == []
    assert {"a", "b", "c"} <= set(tasks.TASKS)


def test_the_readmes_controller_example_runs_a_saved_policy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The README's "policy in your own code" block, run as written on a ``teachrl learn``
    file, ends its episode and prints the outcome with the r-state and r-action."""
    import re

    from teachrl.session.training import LearnConfig, learn
    from teachrl.storage.policies import save_policy

    readme = (Path(__file__).parent.parent / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    code = next(b for b in blocks if "Controller.load" in b)
    run = learn(LearnConfig(condition="hd-rl", demos=5, episodes=5, seed=0))
    save_policy(tmp_path / "policy.json", run.learner.table, run.task, {"condition": "hd-rl"})
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.split()
    assert printed[0] in ("True", "False"), printed  # is_success
    assert "∧" in printed and printed[-1] in ("greedy", "rule", "blend", "explore"), printed
