"""The room-exit task: its environments' contract, the room generator and files, the laser
predicates on hand-made scans, the expert, and a learning run on a fixed seed."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from teachrl.core.relational import Atom
from teachrl.errors import UserError
from teachrl.tasks import get_task, make_env
from teachrl.tasks.navigation import predicates as P
from teachrl.tasks.navigation.envs import ANGLES, RANGE_MAX, PracticeRoomEnv
from teachrl.tasks.navigation.expert import TOLERANCE, expert_action
from teachrl.tasks.navigation.laser import detect_doors, discontinuities, place
from teachrl.tasks.navigation.rooms import (
    FAMILIES,
    NOT_FACING,
    ROBOT_RADIUS,
    Room,
    generate_room,
    load_room_file,
)

EXAMPLE_ROOM = Path(__file__).parents[2] / "examples" / "rooms" / "lab.yaml"


@pytest.mark.parametrize("name", ["practice", "irsim"])
def test_environments_pass_check_env(name: str) -> None:
    env = make_env(get_task("navigation", rooms="furnished"), name)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    env.close()


@pytest.mark.parametrize("family", FAMILIES)
def test_generated_rooms_are_valid(family: str) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        room = generate_room(family, rng)
        doors = len(room.exits)
        assert doors == 1 if family != "many-doors" else 2 <= doors <= 3
        widths = np.linalg.norm(room.exits[:, 1] - room.exits[:, 0], axis=1)
        assert np.all((widths >= 0.8 - 1e-9) & (widths <= 1.5 + 1e-9))
        assert not room.collides(room.start[:2], ROBOT_RADIUS)
        assert not room.outside(room.start[:2])
        for centre, normal in zip(room.door_centres, room.normals, strict=True):
            assert room.outside(centre + normal * 0.5) and not room.outside(centre - normal * 0.5)
            bearing = np.arctan2(*(centre - room.start[:2])[::-1])
            off = abs((room.start[2] - bearing + np.pi) % (2 * np.pi) - np.pi)
            assert off >= NOT_FACING - 1e-9  # the start never faces a door
        if family == "furnished":
            assert 2 <= len(room.furniture) <= 6
            for poly in room.furniture:  # never near a door
                assert np.min(np.linalg.norm(poly[:, None] - room.door_centres, axis=2)) > 1.5


def test_rooms_are_seeded() -> None:
    a = generate_room("l-shaped", np.random.default_rng(7))
    b = generate_room("l-shaped", np.random.default_rng(7))
    assert np.array_equal(a.walls, b.walls) and np.array_equal(a.start, b.start)


def _scan(segments: list[tuple[tuple[float, float], tuple[float, float]]]) -> np.ndarray:
    from teachrl.tasks.navigation.geometry import cast_rays

    return cast_rays(np.zeros(2), ANGLES, np.asarray(segments, float), RANGE_MAX)


def _seen_from(
    outline: list[tuple[float, float]], x: float, y: float
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """An open outline's walls (consecutive points; the door is the gap between its last and
    first point) in the frame of a robot at (x, y) heading along +x."""
    return [
        ((x0 - x, y0 - y), (x1 - x, y1 - y)) for (x0, y0), (x1, y1) in itertools.pairwise(outline)
    ]


def test_a_door_is_a_right_then_a_left_discontinuity() -> None:
    # A wall 3 m ahead with a 1 m gap straight ahead, closed around: one door, ahead, at 3 m.
    walls = [((3, -5), (3, -0.5)), ((3, 0.5), (3, 5)), ((-3, -5), (3, -5)), ((-3, 5), (3, 5))]
    walls.append(((-3, -5), (-3, 5)))
    ranges = _scan(walls)
    rights, lefts = discontinuities(ranges, ANGLES)
    assert len(rights) == 1 and len(lefts) == 1 and rights[0] < lefts[0]
    (door,) = detect_doors(ranges, ANGLES)
    assert abs(door.angle) < np.radians(3) and abs(door.distance - 3.0) < 0.1
    assert abs(door.width - 1.0) < 0.2
    frame = {"ranges": ranges, "angles": ANGLES}
    assert P.PREDICATES.rstate(frame).atoms == (
        Atom("doors_detected", ("front", "far")),
        Atom("place", ("in-room",)),
        Atom("way", ("front",)),
    )


def test_a_door_with_the_rooms_own_wing_behind_part_of_its_gap_is_a_door() -> None:
    # An L (x 0-10, y 0-8, the corner x > 5, y > 4 cut away) with its door in the cut-away
    # corner's lower wall (x 7-8.2 at y = 4); the robot at (9.5, 1.5). Through the gap's left
    # part the laser meets the outside of the other wing's wall (x = 5), through its right part
    # nothing: two drops on the left side, and the door's jambs are the outer steps.
    outline = [(8.2, 4), (10, 4), (10, 0), (0, 0), (0, 8), (5, 8), (5, 4), (7, 4)]
    ranges = _scan(_seen_from(outline, 9.5, 1.5))
    doors = detect_doors(ranges, ANGLES)
    centre = np.array([7.6 - 9.5, 4 - 1.5])
    assert any(np.linalg.norm(d.point - centre) < 0.3 for d in doors)
    (door,) = doors
    assert abs(door.width - 1.2) < 0.2 and door.depth == RANGE_MAX
    # Two crates framing a view of the wall and of the door in it are no door: the readings
    # beside them do not continue one straight wall through their corners.
    room = [((-4, -4), (6, -4)), ((6, -4), (6, 6)), ((6, 6), (4, 6)), ((3, 6), (-4, 6))]
    room += [((-4, 6), (-4, -4))]
    crates = []
    for cx, cy in ((1.55, 2.0), (-0.85, 2.0)):  # two diamonds, 0.35 m from centre to corner
        corners = [(cx + 0.35, cy), (cx, cy + 0.35), (cx - 0.35, cy), (cx, cy - 0.35)]
        crates += list(itertools.pairwise([*corners, corners[0]]))
    found = detect_doors(_scan(room + crates), ANGLES)
    assert all(np.linalg.norm(d.point - np.array([3.5, 6.0])) < 0.6 for d in found)


def test_a_door_onto_the_rooms_own_other_wing_alone_is_an_exit() -> None:
    # An L (x 0-10, y 0-8.5, the corner x > 5, y > 4 cut away) with its door in the cut-away
    # corner's wall x = 5 (y 5.5-6.7); the robot at (4, 7.8), above it. Every beam through the
    # gap meets the outside of the other wing's wall (y = 4), 1.5-3 m behind the door: no
    # escaping beam, no discontinuity pair, but one straight wall broken by a gap that shows
    # what lies beyond it.
    outline = [(5, 6.7), (5, 8.5), (0, 8.5), (0, 0), (10, 0), (10, 4), (5, 4), (5, 5.5)]
    walls = _seen_from(outline, 4.0, 7.8)
    ranges = _scan(walls)
    (door,) = detect_doors(ranges, ANGLES)
    assert door.opening and door.depth < RANGE_MAX and door.is_exit(RANGE_MAX)
    assert np.linalg.norm(door.point - np.array([1.0, -1.7])) < 0.3
    state = P.PREDICATES.rstate({"ranges": ranges, "angles": ANGLES})
    assert Atom("doors_detected", ("right", "far")) in state
    # The same gap without the wall beside its jambs (two short boards) is no opening.
    boards = [((1.0, -2.3), (1.0, -2.6)), ((1.0, -0.8), (1.0, -1.1)), walls[-2]]
    assert not any(d.opening for d in detect_doors(_scan(boards), ANGLES))


def test_a_door_half_hidden_by_furniture_is_glimpsed_and_the_way_goes_round() -> None:
    # A door 4 m ahead; a box 1.5 m ahead hides its left half: no door-shaped gap (one jamb is
    # the box's corner, far from the other), but beams escape through it: a glimpse, ahead,
    # as near as the box that hides it.
    walls = [((4, -5), (4, -0.5)), ((4, 0.5), (4, 5)), ((-3, -5), (4, -5)), ((-3, 5), (4, 5))]
    walls += [((-3, -5), (-3, 5)), ((1.5, 0.0), (1.5, 2.0)), ((1.5, 2.0), (2.5, 2.0))]
    walls += [((2.5, 2.0), (2.5, 0.0)), ((2.5, 0.0), (1.5, 0.0))]
    frame = {"ranges": _scan(walls), "angles": ANGLES}
    assert P.nearest_door(frame) is None and P.glimpse(frame) is not None
    state = P.PREDICATES.rstate(frame)
    assert Atom("doors_detected", ("front", "close")) in state
    assert Atom("way", ("front",)) in state
    # The panel's description says what the r-state heads for, not "no door seen".
    frame |= {"odometry": np.zeros(3)}
    assert "a way out glimpsed 1.5 m at" in get_task("navigation").describe(frame)


def test_the_way_round_a_corner_when_no_exit_is_in_sight() -> None:
    # An L: the robot (facing +x) at the bottom of its vertical arm, the other arm (and its
    # door) to the upper right, behind the reflex corner at (1, 3), ahead on the left: no exit
    # in sight; the way is to just beside the corner, on its open side, from where the robot
    # sees round it.
    outline = [(-1, -1), (1, -1), (1, 3), (6, 3), (6, 5), (-1, 5), (-1, -1)]
    walls = list(itertools.pairwise(outline))
    frame = {"ranges": _scan(walls), "angles": ANGLES}
    assert P.nearest_door(frame) is None and P.glimpse(frame) is None
    target = P.frontier(frame)
    assert target is not None and target[0] < 1.0
    assert abs(np.hypot(target[0] - 1.0, target[1] - 3.0) - P.FRONTIER_SIDE) < 0.2
    state = P.PREDICATES.rstate(frame)
    assert not any(a.name == "doors_detected" for a in state)
    assert Atom("way", ("left",)) in state
    # In a plain closed box every discontinuity is a wall seen edge-on: no way at all.
    box = [((-4, -4), (4, -4)), ((4, -4), (4, 4)), ((4, 4), (-4, 4)), ((-4, 4), (-4, -4))]
    assert P.frontier({"ranges": _scan(box), "angles": ANGLES}) is None


def test_the_way_goes_round_what_blocks_the_straight_line() -> None:
    # A post 1 m ahead, 0.4 m wide, in a closed room; heading for a point 3 m ahead, the way is
    # the clear heading nearest it, past the post's edge; with the post gone, straight on.
    box = [((-4, -4), (4, -4)), ((4, -4), (4, 4)), ((4, 4), (-4, 4)), ((-4, 4), (-4, -4))]
    post = [((1.0, -0.2), (1.0, 0.2)), ((1.0, 0.2), (1.3, 0.2)), ((1.3, 0.2), (1.3, -0.2))]
    frame = {"ranges": _scan(box + post), "angles": ANGLES}
    turned = P.detour(frame, np.array([3.0, 0.0]))
    assert turned is not None and np.radians(10) < abs(turned) < np.radians(45)
    assert P.head_direction(frame, np.array([3.0, 0.0])) in ("left", "right")
    assert P.detour({"ranges": _scan(box), "angles": ANGLES}, np.array([3.0, 0.0])) is None


DOOR_RIGHT_CLOSE = [((-0.5, -1.2), (-5, -1.2)), ((0.5, -1.2), (5, -1.2)), ((-5, 4), (5, 4))]
DOOR_RIGHT_CLOSE += [((-5, -1.2), (-5, 4)), ((5, -1.2), (5, 4))]
"""The first room turned: the gap 1.2 m to the robot's right."""


