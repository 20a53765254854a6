"""The OccAnt-style navigator and its mappers: episodes solved with the oracle map, the
collision patch, recovery, mapper table and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import pointnav_env  # noqa: F401  (registers the env)
from agents.global_map import global_grid
from agents.mappers import DepthMapper, LearnedMapper, OracleMapper, make_mapper, one_hot
from agents.navigator import Navigator, NavigatorConfig, goal_from_observation, mark_collision_patch
from indolayout.checkpoints import save_checkpoint
from indolayout.models import build_model
from pointnav_env.conventions import difficulty_of
from pointnav_env.env import IndoPointNavEnv
from pointnav_env.episodes import PointNavEpisode
from pointnav_env.measures import STOP

SENSORS = ("rgb", "depth", "local_map", "pointgoal_with_gps_compass", "pose")


@pytest.fixture(scope="module")
def walled_room(walled_room_path):
    """The walled room of ``conftest.walled_room_path`` in an env with every sensor."""
    env = IndoPointNavEnv(scenes=[str(walled_room_path)], sensors=SENSORS)
    yield env
    env.close()


def _episode(env, start, yaw, goal):
    sid = env._source.scene_ids[0]
    g = env.sim.load_scene(sid).navmap.geodesic_distance(start, goal)
    return PointNavEpisode("t", sid, (*start, 0.0), yaw, (*goal, 0.0), g, difficulty_of(g))


def _play(env, nav, episode, max_steps=500):
    obs, info = env.reset(options={"episode": episode})
    nav.reset()
    for _ in range(max_steps):
        action = nav.act(obs)
        obs, _, done, _, info = env.step(action)
        if done:
            break
    return info, action


def test_oracle_navigator_solves_an_open_room_episode(walled_room):
    ep = _episode(walled_room, (2.0, 2.0), 0.3, (4.0, 5.5))
    info, last = _play(walled_room, Navigator(OracleMapper()), ep)
    assert last == STOP and info["success"] == 1.0
    assert info["spl"] > 0.7


def test_oracle_navigator_makes_the_detour(walled_room):
    ep = _episode(walled_room, (4.0, 2.0), 0.0, (8.0, 2.0))  # wall in between, gap at y > 7
    assert ep.geodesic_distance > 1.8 * ep.euclidean_distance
    nav = Navigator(OracleMapper())
    info, last = _play(walled_room, nav, ep)
    assert info["success"] == 1.0
    ys = nav.grid.cell_to_world(np.argwhere(nav.state.visited))[:, 1]
    assert ys.max() > 7.0 - 2.0  # went round the wall's end (start frame: start at y = 2)


def test_collision_patch_widens_and_resets():
    """OccAnt's rule: every forward step that moved less than a cell widens the patch by 2
    (up to 9); one that moved at least a cell resets it to 1, collision or not."""
    nav = Navigator(OracleMapper())
    cfg = nav.config
    st = nav.state
    st.pose, st.last_action = np.array([0.0, 0.0, 0.0]), 1
    st.sensed_pose = st.pose.copy()
    widths = []
    for _ in range(6):  # forward steps that do not move: consecutive collisions
        st.collisions[:] = False
        nav._check_collision(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0]))
        st.last_action = 1
        widths.append(int(st.collisions.sum()) // cfg.collision_length)
    assert widths == [3, 5, 7, 9, 9, 9]
    assert len(st.patches) == 6 and st.collision_steps == [0] * 6
    st.collisions[:] = False
    nav._check_collision(np.array([0.1, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]))  # moved 0.1 m
    assert st.collision_width == 1 and st.collided
    assert int(st.collisions.sum()) == cfg.collision_length  # a 1-wide patch
    st.sensed_pose = np.array([0.1, 0.0, 0.0])
    nav._check_collision(np.array([0.35, 0.0, 0.0]), np.array([0.35, 0.0, 0.0]))  # full step
    assert st.collision_width == 1 and not st.collided


def test_boxed_in_agent_forgets_only_old_collision_marks():
    nav = Navigator(OracleMapper())
    st = nav.state
    old = np.array([[480, 485], [480, 486]])
    new = np.array([[470, 480]])
    st.patches = [(1, old), (40, new)]
    for cells in (old, new):
        st.collisions[cells[:, 0], cells[:, 1]] = True
    st.step = 45
    assert nav._forget_old_collisions()          # the patch of step 1 is > 30 steps old
    assert st.collisions.sum() == 1 and st.collisions[470, 480]
    assert not nav._forget_old_collisions()      # nothing older left


def test_stuck_agent_escapes_away_from_the_collided_heading():
    """Open explored floor, six collisions in a row facing +x: the escape goal lies behind."""
    nav = Navigator(OracleMapper())
    st = nav.state
    st.global_map[1] = 1.0  # explored, free everywhere
    st.goal_xy = np.array([3.0, 0.0])
    st.collision_steps = [10, 11, 12, 13, 14, 15]
    st.step = 16
    nav._plan(np.array([0.0, 0.0, 0.0]))
    assert st.mode == "escape" and st.escapes == 1 and st.collision_steps == []
    d = st.local_goal - np.array([0.0, 0.0])
    assert d[0] < 0 and 0.2 <= np.hypot(*d) <= 0.5
    nav._plan(np.array([0.0, 0.0, 0.0]))          # not stuck any more: plans to the goal
    assert st.mode == "plan" and st.local_goal[0] > 0


def test_stuck_agent_retraces_its_own_moves():
    """Moves started at (0, 0), (0.25, 0), (0.5, 0) then a partial one at (0.5, 0.1): the
    escape retraces them in reverse for 0.5 m, one waypoint after the other."""
    nav = Navigator(OracleMapper())
    st = nav.state
    st.global_map[1] = 1.0
    st.goal_xy = np.array([3.0, 0.0])
    st.move_starts = [np.array(p) for p in ([0.0, 0.0], [0.25, 0.0], [0.5, 0.0], [0.5, 0.1])]
    st.collision_steps = [10, 20, 30, 40]
    st.step = 45
    pose = np.array([0.52, 0.15, 0.0])
    assert nav._needs_plan(pose)                              # stuck forces a decision
    nav._plan(pose)
    assert st.mode == "escape" and np.allclose(st.local_goal, [0.5, 0.1]) and st.path is None
    # 0.05 + 0.1 + 0.25 = 0.4 m < 0.5 m: one more move back, to (0, 0)
    assert [tuple(p) for p in st.escape_queue] == [(0.5, 0.0), (0.25, 0.0), (0.0, 0.0)]
    assert not nav._needs_plan(np.array([0.5, 0.1, 0.0]))     # reached: the next waypoint
    assert np.allclose(st.local_goal, [0.5, 0.0]) and st.move_starts == []
    st.move_starts, st.collision_steps = [], [50, 51, 52, 53]
    nav._plan(np.array([2.0, 0.0, 0.0]))  # no moves to retrace: behind the heading
    assert st.mode == "escape" and st.local_goal[0] < 2.0


def test_collision_blocks_the_path_ahead_and_triggers_a_replan():
    nav = Navigator(OracleMapper())
    st = nav.state
    st.global_map[1] = 1.0
    st.goal_xy = np.array([2.0, 0.0])
    pose = np.array([0.0, 0.0, 0.0])
    st.pose = st.sensed_pose = pose
    st.step = 5
    nav._plan(pose)
    st.steps_since_plan = 1
    assert not nav._needs_plan(pose)
    st.last_action = 1
    nav._check_collision(pose, pose)             # a forward step that did not move
    assert st.collided and nav._needs_plan(pose)
    nav._plan(pose)                              # the new plan avoids the patch
    assert not st.collisions[tuple(st.path.T)].any()


def test_collision_patch_lies_just_ahead():
    grid = global_grid(NavigatorConfig().map)
    mask = np.zeros(grid.shape, bool)
    mark_collision_patch(mask, grid, np.array([1.0, 2.0, math.pi / 2]), 3, 2, 0.1)
    pts = grid.cell_to_world(np.argwhere(mask))
    assert len(pts) == 6
    assert np.all(pts[:, 1] > 2.1) and np.all(pts[:, 1] < 2.25)      # ahead = +y
    assert np.all(np.abs(pts[:, 0] - 1.0) <= 0.076)                   # centred, 3 wide


def test_goal_from_observation():
    g = goal_from_observation(np.array([1.0, 1.0, math.pi / 2]), np.array([2.0, math.pi / 2]))
    assert np.allclose(g, [-1.0, 1.0])


def test_mapper_table_and_bad_names(tmp_path):
    with pytest.raises(ValueError, match="valid mappers: indolayout, ans, occant"):
        make_mapper("lidar")
    assert make_mapper("oracle").needs == ("local_map",)
    with pytest.raises(KeyError, match="add it to the env's sensors"):
        OracleMapper().predict({"rgb": np.zeros((8, 8, 3), np.uint8)})
    with pytest.raises(FileNotFoundError):
        make_mapper("indolayout", checkpoint=tmp_path / "missing.pt")


def test_oracle_is_one_hot():
    classes = np.random.default_rng(0).integers(0, 3, (128, 128))
    p = OracleMapper().predict({"local_map": classes.astype(np.uint8)})
    assert p.shape == (3, 128, 128) and np.array_equal(p.argmax(0), classes)
    assert np.array_equal(one_hot(classes).sum(0), np.ones((128, 128)))


def test_depth_mapper_sees_a_wall_ahead():
    """A fronto-parallel wall 2 m ahead (z-depth 2 everywhere above the horizon, floor
    below): occupied cells 2 m ahead, free floor before them from 1.25 m on (the 45 deg
    lower edge of the view meets the floor at the camera height)."""
    h = w = 128
    f = (w / 2) / math.tan(math.radians(45))
    v = np.arange(h)[:, None] + 0.5 - h / 2
    floor_depth = np.where(v > 0, 1.25 * f / np.maximum(v, 1e-6), np.inf)
    depth = np.minimum(floor_depth, 2.0).repeat(w, 1).astype(np.float32)
    p = DepthMapper().predict({"depth": depth[..., None]})
    classes = p.argmax(0)
    row_2m = 128 - int(2.0 / 0.025)
    assert (classes[row_2m - 1: row_2m + 1, 60:68] == 1).all()
    assert (classes[58:70, 62:66] == 2).all()    # floor 1.4-1.7 m ahead
    assert (classes[100:120, 62:66] == 0).all()  # nearer than 1.25 m: below the view


def test_learned_mapper_runs_on_a_plain_image(tmp_path):
    torch.manual_seed(0)
    for name in ("indolayout", "occant_rgbd"):
        path = save_checkpoint(tmp_path / f"{name}.pt", name, build_model(name))
        m = make_mapper(str(path))
        assert isinstance(m, LearnedMapper) and m.name == name
        obs = {"rgb": np.random.default_rng(0).integers(0, 255, (96, 96, 3), dtype=np.uint8),
               "depth": np.full((96, 96), 2.0, np.float32)}
        p = m.predict(obs)
        assert p.shape == (3, 128, 128) and p.dtype == np.float32
        assert np.allclose(p.sum(0), 1.0, atol=1e-3)
    with pytest.raises(ValueError, match="uint8"):
        m.predict({"rgb": np.zeros((96, 96, 3), np.float32), "depth": obs["depth"]})


class BlindMapper:
    """Predicts every cell unknown: the navigator can only steer by its collision marks."""

    name, needs = "blind", ()

    def predict(self, observation):
        out = np.zeros((3, 128, 128), np.float32)
        out[0] = 1.0
        return out


def test_the_mapper_drives_the_agent(walled_room):
    """Same episode (a wall between start and goal), two mappers: the oracle's obstacles
    change its plans and it walks round the wall; the blind mapper contributes no cell, so
    its plans run into the wall and only collisions steer it."""
    ep = _episode(walled_room, (4.0, 2.0), 0.0, (8.0, 2.0))
    oracle, blind = Navigator(OracleMapper()), Navigator(BlindMapper())
    info_o, _ = _play(walled_room, oracle, ep, max_steps=300)
    info_b, _ = _play(walled_room, blind, ep, max_steps=300)
    so, sb = oracle.state, blind.state
    assert so.mapper_cells > 0 and so.mapper_changed_plans > 0
    assert sb.mapper_cells == 0 and sb.mapper_changed_plans == 0 and sb.collision_cells > 0
    assert info_b["collisions"] > info_o["collisions"]
    assert not np.array_equal(so.visited, sb.visited)
