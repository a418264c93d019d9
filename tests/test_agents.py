"""The expert, datasets and imitation, in the real environments."""

import gymnasium as gym
import numpy as np
import pytest

import hjenv
from agents.evaluation import RandomPolicy, evaluate, run_episode
from agents.expert import HJExpert
from agents.imitation import behaviour_cloning, dagger
from agents.rollouts import FIELDS, collect, load_npz, save_npz
from hjenv.maps import builtin_maps
from planners import free_space_time

EASY = dict(grid_shape=(61, 61, 48), position_tol=0.1, heading_tol=0.5)


@pytest.mark.slow
@pytest.mark.parametrize(
    "env_id, scenario",
    [("HJCarFree-v0", "free"), ("HJCar-v0", "obstacles"), ("HJCarParallelParking-v0", "parallel_parking"), ("HJCarNarrowSpot-v0", "narrow_spot")],
)
def test_expert_reaches_the_goal_from_the_paper_starts(env_id, scenario):
    env = gym.make(env_id)
    expert = HJExpert(env)
    for start in builtin_maps()[scenario].starts.values():
        e = run_episode(env, expert, options={"start": start, "goal_index": 0})
        assert e.success and not e.collision
        # never slower than the solver's optimum by more than the step quantisation; in the
        # narrow spot every manoeuvre's cusp falls on a step, and near-ties between reversing
        # and turning in place (values 1 ms apart) decide which of them cost a step more: there
        # the expert's mean over 100 starts is 1.09 (benchmarks/bench_expert.py)
        assert e.ratio < (1.10 if scenario == "narrow_spot" else 1.05), (start, e.ratio)
        if scenario == "free":
            base = env.unwrapped
            assert e.time / free_space_time(base.car, np.array(start), base.goal.pose) < 1.03


@pytest.mark.slow
def test_expert_on_random_starts_never_collides():
    env = gym.make("HJCar-v0")
    stats, _ = evaluate(HJExpert(env), env, n_episodes=30, seed=500, progress=False)
    assert stats["success"] == 1.0 and stats["collision"] == 0.0
    assert stats["ratio_mean"] < 1.02


def test_the_expert_remembers_the_last_poses_of_each_episode_and_forgets_them_on_a_new_one():
    """The ring behind the loop rule: per row, the last RECENT_STEPS poses in order of arrival
    (the oldest overwritten), emptied where a row is not in the same episode."""
    from agents.expert import RECENT_STEPS, _remember

    recent, pushed = np.zeros((2, RECENT_STEPS, 3)), np.zeros(2, dtype=np.int64)
    for step in range(RECENT_STEPS + 4):
        poses = np.array([[step, 0.0, 0.0], [step, 1.0, 0.0]], dtype=float)
        # row 1 starts a new episode at step 10
        _remember(recent, pushed, poses, np.array([step > 0, step > 0 and step != 10]))
    assert pushed.tolist() == [RECENT_STEPS + 4, RECENT_STEPS + 4 - 10]
    assert sorted(recent[0, :, 0]) == list(range(4, RECENT_STEPS + 4))
    assert sorted(recent[1, : RECENT_STEPS + 4 - 10, 0]) == list(range(10, RECENT_STEPS + 4))


@pytest.mark.slow  # compiles the batched kernel and solves three goals: slow tier
def test_predict_batched_equals_single():
    env = gym.make("HJCar-v0", grid_shape=(61, 61, 48))  # three goals, one batch: small grids do
    expert = HJExpert(env)
    observations = np.stack([env.reset(seed=s)[0] for s in range(6)])
    single = np.stack([HJExpert(env).predict(o)[0] for o in observations])
    batched, _ = expert.predict(observations)
    np.testing.assert_array_equal(batched, single)