def test_door_to_the_right_and_close() -> None:
    state = P.PREDICATES.rstate({"ranges": _scan(DOOR_RIGHT_CLOSE), "angles": ANGLES})
    assert Atom("doors_detected", ("right", "close")) in state


def test_askew_tells_a_door_a_little_to_the_right_from_one_off_to_the_side() -> None:
    # A door in the wall 4 m ahead, its centre 1.2 m to the right: about 20° off the heading,
    # so `way(right)`, and driving on also gets there; the door beside the robot is not.
    walls = [((4, -5), (4, -1.7)), ((4, -0.7), (4, 5)), ((-4, -5), (-4, 5))]
    walls += [((-4, -5), (4, -5)), ((-4, 5), (4, 5))]
    ahead = P.PREDICATES.rstate({"ranges": _scan(walls), "angles": ANGLES})
    assert Atom("doors_detected", ("right", "far")) in ahead
    assert Atom("way", ("right",)) in ahead and Atom("askew") not in ahead
    beside = P.PREDICATES.rstate({"ranges": _scan(DOOR_RIGHT_CLOSE), "angles": ANGLES})
    assert Atom("way", ("right",)) in beside and Atom("askew") in beside


def test_no_door_in_a_closed_room_and_a_gap_between_furniture_is_no_door() -> None:
    box = [((-4, -4), (4, -4)), ((4, -4), (4, 4)), ((4, 4), (-4, 4)), ((-4, 4), (-4, -4))]
    assert detect_doors(_scan(box), ANGLES) == []
    # Two crates 3.5 m ahead with a 1 m gap between them, the wall 0.5 m behind: not a door,
    # though their faces line up as a wall's would (past their far ends the laser meets the
    # very wall it sees through the gap).
    crates = [((3.5, -2), (3.5, -0.5)), ((3.5, 0.5), (3.5, 2))]
    assert detect_doors(_scan(box + crates), ANGLES) == []


