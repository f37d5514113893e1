"""Gymnasium and PettingZoo adapters over the built-in simulators (skipped without the packages)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from dribble import registry

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from dribble.adapters import (ANGLE_BOUND, RHO_BOUND, action_grids, make_simulator, observation,  # noqa: E402
                              observation_space)
from dribble.adapters.gym import ENV_ID, DribbleEnv  # noqa: E402

SIMULATORS = [n for n in registry.names("simulator") if registry.get("simulator", n).origin.startswith("dribble_plugins.")]


def warnings_of(fn, *args, **kwargs) -> list[str]:
    """What an API checker warns about (it warns through the warnings module)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    return [str(w.message) for w in caught]


@pytest.mark.parametrize("simulator", SIMULATORS)
@pytest.mark.parametrize("action_mode", ["multidiscrete", "discrete", "normalized"])
def test_gymnasium_env_checker_has_no_warnings(simulator, action_mode):
    assert warnings_of(check_env, DribbleEnv(simulator=simulator, action_mode=action_mode), skip_render_check=True) == []


def test_a_box_of_speeds_gets_only_the_advice_to_normalize():
    [advice] = warnings_of(check_env, DribbleEnv(action_mode="speeds"), skip_render_check=True)
    assert "symmetric and normalized space" in advice


def test_observations_are_float32_in_tight_bounds_and_always_inside_them():
    env = DribbleEnv(simulator_config={"noise": 0.15})
    space = env.observation_space
    assert space.dtype == np.float32 and space.low.dtype == np.float32 and space.high.dtype == np.float32
    # rho ends where the learners' state grid does (MODEL.md: rho 0:50:600), not at 20 m
    from dribble.runner import plugin_config

    grid = plugin_config("learner", {"name": "decentralized"})[1].state.rho
    assert RHO_BOUND == grid.max == 600.0
    np.testing.assert_array_equal(space.low, np.float32([0.0, -ANGLE_BOUND, -ANGLE_BOUND]))
    np.testing.assert_array_equal(space.high, np.float32([600.0, ANGLE_BOUND, ANGLE_BOUND]))
    obs, _ = env.reset(seed=0)
    policy = np.random.default_rng(0)
    seen = []
    for _ in range(5000):
        assert obs.dtype == np.float32 and space.contains(obs)
        seen.append(obs)
        obs, _, terminated, truncated, _ = env.step(policy.integers(0, 17, size=3))
        if terminated or truncated:
            obs, _ = env.reset()
    seen = np.array(seen)
    assert seen[:, 0].max() == RHO_BOUND  # reached (a random policy often loses the ball by metres)
    assert np.abs(seen[:, 1:]).max() > 90.0  # a lost ball's last angles, inside the bound all the same


def test_rescaled_observations_spread_rho_over_the_whole_range():
    env = gymnasium.wrappers.RescaleObservation(DribbleEnv(simulator_config={"noise": 0.15}),
                                                min_obs=np.float32(-1.0), max_obs=np.float32(1.0))
    assert env.observation_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert obs[0] == pytest.approx(2 * 250.0 / RHO_BOUND - 1, abs=0.01)  # the ball 250 mm ahead: -0.17, not -0.975
    policy = np.random.default_rng(1)
    for _ in range(2000):
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        obs, _, terminated, truncated, _ = env.step(policy.integers(0, 17, size=3))
        if terminated or truncated:
            obs, _ = env.reset()


def test_a_rho_past_the_bound_is_clipped_to_it():
    obs = observation(np.array([RHO_BOUND * 3, 10.0, -20.0]))
    assert obs.dtype == np.float32 and obs.tolist() == [RHO_BOUND, 10.0, -20.0]
    assert observation_space().contains(obs)


def test_the_joint_discrete_action_numbers_the_grids_as_the_centralized_learner():
    env = DribbleEnv(action_mode="discrete")
    assert env.action_space == gymnasium.spaces.Discrete(17 ** 3)
    multi = DribbleEnv(action_mode="multidiscrete")
    for joint in (0, 1, 17, 289, 4912, 2456):
        i = env.indices(joint)
        assert (i[0] * 17 + i[1]) * 17 + i[2] == joint
        np.testing.assert_array_equal(env.speeds(joint), multi.speeds(i))
    np.testing.assert_array_equal(env.speeds(4912), [100.0, 40.0, 40.0])
    small = DribbleEnv(action_mode="discrete", actions={"vx": {"n": 5}, "vy": {"n": 3}})
    assert small.action_space.n == 5 * 3 * 17 and small.indices(3 * 17 + 17 + 4) == (1, 1, 4)