@pytest.mark.parametrize("env_id, shape", [("HJCar-v0", (61, 61, 48)), ("HJCarNarrowSpot-v0", (61, 57, 48))])
def test_numba_policy_far_from_the_goal_is_the_value_functions_safe_control(env_id, shape):
    """Two implementations of the lookahead minimiser: the expert's numba kernel and
    ValueFunction.safe_control (numpy), on random admissible poses of the obstacle course and of
    the narrow spot (on coarser grids than their own: the two must agree on any), each with a
    previous action and the pose it came from: the same control every time. The rules they
    share are exercised: a step back to where the car came from is left out while another is
    open, a step whose end leaves more than TRAP_MARGIN steps above its lookahead value
    (found here from the value function's public parts) is valued again, and beside obstacles
    the turning rates between the control set's are weighed (and taken)."""
    from planners import running_cost
    from planners.policy import expert_control
    from planners.value_function import TRAP_MARGIN

    env = gym.make(env_id, grid_shape=shape)
    base = env.unwrapped
    expert = HJExpert(env)
    vf = base.value_function(0)
    args = expert.policy_args(0)
    rng = np.random.default_rng(11)
    quarter = 0.25 * np.array(vf.grid.spacing)
    (x0, x1), (y0, y1) = vf.grid.xlim, vf.grid.ylim
    checked = reversed_cases = traps = avoided = between = 0
    while checked < 200:
        s = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-np.pi, np.pi)])
        if not vf.problem.admissible(*s) or free_space_time(vf.car, s, vf.goal.pose) < 0.4 or not np.isfinite(vf.time_to_go(*s)):
            continue
        previous = vf.car.control_set[rng.integers(8)] if rng.uniform() < 0.5 else None
        pv, pw = (0.0, 0.0) if previous is None else previous
        # the pose the car came from (the previous action, run backwards)
        recent = np.array([vf.car.flow(s, -previous, base.dt)]) if previous is not None else np.zeros((0, 3))
        ours = np.array(expert_control(*s, pv, pw, previous is not None, recent if len(recent) else np.zeros((1, 3)), len(recent), *args))
        theirs = vf.safe_control(s, base.dt, previous, expert.hysteresis, recent=recent)
        np.testing.assert_array_equal(ours, theirs, err_msg=str(s))
        controls = vf.step_controls(s, base.dt)  # beside obstacles also the turning rates between
        between += not any(np.array_equal(ours, c) for c in vf.car.control_set)
        rate = running_cost(controls)
        clear, ends = vf.step_clear(s, controls, base.dt)
        q = np.where(clear, vf.lookahead_values(*s, controls=controls), np.inf)
        if len(recent):
            gap = np.abs(ends - recent[0])
            gap[:, 2] = np.abs((gap[:, 2] + np.pi) % (2 * np.pi) - np.pi)
            back = np.all(gap <= quarter, axis=1)
            reversed_cases += bool(np.isfinite(q[back]).any() and np.isfinite(q[~back]).any())
        if np.isfinite(q).any():
            best = int(np.argmin(q))
            valued = base.dt * rate[best] + vf.onward_value(ends[best], base.dt)
            if valued > q[best] + TRAP_MARGIN * base.dt:
                traps += 1
                if previous is None:
                    # the trap's step is left for a step its lookahead ranks below the trap's
                    # value, unless each such step is a trap too
                    below = [c for c in np.flatnonzero(np.isfinite(q)) if c != best and q[c] < valued]
                    if not np.array_equal(ours, controls[best]):
                        avoided += 1
                    else:
                        assert all(base.dt * rate[c] + vf.onward_value(ends[c], base.dt) > q[c] + TRAP_MARGIN * base.dt
                                   for c in below), str(s)
        checked += 1
    assert reversed_cases > 0
    if env_id == "HJCarNarrowSpot-v0":
        assert traps > 0 and avoided > 0 and between > 0, (traps, avoided, between)