def test_obstacle_ahead_forbids_forward() -> None:
    wall = [((0.4, -3), (0.4, 3)), ((-3, -3), (0.4, -3)), ((-3, 3), (0.4, 3)), ((-3, -3), (-3, 3))]
    state = P.PREDICATES.rstate({"ranges": _scan(wall), "angles": ANGLES})
    assert Atom("obstacle", ("front", "close")) in state
    assert not P.applicable(P.FORWARD.atom, state)
    assert P.applicable(P.TURN_LEFT.atom, state)


def test_place_outside_and_in_room() -> None:
    behind = [((-0.5, -5), (-0.5, 5))]  # past a door: only the room's wall behind
    assert place(_scan(behind), ANGLES, RANGE_MAX) == "outside"
    box = [((-4, -4), (4, -4)), ((4, -4), (4, 4)), ((4, 4), (-4, 4)), ((-4, 4), (-4, -4))]
    assert place(_scan(box), ANGLES, RANGE_MAX) == "in-room"


def test_instantiate_samples_in_the_magnitude_ranges() -> None:
    rng = np.random.default_rng(0)
    open_floor = {"ranges": np.full(len(ANGLES), RANGE_MAX), "angles": ANGLES}
    for _ in range(20):
        v, w = P.instantiate(P.FORWARD.atom, open_floor, rng)
        assert 0.6 / 0.8 <= v <= 1.0 and abs(w) < 0.05
        v, w = P.instantiate(P.TURN_LEFT.atom, open_floor, rng)
        assert v == 0 and 1.0 / 1.5 <= w <= 1.0  # no door seen: a sharp turn
        assert P.abstract_action(open_floor, P.instantiate(P.TURN_RIGHT.atom, open_floor, rng)) == (
            P.TURN_RIGHT.atom
        )