def test_normalized_actions_map_minus_one_to_one_onto_each_speed_range():
    env = DribbleEnv(action_mode="normalized")
    assert env.action_space.dtype == np.float32
    assert env.action_space.low.tolist() == [-1.0] * 3 and env.action_space.high.tolist() == [1.0] * 3
    np.testing.assert_array_equal(env.speeds(np.array([-1.0, -1.0, -1.0])), [0.0, -40.0, -40.0])
    np.testing.assert_array_equal(env.speeds(np.array([1.0, 1.0, 1.0])), [100.0, 40.0, 40.0])
    np.testing.assert_allclose(env.speeds(np.array([0.0, 0.5, -2.0])), [50.0, 20.0, -40.0])  # clipped to [-1, 1]


def test_registered_id_makes_the_env():
    env = gymnasium.make(ENV_ID, simulator_config={"noise": 0.1}, actions={"vx": {"n": 5}})
    assert env.action_space.nvec.tolist() == [5, 17, 17]
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


@pytest.mark.parametrize("simulator", SIMULATORS)
def test_the_made_env_spec_has_the_simulators_time_limit(simulator):
    env = gymnasium.make(ENV_ID, simulator=simulator)
    assert env.spec.max_episode_steps == make_simulator(simulator).max_steps() == 5001  # the first step past 1000 s
    assert env.spec.max_episode_steps == env.unwrapped.max_episode_steps


def test_another_time_limit_is_the_spec_s_and_truncates_at_that_step():
    env = gymnasium.make(ENV_ID, simulator_config={"noise": 0.0, "time_limit": 1.0})
    assert env.spec.max_episode_steps == 6  # 6 * 0.2 s > 1 s; 5 * 0.2 s is not past it
    env.reset(seed=0)
    for step in range(1, 100):
        _, _, terminated, truncated, info = env.step(np.array([0, 8, 8]))
        if terminated or truncated:
            break
    assert (step, terminated, truncated, info["termination"]) == (6, False, True, "time_limit")
    assert gymnasium.make(ENV_ID, max_episode_steps=3).spec.max_episode_steps == 3  # make's own still wins


@pytest.mark.parametrize("dt, time_limit", [(0.2, 1.0), (0.3, 0.9), (0.25, 1.0), (0.2, 0.1), (0.2, 7.3)])
def test_max_steps_is_the_step_the_simulator_truncates_at(dt, time_limit):
    sim = make_simulator("kinematic", {"noise": 0.0, "dt": dt, "time_limit": time_limit})
    sim.reset(seed=0)
    for step in range(1, 200):
        _, _, terminated, truncated, _ = sim.step(np.array([0.0, 0.0, 0.0]))  # the ball stays in front
        if terminated or truncated:
            break
    assert (step, terminated, truncated) == (sim.max_steps(), False, True)


def test_an_episode_is_the_simulator_episode_with_the_summed_reward():
    env = DribbleEnv(simulator_config={"noise": 0.05})
    sim = make_simulator("kinematic", {"noise": 0.05})
    grids = action_grids()
    obs, _ = env.reset(seed=7)
    sim.np_random = np.random.default_rng(7)
    obs_sim, _ = sim.reset()
    np.testing.assert_array_equal(obs, observation(obs_sim))
    policy = np.random.default_rng(0)
    for _ in range(5000):
        action = policy.integers(0, 17, size=3)
        obs, reward, terminated, truncated, info = env.step(action)
        obs_sim, r, term_sim, trunc_sim, info_sim = sim.step(np.array([g[a] for g, a in zip(grids, action)]))
        np.testing.assert_array_equal(obs, observation(obs_sim))
        np.testing.assert_array_equal(info["rewards"], r)
        assert reward == r[0] + r[1] + r[2]
        assert (terminated, truncated, info["termination"]) == (term_sim, trunc_sim, info_sim["termination"])
        if terminated or truncated:
            break
    assert terminated or truncated


def test_box_actions_are_speeds_clipped_to_the_grids():
    env = DribbleEnv(action_mode="speeds")
    np.testing.assert_array_equal(env.action_space.low, [0.0, -40.0, -40.0])
    np.testing.assert_array_equal(env.speeds(np.array([150.0, -3.5, -90.0])), [100.0, -3.5, -40.0])