def test_the_batched_kernel_gives_each_row_its_own_control_however_its_rows_are_shared_out():
    """expert_controls shares a batch's rows out among its threads by what each cost the last
    time (the ``work`` it reads and rewrites): on an expert episode's poses in the narrow spot,
    from the open aisle to the hand-over next to the goal (rows whose costs differ eightfold),
    every row's control is expert_control's at that row alone, for one to three threads' worth
    of lanes and any prior costs, and each row's cost is written back."""
    from planners.policy import HAS_CYCLE_COUNTER, expert_control, expert_controls

    env = gym.make("HJCarNarrowSpot-v0", grid_shape=(61, 57, 48))
    expert = HJExpert(env)
    episode = run_episode(env, HJExpert(env), seed=2)
    assert episode.success
    rows = np.linspace(0, len(episode.states) - 2, 12).round().astype(int)
    states = np.ascontiguousarray(episode.states[rows])
    rng = np.random.default_rng(0)
    previous = np.ascontiguousarray(env.unwrapped.car.control_set[rng.integers(8, size=len(rows))], dtype=float)
    has_previous = rows > 0
    recent = np.zeros((len(rows), 1, 3))
    recent[:, 0] = episode.states[np.maximum(rows - 1, 0)]
    n_recent = has_previous.astype(np.int64)
    args = expert.policy_args(0)
    alone = np.array([expert_control(*states[q], previous[q, 0], previous[q, 1], has_previous[q], recent[q], n_recent[q], *args)
                      for q in range(len(rows))])
    batch_args = expert.batch_args((0,))
    goal_ids = np.zeros(len(rows), np.int64)
    for lanes, work in [(1, np.zeros(len(rows))), (2, np.zeros(len(rows))), (2, rng.uniform(0, 1e6, len(rows))),
                        (3, np.arange(len(rows), dtype=float))]:
        out = expert_controls(states, goal_ids, previous[:, 0], previous[:, 1], has_previous, recent, n_recent, work, lanes,
                              *batch_args)
        np.testing.assert_array_equal(out, alone, err_msg=f"{lanes} lanes")
        # each row's cycles where the processor's counter is read (x86), else 0
        assert (work > 0).all() if HAS_CYCLE_COUNTER else (work == 0).all(), work


def test_numba_policy_ends_the_step_in_the_goal_set_where_it_can():
    from planners.policy import expert_control

    env = gym.make("HJCarFree-v0")
    base = env.unwrapped
    expert = HJExpert(env)
    goal, car = base.goal, base.car
    rng = np.random.default_rng(5)
    for _ in range(100):
        # a pose one step short of the goal set: drive 0.01 back out of a pose inside it
        inside = goal.samples(shrink=0.5)[rng.integers(27)]
        s = car.flow(inside, (rng.choice([-1.0, 1.0]), rng.uniform(-1, 1)), -0.01)
        if goal.contains(*s):
            continue
        v, w = expert_control(*s, 0.0, 0.0, False, np.zeros((1, 3)), 0, *expert.policy_args(0))
        end = car.flow(s, (v, w), base.dt)
        assert goal.contains(*end), (s, (v, w), end)


def test_expert_works_in_vec_envs_with_evaluate_policy():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    vec = make_vec_env("HJCarFree-v0", n_envs=2, seed=0)
    rewards, lengths = evaluate_policy(HJExpert(vec), vec, n_eval_episodes=4, return_episode_rewards=True)
    # every episode ended on success: its return is minus its duration, with no collision penalty
    np.testing.assert_allclose(rewards, -0.02 * np.asarray(lengths), rtol=1e-5)
    assert max(lengths) < hjenv.MAX_EPISODE_STEPS


@pytest.mark.slow  # three episodes in the goal env's default grids: slow tier
def test_expert_in_the_goal_conditioned_env():
    env = gym.make("HJCarGoal-v0")
    expert = HJExpert(env)
    for seed in range(3):
        e = run_episode(env, expert, seed=seed)
        assert e.success and not e.collision


@pytest.mark.slow
def test_npz_round_trip(tmp_path):
    episodes = collect("HJCarFree-v0", 3, seed=0, progress=False)
    assert len(episodes.lengths) == 3 and episodes.terminations.sum() == 3
    np.testing.assert_allclose(episodes.rewards.sum(), -0.02 * episodes.lengths.sum())
    back = load_npz(save_npz(episodes, tmp_path / "ep.npz"))
    for k in (*FIELDS, "lengths"):
        np.testing.assert_array_equal(getattr(back, k), getattr(episodes, k))
    # the time-to-go falls by about dt per step along the expert's episodes
    ttg = episodes.time_to_go[episodes.observation_slices()[0]]
    assert abs((ttg[0] - ttg[-2]) / (len(ttg) - 2) - 0.02) < 0.004
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not an episodes file"):
        load_npz(tmp_path / "bad.npz")