def test_expert_exits_every_family_in_the_practice_simulator() -> None:
    task = get_task("navigation")
    rng = np.random.default_rng(0)
    ties: list[bool] = []
    for family in FAMILIES:
        env = PracticeRoomEnv(family)
        from teachrl.tasks.navigation.envs import wrap

        env = wrap(env)
        wins = 0
        for seed in range(5):
            obs, _ = env.reset(seed=seed)
            frame = task.frame(obs, 0.0)
            while True:
                right = expert_action(frame)
                accepted = task.acceptable(frame)
                # The teacher accepts the careful expert's choice and, roughly lined up, driving
                # on as well; never anything else.
                assert right in accepted
                assert accepted == {right, expert_action(frame, TOLERANCE["sloppy"])}
                ties.append(len(accepted) == 2)
                command = task.instantiate(right, frame, rng)
                obs, _, terminated, truncated, info = env.step(command.astype(np.float32))
                frame = task.frame(obs, 0.0)
                if terminated or truncated:
                    wins += bool(info["is_success"])
                    break
        assert wins == 5, family
    assert 0.0 < np.mean(ties) < 0.5  # a near tie now and then, not everywhere


def test_the_practice_simulator_is_as_noisy_as_the_robot_and_reproducible() -> None:
    """Practice draws ir-sim's laser and velocity noise from its own generator: the same seed
    gives the same episode, the exact model (noise off) gives the ray caster's ranges, and the
    noisy ranges scatter about them by the robot's laser noise."""
    from teachrl.tasks.navigation.envs import LASER_STD, cast_scan

    def episode(env: PracticeRoomEnv) -> tuple[np.ndarray, np.ndarray]:
        obs, _ = env.reset(seed=11)
        for _ in range(5):
            obs, *_ = env.step(np.array([1.0, 0.3], dtype=np.float32))
        return np.asarray(obs["ranges"], float), np.asarray(obs["pose"], float)

    noisy, noisy_pose = episode(PracticeRoomEnv("plain"))
    again, again_pose = episode(PracticeRoomEnv("plain"))
    exact_env = PracticeRoomEnv("plain", laser_noise=False, motion_noise=False)
    exact, exact_pose = episode(exact_env)
    assert np.array_equal(noisy, again) and np.array_equal(noisy_pose, again_pose)
    assert exact_env.room is not None
    assert np.allclose(exact, cast_scan(exact_env.room, exact_pose), atol=1e-5)
    assert 0.02 < np.linalg.norm(noisy_pose[:2] - exact_pose[:2]) < 0.5  # motion noise drifts
    laser_only = PracticeRoomEnv("plain", motion_noise=False)
    ranges, pose = episode(laser_only)
    assert np.allclose(pose, exact_pose)
    hit = exact < RANGE_MAX
    spread = float(np.std((ranges - exact)[hit]))
    assert 0.5 * LASER_STD < spread < 10 * LASER_STD