def test_time_limit_truncates_rather_than_terminates():
    env = DribbleEnv(simulator_config={"noise": 0.0, "time_limit": 1.0})
    env.reset(seed=0)
    hold = np.array([0, 8, 8])  # vx 0 (the walk engine's 1 mm/s), vy 0, vtheta 0: the ball stays in front
    for step in range(1, 100):
        _, _, terminated, truncated, info = env.step(hold)
        if terminated or truncated:
            break
    assert (step, terminated, truncated, info["termination"]) == (6, False, True, "time_limit")


def test_unseeded_reset_continues_the_stream():
    env = DribbleEnv(simulator_config={"noise": 0.15})
    first, _ = env.reset(seed=1)
    second, _ = env.reset()
    again, _ = env.reset(seed=1)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, second)


def test_bad_arguments_are_refused():
    from dribble.config import ConfigError

    with pytest.raises(ValueError, match="action_mode='joint': expected one of multidiscrete, discrete, speeds, "
                                         "normalized"):
        DribbleEnv(action_mode="joint")
    with pytest.raises(ConfigError, match="simulator.noise=-1"):
        DribbleEnv(simulator_config={"noise": -1})
    with pytest.raises(ValueError, match="render_mode='human': expected None or one of rgb_array"):
        DribbleEnv(render_mode="human")


# -- rendering --------------------------------------------------------------------------------

def test_rgb_array_frames_are_the_replays_drawing_of_each_state():
    env = DribbleEnv(render_mode="rgb_array", simulator_config={"noise": 0.1})
    assert "rgb_array" in env.metadata["render_modes"] and env.metadata["render_fps"] == 7.5  # steps per t_DP second
    assert DribbleEnv().render() is None
    with pytest.raises(RuntimeError, match="before reset"):
        env.render()
    env.reset(seed=0)
    policy = np.random.default_rng(2)
    for step in range(40):
        frame = env.render()
        assert frame.shape == (344, 880, 3) and frame.dtype == np.uint8
        figure = env.renderer.figure  # one figure for every frame, drawn in part: as if drawn in full
        figure.fig.canvas.draw()
        np.testing.assert_array_equal(frame, np.asarray(figure.fig.canvas.buffer_rgba())[:, :, :3])
        _, _, terminated, truncated, _ = env.step(policy.integers(0, 17, size=3))
        if terminated or truncated:
            break
    assert env.renderer.figure is figure and step > 3
    assert not np.array_equal(env.render(), frame)
    env.reset(seed=0)
    env.render()
    assert env.renderer.recorder.trajectory().steps == 0  # a reset starts the drawing anew


def test_gymnasium_checks_the_rendering_too():
    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    assert warnings_of(check_env, env.unwrapped) == []


def test_record_video_writes_an_episode(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gymnasium.make(ENV_ID, render_mode="rgb_array", simulator_config={"time_limit": 2.0}),
                      str(tmp_path / "videos"), episode_trigger=lambda episode: True, name_prefix="dribble")
    env.reset(seed=0)
    truncated = terminated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.array([0, 8, 8]))
    env.close()
    [video] = (tmp_path / "videos").glob("*.mp4")
    assert video.name == "dribble-episode-0.mp4" and video.stat().st_size > 0


# -- PettingZoo -------------------------------------------------------------------------------

@pytest.fixture
def pettingzoo():
    return pytest.importorskip("pettingzoo")


@pytest.mark.parametrize("simulator", SIMULATORS)
@pytest.mark.parametrize("action_mode", ["discrete", "speeds", "normalized"])
def test_pettingzoo_parallel_api(pettingzoo, simulator, action_mode):
    from pettingzoo.test import parallel_api_test

    from dribble.adapters.pettingzoo import DribbleParallelEnv

    env = DribbleParallelEnv(simulator=simulator, action_mode=action_mode)
    assert warnings_of(parallel_api_test, env, num_cycles=300) == []


def test_the_versioned_factory_makes_it_as_pettingzoo_makes_its_environments(pettingzoo):
    from pettingzoo.test import api_test, parallel_api_test

    from dribble.adapters import dribble_v0
    from dribble.adapters.pettingzoo import DribbleParallelEnv

    env = dribble_v0.parallel_env()
    assert isinstance(env, DribbleParallelEnv) and env.metadata["name"] == "dribble_v0"
    assert warnings_of(parallel_api_test, env, num_cycles=300) == []
    drawn = dribble_v0.parallel_env(render_mode="rgb_array", simulator_config={"noise": 0.1})
    assert warnings_of(parallel_api_test, drawn, num_cycles=20) == []
    drawn.reset(seed=0)
    assert drawn.render().shape == (344, 880, 3) and dribble_v0.parallel_env().render() is None
    # the AEC form, one agent at a time: PettingZoo only advises names like "player_0" (the paper's are x, y, theta)
    advice = set(warnings_of(api_test, dribble_v0.env(), num_cycles=100))
    assert advice <= {'We recommend agents to be named in the format <descriptor>_<number>, like "player_0"'}