def test_minari_dataset_round_trip():
    pytest.importorskip("minari")
    pytest.importorskip("jax")
    from agents.rollouts import to_minari

    episodes, dataset = to_minari("hjcar/HJCarFree/test-v0", "HJCarFree-v0", 3, seed=0, progress=False,
                                  author="A. Tester", author_email="tester@example.org")
    # one collection: the returned episodes are those in the dataset, and a fresh run agrees
    again = collect("HJCarFree-v0", 3, seed=0, progress=False)
    np.testing.assert_array_equal(again.actions, episodes.actions)
    assert dataset.total_episodes == 3 and dataset.total_steps == episodes.lengths.sum()
    assert dataset.spec.env_spec.id == "HJCarFree-v0"
    meta = dataset.storage.metadata
    assert meta["algorithm_name"].startswith("HJB expert") and meta["code_permalink"]
    assert "A. Tester" in str(meta["author"]) and "tester@example.org" in str(meta["author_email"])
    assert meta["ref_max_score"] > meta["ref_min_score"]  # the expert beats random play
    for e, obs_slice, start in zip(dataset.iterate_episodes(), episodes.observation_slices(), episodes.starts):
        np.testing.assert_array_equal(e.observations, episodes.observations[obs_slice])
        np.testing.assert_array_equal(e.actions, episodes.actions[start : start + len(e.actions)])


@pytest.mark.slow
def test_behaviour_cloning_beats_random_by_a_wide_margin():
    env = gym.make("HJCarFree-v0", **EASY)
    policy = behaviour_cloning("HJCarFree-v0", n_episodes=40, epochs=30, seed=0, env_kwargs=EASY)
    bc, _ = evaluate(policy, env, 50, seed=10000, progress=False)
    rnd, _ = evaluate(RandomPolicy(env.action_space), env, 50, seed=10000, progress=False)
    assert bc["success"] >= 0.25 and rnd["success"] <= 0.05, (bc, rnd)


def test_dagger_policy_is_sb3_loadable(tmp_path):
    from stable_baselines3.common.policies import ActorCriticPolicy

    policy = dagger("HJCarFree-v0", rounds=2, episodes_per_round=3, epochs=3, env_kwargs=EASY)
    policy.save(tmp_path / "dagger.zip")
    loaded = ActorCriticPolicy.load(tmp_path / "dagger.zip")
    obs = np.stack([gym.make("HJCarFree-v0", **EASY).reset(seed=s)[0] for s in range(4)])
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], policy.predict(obs, deterministic=True)[0], atol=1e-6)


def test_the_hand_over_searches_only_where_the_value_allows_a_clear_manoeuvre_and_finds_the_same():
    """The value function's bounds on the hand-over's search (``handover_floor``) leave out only
    manoeuvres it shows blocked: along the expert's own episodes in the parking slot, the search
    within them finds the target the plain search finds at every pose, and some poses are
    spared it."""
    from planners.policy import handover_floor, handover_target

    env = gym.make("HJCarParallelParking-v0", grid_shape=(81, 81, 48))
    expert = HJExpert(env)
    (u, grid, _, _, _, _, _, goal, targets, offsets, between, handover, _, _, _, dubins, *rule) = expert.policy_args(0)
    spared = found = 0
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            s = env.unwrapped.state.copy()
            plain, _, _ = handover_target(*s, goal, targets, offsets, between, handover, 0.0, dubins, *rule)
            floor = handover_floor(u, grid, *s, handover)
            bounded = handover_target(*s, goal, targets, offsets, between, handover, floor, dubins, *rule)[0] if floor >= 0 else -1
            assert bounded == plain, (s, floor)
            spared += floor < 0
            found += plain >= 0
            obs, _, terminated, truncated, _ = env.step(expert.predict(obs)[0])
            done = terminated or truncated
    assert spared > 0 and found > 0