def test_room_file_loads_and_bad_files_are_one_line_errors(tmp_path: Path) -> None:
    room = load_room_file(EXAMPLE_ROOM)
    assert len(room.exits) >= 1 and not room.collides(room.start[:2], ROBOT_RADIUS)
    text = EXAMPLE_ROOM.read_text()
    no_door = tmp_path / "closed.yaml"
    no_door.write_text(text.split("exits:")[0])
    with pytest.raises(UserError, match="no door"):
        load_room_file(no_door)
    policy = tmp_path / "policy.json"  # JSON is YAML: a policy read as a room had "no door"
    policy.write_text('{"format": "teachrl-policy", "version": 1, "task": "navigation"}')
    with pytest.raises(UserError, match="not a room file"):
        load_room_file(policy)
    in_wall = tmp_path / "wall.yaml"
    in_wall.write_text(text.replace("state: [2.0, 2.0, 0.0]", "state: [0.0, 2.0, 0.0]"))
    with pytest.raises(UserError, match="inside a wall"):
        load_room_file(in_wall)
    with pytest.raises(UserError, match="neither a family"):
        get_task("navigation", rooms="castle")
    # A door that is no gap in a wall: on the floor of a closed room (crossed by driving over
    # it, a success never earned) or outside it (never reached): both were accepted.
    closed = "  - shape: {name: linestring, vertices: [[0, 0], [5, 0], [5, 5], [0, 5], [0, 0]]}\n"
    for exit_line in ("  - [[2.0, 3.0], [3.0, 3.0]]", "  - [[8.0, 8.0], [9.0, 8.0]]"):
        sealed = tmp_path / "sealed.yaml"
        sealed.write_text(
            "robot:\n  - kinematics: {name: diff}\n    shape: {name: circle, radius: 0.2}\n"
            f"    state: [1.0, 1.0, 0.0]\nobstacle:\n{closed}exits:\n{exit_line}\n"
        )
        with pytest.raises(UserError, match="is no gap in a wall"):
            load_room_file(sealed)
    # Values of the wrong kind are named, with the file, not taken for a missing option.
    for old, bad, message in [
        ("state: [2.0, 2.0, 0.0]", "state: [a, b, c]", "the robot's state"),
        ("state: [2.0, 2.0, 0.0]", "state: 5", "the robot's state"),
        ("  - [[6.0, 3.0], [6.0, 4.0]]", "  5", "'exits'"),
        ("obstacle:\n", "obstacle: 7\nx:\n", "'obstacle' must be a list"),
        ("obstacle:\n", "obstacle:\n  - 5\n", "obstacle 0 must be a mapping"),
    ]:
        broken = tmp_path / "broken.yaml"
        assert old in text
        broken.write_text(text.replace(old, bad, 1))
        with pytest.raises(UserError, match=message) as refused:
            get_task("navigation", rooms=str(broken))
        assert str(broken) in str(refused.value)