def test_pettingzoo_continuous_actions_are_each_agents_speed(pettingzoo):
    from dribble.adapters.pettingzoo import DribbleParallelEnv

    normalized = DribbleParallelEnv(action_mode="normalized")
    assert normalized.action_space("x").shape == (1,) and normalized.action_space("x").dtype == np.float32
    assert [normalized.speed(a, np.array([-1.0])) for a in ("x", "y", "theta")] == [0.0, -40.0, -40.0]
    assert normalized.speed("x", np.array([0.5])) == 75.0
    speeds = DribbleParallelEnv(action_mode="speeds")
    assert speeds.action_space("theta").low.tolist() == [-40.0] and speeds.speed("y", np.array([55.0])) == 40.0
    with pytest.raises(ValueError, match="action_mode='multidiscrete': expected one of discrete, speeds, normalized"):
        DribbleParallelEnv(action_mode="multidiscrete")


def test_each_agent_gets_its_own_reward_until_all_are_done(pettingzoo):
    from dribble.adapters.pettingzoo import DribbleParallelEnv

    env = DribbleParallelEnv(simulator_config={"noise": 0.05})
    sim = make_simulator("kinematic", {"noise": 0.05})
    observations, _ = env.reset(seed=3)
    sim.np_random = np.random.default_rng(3)
    sim.reset()
    assert env.agents == ["x", "y", "theta"] and env.action_space("y").n == 17
    policy = np.random.default_rng(1)
    while env.agents:
        actions = {a: int(policy.integers(0, 17)) for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        speeds = [env.grids[a][actions[a]] for a in ("x", "y", "theta")]
        obs, r, terminated, truncated, _ = sim.step(np.array(speeds))
        assert rewards == {"x": r[0], "y": r[1], "theta": r[2]}
        np.testing.assert_array_equal(observations["theta"], observation(obs))
        assert set(terminations.values()) == {terminated} and set(truncations.values()) == {truncated}
    assert terminated or truncated


def test_pettingzoo_frames_are_the_gymnasium_envs(pettingzoo):
    from dribble.adapters.pettingzoo import DribbleParallelEnv

    parallel = DribbleParallelEnv(render_mode="rgb_array", simulator_config={"noise": 0.1})
    joint = DribbleEnv(render_mode="rgb_array", simulator_config={"noise": 0.1})
    assert parallel.metadata["render_modes"] == ["rgb_array"] and parallel.metadata["render_fps"] == 7.5
    parallel.reset(seed=4)
    joint.reset(seed=4)
    for action in ([16, 8, 8], [12, 10, 6], [16, 8, 8]):
        parallel.step(dict(zip(("x", "y", "theta"), action)))
        joint.step(np.array(action))
    np.testing.assert_array_equal(parallel.render(), joint.render())
    assert DribbleParallelEnv().render() is None
    with pytest.raises(ValueError, match="render_mode='human'"):
        DribbleParallelEnv(render_mode="human")


def test_the_action_grids_are_the_learners():
    from dribble import registry
    from dribble.config import ConfigError

    registry.load_plugins()
    for learner in ("decentralized", "centralized", "rl_flc"):  # each asked for its own grids
        grids = action_grids({"vx": {"n": 5}}, learner=learner)
        np.testing.assert_array_equal(grids[0], np.linspace(0.0, 100.0, 5))
        assert [len(g) for g in grids] == [5, 17, 17]
    with pytest.raises(ConfigError, match="learner='nosuch'|learner.name='nosuch'"):
        action_grids(learner="nosuch")


def test_a_learner_without_speed_grids_is_refused(monkeypatch):
    from dribble import registry
    from dribble.config import ConfigError

    registry.load_plugins()
    cls = registry.get("learner", "centralized").cls
    monkeypatch.setattr(cls, "action_grids", classmethod(lambda c, cfg: None))  # as the base Learner says
    with pytest.raises(ConfigError, match=r"^learner='centralized': expected a learner whose actions are speed grids"):
        action_grids(learner="centralized")
    assert len(action_grids()) == 3  # the decentralized learner still has its own