def test_a_blocked_doorway_is_refused_and_a_door_into_a_closet_leads_nowhere(
    tmp_path: Path,
) -> None:
    text = EXAMPLE_ROOM.read_text()

    def with_wall(vertices: str) -> Path:
        path = tmp_path / "room.yaml"
        wall = f"  - shape: {{name: linestring, vertices: {vertices}}}\n"
        path.write_text(text.replace("\nexits:", "\n" + wall + "exits:"))
        return path

    with pytest.raises(UserError, match="is blocked"):
        load_room_file(with_wall("[[6.0, 2.9], [6.0, 4.1]]"))  # along the doorway
    # A closet 0.2 m deep built onto the door (x = 6): both sides of the door are shut in, so
    # the outside is the side the start does not see: the closet, too shallow to be out.
    room = load_room_file(with_wall("[[6.0, 2.5], [6.2, 2.5], [6.2, 4.5], [6.0, 4.5]]"))
    assert np.allclose(room.normals, [[1.0, 0.0]])
    assert not room.outside(np.array([5.5, 3.5])) and not room.outside(room.start)
    plain = load_room_file(EXAMPLE_ROOM)
    assert np.allclose(plain.normals, [[1.0, 0.0]]) and plain.outside(np.array([6.5, 3.5]))
    # In an L, the start need not see the door: which side is the room is walked, not seen.
    outline = [(2, 6), (3, 6), (3, 3), (6, 3), (6, 0), (0, 0), (0, 6), (1, 6)]
    walls = [(outline[i], outline[i + 1]) for i in range(len(outline) - 1)]
    walls += [((1, 6), (1, 6.2)), ((1, 6.2), (2, 6.2)), ((2, 6.2), (2, 6))]  # the closet
    door = np.array([[(1.0, 6.0), (2.0, 6.0)]])
    ell = Room(np.array(walls, float), door, [], np.array([5.0, 1.0, 0.0]))
    assert np.allclose(ell.normals, [[0.0, 1.0]]) and not ell.outside(np.array([1.5, 5.0]))


def test_hd_rl_learns_to_exit_plain_rooms_on_a_fixed_seed() -> None:
    """hd-rl from 5 noisy demonstrations, 60 episodes in the practice simulator: the greedy
    policy exits most unseen plain rooms (the benchmark measures the full run on ir-sim)."""
    from teachrl.session.evaluation import EvaluateConfig, evaluate
    from teachrl.session.training import LearnConfig, learn

    result = learn(
        LearnConfig(
            task="navigation",
            env="practice",
            condition="hd-rl",
            episodes=60,
            seed=0,
            task_options={"rooms": "plain"},
        )
    )
    test = evaluate(result.learner.table, result.task, EvaluateConfig(env="practice", episodes=30))
    assert test.success >= 0.8


def test_the_default_family_named_is_the_run_without_it() -> None:
    """--rooms plain refused to resume a run started without --rooms, and the reverse."""
    from teachrl.experiments.paper import PaperConfig
    from teachrl.tasks import plain_options

    assert plain_options("navigation", {"rooms": "plain"}) == {}
    assert plain_options("navigation", {"rooms": "l-shaped"}) == {"rooms": "l-shaped"}
    config = PaperConfig(task="navigation")
    assert config.comparable("task_options", {"rooms": "plain"}) == config.comparable(
        "task_options", {}
    )
    assert config.comparable("task_options", {"rooms": "furnished"}) != {}


def test_the_papers_experiment_runs_on_the_tasks_own_robot_unless_told() -> None:
    """From Python, ``PaperConfig(task="navigation")`` ran on "fetch", pick-and-place's robot."""
    from teachrl.experiments.paper import PaperConfig

    assert PaperConfig(task="navigation").env == "irsim"
    assert PaperConfig(task="navigation", env="practice").env == "practice"
    assert PaperConfig().env == "fetch"


def test_a_room_file_edited_between_two_runs_is_not_resumed_as_the_same(tmp_path: Path) -> None:
    """Only the path was kept: a resumed experiment or learn run went on in another room."""
    from teachrl.cli.learning import resumed_settings, setting_difference
    from teachrl.experiments.paper import PaperConfig
    from teachrl.experiments.runner import check_experiment
    from teachrl.session.training import LearnConfig

    room = tmp_path / "room.yaml"
    room.write_text(EXAMPLE_ROOM.read_text())
    config = PaperConfig(task="navigation", task_options={"rooms": str(room)}, out=tmp_path / "x")
    check_experiment(config)
    check_experiment(config)  # the same file: resumed
    learned = resumed_settings(LearnConfig(task="navigation", task_options={"rooms": str(room)}))
    room.write_text(
        EXAMPLE_ROOM.read_text().replace("state: [2.0, 2.0, 0.0]", "state: [2.5, 2.0, 0.0]")
    )
    with pytest.raises(UserError, match="whose rooms file has been edited since: restore it"):
        check_experiment(config)
    now = resumed_settings(LearnConfig(task="navigation", task_options={"rooms": str(room)}))
    assert learned["task_files"] != now["task_files"]
    assert "another --rooms file" in setting_difference(
        "task_files", learned["task_files"], now["task_files"]
    )
    assert not resumed_settings(LearnConfig(task="navigation"))["task_files"]  # a family


def test_a_door_between_furniture_jambs_is_a_door_and_a_family_is_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two checks of the twenty-fourth stop went too far: an exit's ends were measured against
    the walls alone, and a family's name was digested as the file of that name beside it."""
    from teachrl.tasks import option_files

    text = EXAMPLE_ROOM.read_text()
    outline = "[[6.0, 4.0], [6.0, 7.0], [0.0, 7.0], [0.0, 0.0], [6.0, 0.0], [6.0, 3.0]]"
    assert outline in text
    pillars = (
        "  - shape: {name: polygon, vertices: [[5.9, 2.5], [6.1, 2.5], [6.1, 3.0], [5.9, 3.0]]}\n"
        "  - shape: {name: polygon, vertices: [[5.9, 4.0], [6.1, 4.0], [6.1, 4.5], [5.9, 4.5]]}\n"
    )
    # The wall's gap widened to 2.5-4.5, two pillars in it: the door between them, 3-4.
    framed = text.replace(outline, outline.replace("4.0]", "4.5]", 1).replace("3.0]]", "2.5]]"))
    room = tmp_path / "framed.yaml"
    room.write_text(framed.replace("\nexits:", "\n" + pillars + "exits:"))
    assert len(load_room_file(room).exits) == 1
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plain").write_text("not a room")
    assert option_files({"rooms": "plain"}) == {}
    assert set(option_files({"rooms": str(room)})) == {"rooms"}


def test_the_nearest_of_two_exits_is_the_one_headed_for() -> None:
    far_door = [((-5, 4), (-0.5, 4)), ((0.5, 4), (5, 4))]  # a second exit 4 m to the left
    walls = [w for w in DOOR_RIGHT_CLOSE if w != ((-5, 4), (5, 4))] + far_door
    frame = {"ranges": _scan(walls), "angles": ANGLES}
    assert len([d for d in P.doors(frame) if d.is_exit(RANGE_MAX)]) == 2
    assert Atom("doors_detected", ("right", "close")) in P.PREDICATES.rstate(frame)


def test_a_door_straight_behind_is_left_and_magnitudes_follow_the_scan() -> None:
    assert P.side(np.radians(-170)) == "left" and P.side(np.radians(-90)) == "right"
    rng = np.random.default_rng(0)
    wall = [((1.0, -3), (1.0, 3)), ((-3, -3), (1.0, -3)), ((-3, 3), (1.0, 3)), ((-3, -3), (-3, 3))]
    near_wall = {"ranges": _scan(wall), "angles": ANGLES}  # 1 m of clear path: slow
    v, _ = P.instantiate(P.FORWARD.atom, near_wall, rng)
    assert 0.25 / 0.8 <= v <= 0.4 / 0.8
    walls = [((4, -5), (4, -1.7)), ((4, -0.7), (4, 5)), ((-4, -5), (-4, 5))]
    walls += [((-4, -5), (4, -5)), ((-4, 5), (4, 5))]
    ahead = {"ranges": _scan(walls), "angles": ANGLES}  # the door ~20 deg right: a slight turn
    _, w = P.instantiate(P.TURN_RIGHT.atom, ahead, rng)
    assert 0.3 / 1.5 <= -w <= 0.6 / 1.5
