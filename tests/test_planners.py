"""The solver against exact truth: Reeds-Shepp and Dubins lengths, identities, symmetries."""

import json
import zipfile

import numpy as np
import pytest

from conftest import GOAL, dubins_oracle, interior_starts, reeds_shepp_oracle, solid
import shapely

from planners import Car, Goal, Grid, Problem, ValueFunction, Workspace, free_space_path, free_space_time, solve
from planners.semi_lagrangian import BACKUP_STEPS
from planners.value_function import FORMAT_VERSION


# -- model ------------------------------------------------------------------------------------
def test_flow_is_the_exact_solution_of_the_equations_of_motion(car):
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(0)
    for v, w in car.control_set:
        s0 = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0, 6)])
        sol = solve_ivp(lambda t, s: car.velocity(s, (v, w)), (0, 0.7), s0, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(car.flow(s0, (v, w), 0.7), sol.y[:, -1], atol=1e-8)


def test_free_space_paths_end_at_the_goal_in_the_exact_time(car):
    rng = np.random.default_rng(1)
    for controls in ("box", "dubins"):
        c = Car(controls=controls)
        for _ in range(50):
            s = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0, 6)])
            rows = free_space_path(c, s, np.array(GOAL))
            end = s
            for v, w, t in rows:
                end = c.flow(end, (v, w), t)
            np.testing.assert_allclose(end[:2], GOAL[:2], atol=1e-9)
            assert abs(np.angle(np.exp(1j * (end[2] - GOAL[2])))) < 1e-9
            assert rows[:, 2].sum() == pytest.approx(free_space_time(c, s, np.array(GOAL)), abs=1e-12)


def test_free_space_time_matches_ompl_reeds_shepp_and_dubins(car):
    rng = np.random.default_rng(2)
    starts = np.stack([rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500), rng.uniform(-7, 7, 500)], -1)
    np.testing.assert_allclose(free_space_time(car, starts, np.array(GOAL)), reeds_shepp_oracle(car, starts, GOAL), atol=1e-9)
    dub = Car(controls="dubins")
    np.testing.assert_allclose(free_space_time(dub, starts, np.array(GOAL)), dubins_oracle(dub, starts, GOAL), atol=1e-9)


def test_free_space_time_matches_rsplan():
    rsplan = pytest.importorskip("rsplan")
    car = Car(d=0.0, footprint=((-0.04, -0.04), (0.04, -0.04), (0.04, 0.04), (-0.04, 0.04)))
    rng = np.random.default_rng(3)
    for _ in range(100):
        s = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3))
        ref = rsplan.path(s, GOAL, 1 / car.W, 0.0, 0.05, length_tolerance=0).total_length
        assert free_space_time(car, np.array(s), np.array(GOAL)) == pytest.approx(ref, abs=1e-9)


def test_rear_axle_identity_between_d_and_zero(car):
    """u_d(s) is u_0 at the rear-axle pose: the paper's d terms cancel."""
    rng = np.random.default_rng(4)
    s = np.stack([rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200), rng.uniform(0, 6, 200)], -1)
    car0 = Car(d=0.0, footprint=((-0.04, -0.04), (0.04, -0.04), (0.04, 0.04), (-0.04, 0.04)))
    rear = np.stack([*car.rear_axle(s[:, 0], s[:, 1], s[:, 2]), s[:, 2]], -1)
    goal_rear = np.array([*car.rear_axle(*GOAL), GOAL[2]])
    np.testing.assert_allclose(free_space_time(car, s, np.array(GOAL)), free_space_time(car0, rear, goal_rear), atol=1e-12)


# -- admissibility ----------------------------------------------------------------------------
COURSE = Workspace(
    obstacles=(
        ((0.1, -0.6), (0.2, -0.6), (0.2, 0.3), (0.1, 0.3)),
        ((-0.6, 0.1), (-0.1, 0.1), (-0.1, 0.2), (-0.6, 0.2)),
        ((0.5, -0.9), (0.9, -0.5), (0.6, -0.2), (0.55, -0.6), (0.3, -0.7)),  # not convex
    )
)


@pytest.mark.parametrize("footprint", [None, ((-0.07, -0.04), (0.07, -0.04), (0.07, 0.04), (0.0, 0.0), (-0.07, 0.04))])
def test_admissibility_mask_agrees_with_shapely_and_pymunk(footprint):
    from hjenv.physics import CollisionWorld

    car = Car(footprint=footprint)
    grid = Grid((81, 81, 48))
    mask = Problem(car, COURSE, Goal(-0.5, -0.5, 0.0)).admissible_mask(grid)
    rng = np.random.default_rng(5)
    n = 3000
    i, j, k = rng.integers(0, 81, n), rng.integers(0, 81, n), rng.integers(0, 48, n)
    x, y, th = grid.x[i], grid.y[j], grid.theta[k]
    direct = ~shapely.intersects(car.polygons_at(x, y, th), COURSE.obstacle_union)
    corners = car.footprint_at(x, y, th)
    direct &= (np.abs(corners) < 1.0).all(axis=(-1, -2))
    world = CollisionWorld(car, COURSE)
    physics = ~world.collides_many(np.stack([x, y, th], -1))
    assert 0.2 < mask[i, j, k].mean() < 0.9  # both kinds of node are sampled
    assert np.array_equal(mask[i, j, k], direct)
    assert np.array_equal(mask[i, j, k], physics)


def test_margin_grows_obstacles(car):
    grid = Grid((61, 61, 24))
    goal = Goal(-0.5, -0.5, 0.0)
    wide = Problem(car, Workspace(obstacles=COURSE.obstacles, margin=0.02), goal).admissible_mask(grid)
    assert Problem(car, COURSE, goal).admissible_mask(grid).sum() > wide.sum()


# -- solver against the oracle ---------------------------------------------------------------
def test_goal_line_is_exact_distance(free_vf):
    """u(x, y_f, theta_f) = |x - x_f|: drive straight in, forwards or backwards."""
    x = np.linspace(-0.5, 0.8, 27)
    u = free_vf.time_to_go(x, 0.5, 0.0)
    np.testing.assert_allclose(u, np.abs(x - 0.5), atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("bounds", [None, (-1.2, 1.2, -1.2, 1.2)])
def test_paper_scheme_goal_line_is_exact(car, bounds):
    """Also where the walls lie beyond the grid: then only the grid's outermost nodes hold the
    car in, as in the paper, and the goal's node must still be seeded."""
    grid = Grid((101, 101, 36))
    workspace = None if bounds is None else Workspace(bounds=bounds)
    vf = solve(car, grid, goal=GOAL, workspace=workspace, scheme="paper", quiet=True)
    x = vf.grid.x[(vf.grid.x > -0.5) & (vf.grid.x < 0.8)]
    near = np.abs(x - 0.5) <= 0.3
    u = vf.time_to_go(x, 0.5, 0.0)
    np.testing.assert_allclose(u[near], np.abs(x - 0.5)[near], atol=1e-6)
    # Farther out its numerical diffusion finds slightly shorter "paths" off the line.
    np.testing.assert_allclose(u, np.abs(x - 0.5), rtol=0.01)


def test_in_place_rotation_for_d_zero():
    """With d = 0 the centre can stay put: turning by dtheta takes dtheta / W."""
    car = Car(d=0.0, R=0.04, footprint=((-0.04, -0.04), (0.04, -0.04), (0.04, 0.04), (-0.04, 0.04)))
    vf = solve(car, Grid((81, 81, 72)), goal=(0.0, 0.0, 0.0), quiet=True)
    th = np.array([0.3, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(free_space_time(car, np.stack([0 * th, 0 * th, th], -1), np.zeros(3)), th / car.W, atol=1e-12)
    np.testing.assert_allclose(vf.time_to_go(0.0, 0.0, th), th / car.W, rtol=0.03)


def _relative_errors(vf, car, starts, oracle):
    ref = oracle(car, starts, GOAL)
    u = vf.time_to_go(*starts.T)
    assert np.isfinite(u).all()
    return (u - ref) / ref


def test_box_controls_match_reeds_shepp(free_vf, car):
    starts = interior_starts(np.random.default_rng(6), 300, car)
    rel = _relative_errors(free_vf, car, starts, reeds_shepp_oracle)
    assert abs(rel.mean()) < 0.008 and np.percentile(np.abs(rel), 95) < 0.02, (rel.mean(), np.percentile(rel, 95))


def test_reeds_shepp_controls_match_reeds_shepp():
    car = Car(controls="reeds_shepp")
    vf = solve(car, Grid((101, 101, 72)), goal=GOAL, quiet=True)
    starts = interior_starts(np.random.default_rng(7), 200, car)
    rel = _relative_errors(vf, car, starts, reeds_shepp_oracle)
    assert abs(rel.mean()) < 0.008 and np.percentile(np.abs(rel), 95) < 0.02


def test_dubins_controls_match_dubins_away_from_discontinuities():
    car = Car(controls="dubins")
    vf = solve(car, Grid((101, 101, 144)), goal=(0.3, 0.3, 0.0), quiet=True)
    rng = np.random.default_rng(8)
    goal = (0.3, 0.3, 0.0)
    starts = np.stack([rng.uniform(-0.3, 0.6, 1500), rng.uniform(-0.3, 0.6, 1500), rng.uniform(0, 2 * np.pi, 1500)], -1)
    ref = free_space_time(car, starts, np.array(goal))
    # Away from discontinuities: the exact time moves by at most 3x the displacement nearby.
    jitter = [free_space_time(car, starts + e, np.array(goal)) for e in np.diag([0.03, 0.03, 0.1])]
    smooth = np.all([np.abs(j - ref) < 0.1 for j in jitter], axis=0) & (ref > 0.3) & (ref < 1.2)
    assert smooth.sum() > 100
    np.testing.assert_allclose(dubins_oracle(car, starts[smooth], goal), ref[smooth], atol=1e-9)
    u = vf.time_to_go(*starts[smooth].T)
    reached = np.isfinite(u)
    # the strict interpolation leaves part of the Dubins problem unreached on this grid
    assert reached.mean() > 0.3
    rel = (u[reached] - ref[smooth][reached]) / ref[smooth][reached]
    assert np.median(np.abs(rel)) < 0.02, np.median(np.abs(rel))


@pytest.mark.slow
def test_error_decreases_under_refinement(car):
    starts = interior_starts(np.random.default_rng(9), 150, car)
    errors = []
    for shape in [(41, 41, 24), (61, 61, 36), (101, 101, 72)]:
        vf = solve(car, Grid(shape), goal=GOAL, quiet=True, seed_horizon=0.2)
        errors.append(np.abs(_relative_errors(vf, car, starts, reeds_shepp_oracle)).mean())
    assert errors[0] > errors[1] > errors[2], errors


def test_factoring_removes_most_of_the_schemes_own_error(car):
    """With exact values only within 0.1 s of the goal the scheme alone decides: interpolating
    u - u0 (u0 the free-space time) with short steps near the goal, against u itself."""
    grid = Grid((61, 61, 48))
    starts = interior_starts(np.random.default_rng(3), 150, car)
    exact = free_space_time(car, starts, np.array(GOAL))
    factored = solve(car, grid, goal=GOAL, quiet=True, seed_horizon=0.1)
    plain = solve(car, grid, goal=GOAL, quiet=True, seed_horizon=0.1, factor_horizon=0)
    assert factored.info.factored > 0 and plain.info.factored == 0
    errors = [np.mean(np.abs(vf.time_to_go(*starts.T) - exact) / exact) for vf in (factored, plain)]
    assert errors[0] < 0.01 < 0.05 < errors[1], errors
    # the factored nodes never fall below their free-space time, a proven lower bound
    X, Y, T = grid.nodes()
    u0 = free_space_time(car, np.stack([X, Y, T], -1).reshape(-1, 3), np.array(GOAL)).reshape(X.shape)
    near = np.isfinite(factored.values) & (u0 <= 0.6)
    assert np.all(factored.values[near] >= u0[near] - 1e-12)


@pytest.mark.slow
def test_goal_set_factoring_on_request_against_a_dense_sampling_of_the_set(car):
    """A goal set is factored only on request (``factor_horizon``): u0 is then the time to the
    nearest of the set's seeding poses. Truth: the free-space time to the nearest of 657 poses
    spread over the whole set (disc x heading interval), an upper bound within a hair of the
    exact minimum over the set."""
    goal = Goal(*GOAL, position_tol=0.05, heading_tol=0.25)
    grid = Grid((61, 61, 48))
    starts = interior_starts(np.random.default_rng(5), 150, car)
    r = np.array([0.0, 1 / 3, 2 / 3, 1.0]) * goal.position_tol
    a = 2 * np.pi * np.arange(24) / 24
    xy = [(goal.x, goal.y)] + [(goal.x + ri * np.cos(ai), goal.y + ri * np.sin(ai)) for ri in r[1:] for ai in a]
    targets = np.array([(px, py, goal.theta + h) for px, py in xy for h in np.linspace(-1, 1, 9) * goal.heading_tol])
    truth = free_space_time(car, starts[:, None, :], targets[None, :, :]).min(axis=1)
    factored = solve(car, grid, goal=goal, quiet=True, seed_horizon=0.1, factor_horizon=0.6)
    plain = solve(car, grid, goal=goal, quiet=True, seed_horizon=0.1)
    assert factored.info.factored > 0 and plain.info.factored == 0  # off by default for goal sets
    errors = [np.abs(vf.time_to_go(*starts.T) / truth - 1) for vf in (factored, plain)]
    assert errors[0].mean() < 0.5 * errors[1].mean(), [e.mean() for e in errors]
    assert errors[0].mean() < 0.01 and np.percentile(errors[0], 95) < 0.03, errors[0]


def test_paper_scheme_overestimates(car):
    vf = solve(car, Grid((61, 61, 48)), goal=GOAL, scheme="paper", quiet=True)
    starts = interior_starts(np.random.default_rng(10), 150, car)
    rel = _relative_errors(vf, car, starts, reeds_shepp_oracle)
    assert rel.mean() > 0.05  # the documented bias of the first-order scheme


def test_heading_reversal_identity_for_d_zero():
    """For d = 0, u(x, y, theta + pi; goal theta_f) = u(x, y, theta; goal theta_f + pi).

    (The paper states u(x, y, theta) = u(x, y, theta + pi); with the goal heading fixed that
    holds only approximately; the exact statement flips the goal's heading too.)
    """
    car = Car(d=0.0, footprint=((-0.04, -0.04), (0.04, -0.04), (0.04, 0.04), (-0.04, 0.04)))
    grid = Grid((61, 61, 48))
    # to 1e-9: the factored scheme's short steps converge geometrically, so two sweep orders
    # stopped at 1e-6 differ by ~1e-7
    a = solve(car, grid, goal=(0.0, 0.0, 0.0), quiet=True, tol=1e-9).values
    b = solve(car, grid, goal=(0.0, 0.0, np.pi), quiet=True, tol=1e-9).values
    finite = np.isfinite(a)
    # Where two free-space paths tie in length, the one the seeding checks can differ between the
    # mirrored problems, and a node seeded exactly in one is left to the scheme in the other.
    close = np.abs(np.roll(a, -24, axis=2)[finite] - b[finite])
    assert np.mean(close <= 1e-9) > 0.99 and close.max() < 1e-4


def test_mirror_symmetry(car):
    """Reflecting y about the goal line and negating theta leaves u unchanged."""
    grid = Grid((61, 61, 48))
    u = solve(car, grid, goal=(0.0, 0.0, 0.0), quiet=True).values
    mirrored = u[:, ::-1, :][:, :, (-np.arange(48)) % 48]
    finite = np.isfinite(u)
    assert np.array_equal(finite, np.isfinite(mirrored))
    np.testing.assert_allclose(u[finite], mirrored[finite], atol=1e-4)


@pytest.mark.parametrize("scheme", ["paper", "semi_lagrangian"])
def test_result_does_not_depend_on_thread_count(car, scheme):
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two threads")
    grid = Grid((51, 51, 36))
    one = solve(car, grid, goal=GOAL, scheme=scheme, threads=1, quiet=True, tol=1e-8)
    two = solve(car, grid, goal=GOAL, scheme=scheme, threads=2, quiet=True, tol=1e-8)
    finite = np.isfinite(one.values)
    assert np.array_equal(finite, np.isfinite(two.values))
    if scheme == "paper":
        # no two chunks of a phase are heading neighbours: the same updates in the same order
        assert np.array_equal(one.values, two.values)
    np.testing.assert_allclose(one.values[finite], two.values[finite], atol=1e-5)


@pytest.mark.parametrize("scene", ["post_and_bar", "narrow_spot"])
def test_solve_setup_is_the_same_to_the_bit_on_one_thread_and_on_two(car, scene):
    """The setup's parallel loops (the admissible mask, the seeded values, whose rows are dealt
    out to the threads in chunks, the steps checked beside walls, the free-space times and
    corrections of the factored nodes) work out each row or node alone: one thread and two give
    the same arrays, to the bit, on a point goal beside obstacles and on a map's goal set."""
    import numba

    from hjenv.maps import load_map
    from planners.car import running_cost
    from planners.hops import hop_values
    from planners.seeding import initial_values
    from planners.semi_lagrangian import SemiLagrangian
    from planners.solver import FACTOR_HORIZON, HOP_HORIZON, SEED_HORIZON

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two threads")
    if scene == "post_and_bar":
        bar = ((0.3, 0.59), (0.7, 0.59), (0.7, 0.61), (0.3, 0.61))
        post = ((0.36, 0.49), (0.38, 0.49), (0.38, 0.51), (0.36, 0.51))
        problem, grid = Problem(car, Workspace(obstacles=(post, bar)), Goal(*GOAL)), Grid((41, 41, 24))
    else:
        sc = load_map(scene)
        problem, grid = Problem(car, sc.workspace(), Goal(*sc.goals[0], 0.02, 0.1)), sc.grid((41, 39, 24))
    previous = numba.get_num_threads()
    arrays = []
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            mask = problem.admissible_mask(grid)
            state = SemiLagrangian(problem, grid, mask, running_cost(car.control_set, 0.0), 2.0, True, threads, 1e-6, 1e6, 1e3)
            initial_values(problem, grid, mask, *state.node_views(), FACTOR_HORIZON if problem.goal.is_point else SEED_HORIZON)
            hopped = hop_values(problem, grid, mask, state.u, HOP_HORIZON)
            factored = state.factor(problem, FACTOR_HORIZON if problem.goal.is_point else 0.0)
            arrays.append((mask, state.blocked, state.u, state.fixed, state.corr, state.u0, factored, hopped))
    finally:
        numba.set_num_threads(previous)
    one, two = arrays
    # steps blocked, nodes seeded, factored, lowered through the gateways
    assert one[1].any() and (one[2] < 1e3).any() and (scene != "post_and_bar" or one[6] > 0) and one[7] > 0
    for a, b in zip(one, two):
        assert np.array_equal(a, b, equal_nan=True)


@pytest.mark.slow
@pytest.mark.parametrize("scenario_name", ["free", "parallel_parking"])
def test_paper_scheme_values_do_not_depend_on_the_sweep_order(car, scenario_name, monkeypatch):
    """Every Gauss-Seidel order of the paper's monotone scheme, started from its large number,
    converges to the greatest solution below it. Checked against a plain order: all headings in
    one chunk (one thread), lines along y and along x in turn, the four (x, y) directions in turn.
    With the old switch to strict passes (what was still above 1000 became +inf mid-solve) the
    two orders disagree here."""
    import planners.paper_scheme as scheme_module
    from hjenv.maps import load_map

    scenario = load_map(scenario_name)
    grid, workspace = scenario.grid((61, 61, 48)), scenario.workspace()
    goal = scenario.goals[0]
    ours = solve(car, grid, goal=goal, workspace=workspace, scheme="paper", quiet=True, tol=1e-9)

    def plain_pass(grid, n, threads):
        outer, inner = ((-1, -1), (1, -1), (1, 1), (-1, 1))[n % 4]
        sk = 1 if (n // 4) % 2 == 0 else -1
        return sk, [np.array([[0, grid.shape[2], n % 2, outer, inner, 0]], dtype=np.int64)]

    monkeypatch.setattr(scheme_module, "paper_pass", plain_pass)
    plain = solve(car, grid, goal=goal, workspace=workspace, scheme="paper", quiet=True, tol=1e-9, max_iterations=5000)
    assert plain.info.converged
    finite = np.isfinite(ours.values)
    assert np.array_equal(finite, np.isfinite(plain.values))
    np.testing.assert_allclose(ours.values[finite], plain.values[finite], atol=1e-6)


@pytest.mark.parametrize("nt", [4, 7, 36, 200])
@pytest.mark.parametrize("threads", [1, 2, 3, 4, 16])
def test_paper_pass_chunks_cover_the_headings_and_no_two_of_a_phase_touch(nt, threads):
    from planners.paper_scheme import paper_pass

    grid = Grid((11, 11, nt))
    for n in range(4):
        sk, phases = paper_pass(grid, n, threads)
        chunks = np.concatenate(phases)
        headings = np.concatenate([np.arange(k0, k1) % nt for k0, k1, *_ in chunks])
        assert np.array_equal(np.sort(headings), np.arange(nt))
        assert np.array_equal(np.sort(chunks[:, 5]), np.arange(len(chunks)))
        for phase in phases:
            ends = {(k1 % nt, k0 % nt) for k0, k1, *_ in phase}
            # no chunk of a phase starts where another ends
            assert not any(end == start for end, _ in ends for _, start in ends), (nt, threads, phase)


def test_paper_scheme_chunks_for_more_threads_give_the_same_values(car, monkeypatch):
    import planners.paper_scheme as scheme_module

    grid = Grid((51, 51, 36))
    two = solve(car, grid, goal=GOAL, scheme="paper", quiet=True, tol=1e-9)
    chunked = scheme_module.paper_pass
    monkeypatch.setattr(scheme_module, "paper_pass", lambda grid, n, threads: chunked(grid, n, 8))
    eight = solve(car, grid, goal=GOAL, scheme="paper", quiet=True, tol=1e-9)
    assert len(np.concatenate(scheme_module.paper_pass(grid, 0, 2)[1])) == 16
    finite = np.isfinite(two.values)
    assert np.array_equal(finite, np.isfinite(eight.values))
    np.testing.assert_allclose(two.values[finite], eight.values[finite], atol=1e-6)


@pytest.mark.slow
def test_thin_stencil_resweeps_agree_and_leave_fewer_large_values(car, monkeypatch):
    """Re-sweeping the wall nodes that interpolate over their admissible corners is another
    Gauss-Seidel order of the same scheme: the same values almost everywhere, in fewer passes.
    Next to those nodes the values are not unique (what is still a mixture of the large number
    when the front settles becomes +inf), and the re-sweeps settle more of them as times."""
    import planners.semi_lagrangian as scheme_module
    from hjenv.maps import load_map

    scenario = load_map("parallel_parking")
    grid, workspace = scenario.grid((81, 81, 48)), scenario.workspace()
    resweep = solve(car, grid, goal=scenario.goals[0], workspace=workspace, quiet=True)
    thin = scheme_module.thin_stencil_nodes(
        ~Problem(car, workspace, resweep.goal).admissible_mask(grid).transpose(2, 0, 1),
        *scheme_module.feet(car, grid, scheme_module.step_times(car, grid, resweep.info.extra["tau_cells"])),
    )
    assert thin.sum() > 0  # the kerb and the parked cars give some, at the solver's own step
    monkeypatch.setattr(scheme_module, "THIN_REPEATS", 0)
    plain = solve(car, grid, goal=scenario.goals[0], workspace=workspace, quiet=True)
    finite = np.isfinite(plain.values) & np.isfinite(resweep.values)
    assert np.mean(np.abs(resweep.values[finite] - plain.values[finite]) <= 2e-3) > 0.99
    assert (resweep.values[finite] > 5).sum() <= (plain.values[finite] > 5).sum()
    assert resweep.info.iterations <= plain.info.iterations


def test_solve_records_convergence(free_vf):
    info = free_vf.info
    assert info.converged and info.iterations == len(info.residuals) and info.residuals[-1] < info.tol
    assert 5 <= info.iterations <= 200


def test_target_set_is_zero_inside_and_below_point_goal(car):
    grid = Grid((61, 61, 36))
    # the same monotone scheme for both (goal sets are not factored): a larger target, lower values
    point = solve(car, grid, goal=GOAL, quiet=True, factor_horizon=0)
    region = solve(car, grid, goal=Goal(*GOAL, position_tol=0.05, heading_tol=0.2), quiet=True)
    X, Y, T = grid.nodes()
    inside = region.goal.contains(X, Y, T)
    assert inside.sum() > 3 and np.all(region.values[inside] == 0)
    finite = np.isfinite(point.values)
    assert np.all(region.values[finite] <= point.values[finite] + 1e-9)


# -- value function ----------------------------------------------------------------------------
@pytest.mark.slow
def test_rollouts_reach_the_goal_near_the_optimal_time(free_vf, car):
    starts = interior_starts(np.random.default_rng(11), 12, car, min_time=0.5)
    ratios = []
    for s in starts:
        r = free_vf.rollout(s, dt=0.01)
        assert r.reached and not r.collided
        np.testing.assert_allclose(r.states[-1, :2], GOAL[:2], atol=1e-6)
        assert abs(np.sin(r.states[-1, 2] - GOAL[2])) < 1e-6 and np.cos(r.states[-1, 2] - GOAL[2]) > 0
        ratios.append(r.time / free_space_time(car, s, np.array(GOAL)))
        # the recorded path is the exact flow of the recorded controls
        np.testing.assert_allclose(car.flow(r.states[:-1], r.controls, np.diff(r.times)), r.states[1:], atol=1e-9)
    assert np.mean(ratios) < 1.045 and np.max(ratios) < 1.08, ratios


def test_sign_rule_control_agrees_with_lookahead_on_speed(free_vf):
    rng = np.random.default_rng(12)
    s = interior_starts(rng, 200, free_vf.car)
    a = free_vf.control(*s.T, method="lookahead")
    b = free_vf.control(*s.T, method="sign")
    assert (a[:, 0] == b[:, 0]).mean() > 0.85


def test_time_to_go_is_inf_when_inadmissible(car):
    vf = solve(car, Grid((41, 41, 24)), goal=GOAL, workspace=COURSE, quiet=True)
    assert vf.time_to_go(0.15, 0.0, 0.0) == np.inf  # inside the wall
    assert vf.time_to_go(0.995, 0.0, 0.0) == np.inf  # through the outer wall
    assert np.isfinite(vf.time_to_go(-0.5, -0.5, 0.0))


def test_save_load_round_trip(tmp_path, free_vf, car):
    path = free_vf.save(tmp_path / "vf.npz")
    for mmap in (True, False):
        vf = ValueFunction.load(path, mmap=mmap, car=car, grid=free_vf.grid)
        np.testing.assert_array_equal(vf.values, free_vf.values)
        assert vf.info.iterations == free_vf.info.iterations
    assert not list(tmp_path.glob("*.tmp"))


def test_load_rejects_other_parameters_newer_formats_and_damage(tmp_path, free_vf):
    path = free_vf.save(tmp_path / "vf.npz")
    with pytest.raises(ValueError, match="made for car"):
        ValueFunction.load(path, car=Car(W=3.0))
    meta = free_vf.metadata()
    meta["format_version"] = FORMAT_VERSION + 1
    newer = tmp_path / "newer.npz"
    np.savez(newer, values=free_vf.theta_major, meta=np.array(json.dumps(meta)))
    with pytest.raises(ValueError, match="format version"):
        ValueFunction.load(newer)
    broken = tmp_path / "broken.npz"
    broken.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(ValueError, match="value-function file"):
        ValueFunction.load(broken)


# -- bad input ---------------------------------------------------------------------------------
def test_bad_inputs_raise_value_errors_naming_the_value(car):
    grid = Grid((21, 21, 8))
    with pytest.raises(ValueError, match="inadmissible"):
        solve(car, grid, goal=(0.15, 0.0, 0.0), workspace=COURSE, quiet=True)
    with pytest.raises(ValueError, match="outside the grid"):
        solve(car, grid, goal=(1.5, 0.0, 0.0), quiet=True)
    with pytest.raises(ValueError, match="W must be > 0"):
        Car(W=0.0)
    with pytest.raises(ValueError, match="simple polygon"):
        Car(footprint=((0, 0), (1, 1), (1, 0), (0, 1)))
    with pytest.raises(ValueError, match="simple polygon"):
        Workspace(obstacles=(((0, 0), (1, 1), (1, 0), (0, 1)),))
    with pytest.raises(ValueError, match="GiB"):
        solve(car, Grid((4000, 4000, 1000)), quiet=True)
    with pytest.raises(ValueError, match="scheme"):
        solve(car, grid, scheme="weno", quiet=True)
    with pytest.raises(ValueError, match="goal must be"):
        solve(car, grid, goal=(0.0, 0.0), quiet=True)
    with pytest.raises(ValueError, match="finite"):
        solve(car, grid, goal=(np.nan, 0.0, 0.0), quiet=True)


def test_goal_contains_agrees_for_one_pose_and_for_arrays():
    goal = Goal(0.5, 0.5, 0.0, position_tol=0.02, heading_tol=0.1)
    rng = np.random.default_rng(13)
    poses = np.stack([rng.uniform(0.47, 0.53, 3000), rng.uniform(0.47, 0.53, 3000), rng.uniform(-7, 7, 3000)], -1)
    vector = goal.contains(*poses.T)
    single = np.array([goal.contains(float(x), float(y), float(t)) for x, y, t in poses])
    assert 0 < vector.mean() < 1 and np.array_equal(vector, single)


def test_kinks_count_reversals_between_driving_runs_only():
    from planners import Rollout

    v = [1, 1, 1, -1, 1, 1, 0, 0, -1, -1, -1, 1, 1, 1]  # a one-step jitter, a pivot, a real reversal
    controls = np.column_stack([v, np.zeros(len(v))]).astype(float)
    times = 0.01 * np.arange(len(v) + 1)
    r = Rollout(times=times, states=np.zeros((len(v) + 1, 3)), controls=controls, reached=True, collided=False)
    assert r.kinks == 2  # F F F | B B B | F F F: the jitter and the pivot are not kinks
    np.testing.assert_array_equal(r.kink_indices(), [8, 11])
    assert len(r.kink_indices(min_run=0.0)) == 4  # every sign change of v between driving steps


@pytest.mark.slow
def test_free_times_to_a_goal_set_equal_the_search_over_every_target(car):
    """The best-first search with triangle-inequality bounds gives what searching every target
    in order gives: the same time, target and Reeds-Shepp candidate where it is within the
    horizon, nothing beyond it."""
    from planners.reeds_shepp import reeds_shepp_search, relative_pose
    from planners.semi_lagrangian import free_times, goal_targets, target_distances

    grid = Grid((41, 41, 36))
    rng = np.random.default_rng(7)
    for goal in (Goal(0.5, 0.5, 0.0, 0.05, 0.25), Goal(0.2, -0.3, 2.0, 0.02, 0.1), Goal(0.0, 0.1, 0.0, 0.1, np.pi)):
        targets = goal_targets(goal)
        shape = (len(grid.theta), len(grid.x), len(grid.y))
        fixed = rng.random(shape) < 0.2  # left out (seeded nodes)
        u0, target, which = free_times(fixed, grid.x, grid.y, grid.theta, targets, target_distances(targets, car.W, car.d),
                                       car.W, car.d, 0.8)
        nodes = np.argwhere(np.isfinite(u0))
        beyond = np.argwhere(~np.isfinite(u0))
        assert len(nodes) > 1000 and len(beyond) > 1000
        picked = np.concatenate([nodes[rng.choice(len(nodes), 400, replace=False)], beyond[rng.choice(len(beyond), 200, replace=False)]])
        for k, i, j in picked:
            best = (np.inf, -1, -1)
            for q, pose in enumerate(targets):
                length, index = reeds_shepp_search(*relative_pose(grid.x[i], grid.y[j], grid.theta[k], *pose, car.W, car.d))[:2]
                if length / car.W < best[0]:
                    best = (length / car.W, q, index)
            if best[0] > 0.8 or fixed[k, i, j]:  # beyond the horizon or fixed: not computed
                best = (np.inf, -1, -1)
            assert (u0[k, i, j], target[k, i, j], which[k, i, j]) == best
        assert fixed[np.isfinite(u0)].sum() == 0


def _shapely_contact_time(problem, state, control, duration, contact):
    """The first time the footprint comes within ``contact`` of the obstacles, by shapely:
    dense samples bracket it, bisection pins it (``inf`` if the samples never come that close)."""
    car, obstacles = problem.car, problem.workspace.obstacle_union
    ts = np.linspace(0.0, duration, 4001)
    poses = car.flow(np.asarray(state, float), np.asarray(control, float), ts)
    gap = shapely.distance(car.polygons_at(*poses.T), obstacles) - contact
    if not (gap <= 0).any():
        return np.inf
    k = int(np.argmax(gap <= 0))
    lo, hi = ts[max(k - 1, 0)], ts[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        pose = car.flow(np.asarray(state, float), np.asarray(control, float), mid)
        if shapely.distance(car.polygons_at(*pose), obstacles) - contact <= 0:
            hi = mid
        else:
            lo = mid
    return hi


@pytest.mark.parametrize("control", [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 1.0), (-0.5, -1.0),
                                     (1.0, 1.2e-5), (-1.0, -2e-5)])  # the last two nearly straight arcs
def test_grazing_motions_touch_where_shapely_says_they_come_within_contact(control):
    """Motions that start a hair from an obstacle and run along it (where stepping by the
    clearance would take thousands of steps) against shapely's distance, bisected: contact
    between the first time within CONTACT and the first within CONTACT / 2, to a nanosecond,
    or none."""
    from planners.geometry import CONTACT

    car = Car()
    box = ((-0.6, 0.2), (0.6, 0.2), (0.6, 0.4), (-0.6, 0.4))
    problem = Problem(car, Workspace(obstacles=(box,)), Goal(-0.5, -0.5, 0.0))
    rng = np.random.default_rng(5)
    hits = 0
    for _ in range(16):
        theta = rng.uniform(-0.02, 0.02) + (np.pi if rng.uniform() < 0.5 else 0.0)
        gap = 10 ** rng.uniform(-5, -3)
        top = car.footprint_at(0.0, 0.0, theta)[:, 1].max()
        state = np.array([rng.uniform(-0.2, 0.2), 0.2 - gap - top, theta])
        assert problem.admissible(*state)
        ours = float(problem.first_contact(state, control, 0.3))
        truth = _shapely_contact_time(problem, state, control, 0.3, CONTACT)
        if np.isfinite(truth):
            hits += 1
            # within CONTACT there, and never within CONTACT / 2 before (the closed form gives
            # the first time within CONTACT itself, stepping by the clearance a time after it)
            half = _shapely_contact_time(problem, state, control, 0.3, CONTACT / 2)
            assert truth - 1e-9 <= ours <= half + 1e-9, (state, ours, truth, half)
        elif np.isfinite(ours):
            # between shapely's samples: then it is a real contact
            pose = car.flow(state, np.asarray(control, float), ours)
            assert shapely.distance(car.polygons_at(*pose), problem.workspace.obstacle_union) <= CONTACT * (1 + 1e-6)
    assert hits >= 3


def test_seeding_skips_only_the_targets_and_nodes_the_exact_test_would_reject():
    """seed_clear_paths bounds out targets and nodes beyond the horizon, and targets beyond the
    least clear time by the triangle inequality, before the exact test;
    against the plain search (every node, every target) on the parallel-parking slot's goal set:
    the same values and the same fixed nodes."""
    from numba import njit

    from hjenv.maps import load_map
    from planners.reeds_shepp import target_distances
    from planners.seeding import SET_RING, SET_SHRINK, free_path_time, seed_clear_paths

    @njit
    def plain(u, fixed, xg, yg, theta, targets, horizon, fixed_within, dubins, bounds, edges, footprint, radius, W, d, reach):
        for k in range(u.shape[0]):
            for i in range(u.shape[1]):
                for j in range(u.shape[2]):
                    if fixed[k, i, j]:
                        continue
                    best = np.inf
                    for q in range(targets.shape[0]):
                        t, clear = free_path_time(xg[i], yg[j], theta[k], targets[q, 0], targets[q, 1], targets[q, 2], dubins,
                                                  min(horizon, best), bounds, edges, footprint, radius, W, d, reach)
                        if clear and t < best:
                            best = t
                    if best < np.inf:
                        u[k, i, j] = min(u[k, i, j], best)
                        fixed[k, i, j] = best <= fixed_within

    sc = load_map("parallel_parking")
    goal = Goal(*sc.goals[0], position_tol=0.02, heading_tol=0.1)
    problem = Problem(Car(), sc.workspace(), goal)
    grid = sc.grid((61, 61, 48))
    mask = problem.admissible_mask(grid).transpose(2, 0, 1)
    args = problem.geometry.motion_args
    # the set's poses kept fixed within 0.2 s and seeded beyond as the solver does, and all fixed
    for targets, within in ((goal.samples(n_ring=SET_RING, shrink=SET_SHRINK), 0.2), (goal.samples(n_ring=SET_RING, shrink=SET_SHRINK), np.inf),
                            (goal.pose[None, :], np.inf)):
        targets = np.ascontiguousarray(targets)
        results = []
        for search in (seed_clear_paths, plain):
            u, fixed = np.where(mask, 1e6, np.inf), ~mask
            if search is plain:
                search(u, fixed, grid.x, grid.y, grid.theta, targets, 0.5, within, False, *args)
            else:
                between = target_distances(targets, problem.car.W, problem.car.d)
                search(u, fixed, grid.x, grid.y, grid.theta, targets, between, 0.5, within, False, *args)
            results.append((u, fixed))
        (u, fixed), (u_plain, fixed_plain) = results
        seeded = mask & (u < 1e6)
        assert seeded.sum() > 20 and (fixed & mask).sum() == (seeded & (u <= within)).sum()
        if within < np.inf:
            assert 0 < (fixed & mask).sum() < seeded.sum()
        np.testing.assert_array_equal(fixed, fixed_plain)
        np.testing.assert_array_equal(u, u_plain)


def test_length_bound_is_below_ompls_reeds_shepp_and_dubins_lengths():
    """The lower bound that prunes the searches (seeding, factoring, the expert) against OMPL's
    lengths at unit radius: never above them, at every scale, and well above the distance and
    the heading change where the end lies to the side (there most of a path's length goes)."""
    ob = pytest.importorskip("ompl.base")
    from planners.reeds_shepp import length_bound

    rng = np.random.default_rng(11)
    poses = np.concatenate([rng.uniform([-s, -s, -np.pi], [s, s, np.pi], (1500, 3)) for s in (0.05, 0.3, 1.0, 4.0)]
                           + [np.column_stack([rng.uniform(-0.01, 0.01, 300), rng.uniform(-1.5, 1.5, 300), rng.normal(0, 0.2, 300)])])
    for space in (ob.ReedsSheppStateSpace(1.0), ob.DubinsStateSpace(1.0)):
        a, b = space.allocState(), space.allocState()
        a.setXY(0.0, 0.0)
        a.setYaw(0.0)
        gaps = []
        for x, y, phi in poses:
            b.setXY(float(x), float(y))
            b.setYaw(float(phi))
            gaps.append(space.distance(a, b) - length_bound(x, y, phi))
        assert min(gaps) >= -1e-9, min(gaps)
    # sideways by 0.1: at least 2 sqrt(0.1) (up and back to the heading), not the distance 0.1
    assert length_bound(0.0, 0.1, 0.0) == pytest.approx(2 * np.sqrt(0.1))
    assert length_bound(0.0, 3.0, 0.0) == pytest.approx(4.0)  # beyond the turning radius: 3 + 1


def test_reeds_shepp_search_within_a_limit_is_the_least_candidate_below_it():
    """The limited search that spares seeding most of its formulas: the least candidate no longer
    than the limit (worked out one by one), ``inf`` where there is none."""
    from planners.reeds_shepp import N_CANDIDATES, reeds_shepp_candidate, reeds_shepp_ties

    rng = np.random.default_rng(3)
    poses = list(rng.uniform([-4, -4, -np.pi], [4, 4, np.pi], (300, 3))) + [(2.0, 0.0, 0.0), (0.0, 0.0, np.pi), (1.0, 1.0, np.pi / 2)]
    for x, y, phi in poses:
        lengths = sorted(L for ok, L, *_ in (reeds_shepp_candidate(x, y, phi, m) for m in range(N_CANDIDATES)) if ok)
        assert reeds_shepp_ties(x, y, phi, np.inf)[0] == lengths[0], (x, y, phi)
        for limit in (lengths[0] - 1e-6, lengths[0], 0.5 * (lengths[0] + lengths[1]), lengths[1], 2.0):
            within = [L for L in lengths if L <= limit] + [np.inf]
            assert reeds_shepp_ties(x, y, phi, limit)[0] == within[0], (x, y, phi, limit)


def test_reeds_shepp_ties_mark_every_candidate_as_short_as_the_shortest():
    """The tie bits that spare seeding's search over every candidate: each candidate within
    ``TIE`` of the shortest (worked out one by one) has its bit, the winner among them, on random
    poses and on symmetric ones, where mirror images tie."""
    from planners.reeds_shepp import N_CANDIDATES, TIE, reeds_shepp_candidate, reeds_shepp_search, reeds_shepp_ties

    rng = np.random.default_rng(5)
    poses = list(rng.uniform([-4, -4, -np.pi], [4, 4, np.pi], (300, 3)))
    poses += [(0.0, y, 0.0) for y in (0.5, 1.0, 2.0)] + [(x, 0.0, np.pi) for x in (-1.0, 0.0, 1.0)] + [(0.0, 0.0, np.pi)]
    several = 0
    for x, y, phi in poses:
        found = [reeds_shepp_candidate(x, y, phi, m) for m in range(N_CANDIDATES)]
        shortest = min(L for ok, L, *_ in found if ok)
        tying = {m for m, (ok, L, *_) in enumerate(found) if ok and L <= shortest + TIE}
        L, index, word, *segments, ties = reeds_shepp_ties(x, y, phi, np.inf)
        assert L == shortest == reeds_shepp_search(x, y, phi)[0] and index in tying, (x, y, phi)
        assert all((ties >> m) & 1 for m in tying), (x, y, phi, tying, bin(ties))
        several += len(tying) > 1
    assert several >= 5  # the symmetric poses tie


def test_collides_is_the_clearance_rule():
    """The probes' collision test against the clearance it spares (``clearance <= CONTACT``) on
    poses of the parallel-parking slot, many of them within a millimetre of an obstacle."""
    from hjenv.maps import load_map
    from planners.geometry import CONTACT, clearance, collides

    sc = load_map("parallel_parking")
    problem = Problem(Car(), sc.workspace(), Goal(*sc.goals[0]))
    args = problem.geometry.args
    rng = np.random.default_rng(2)
    poses = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi], (4000, 3))
    values = np.array([clearance(*p, *args) for p in poses])
    near = poses[np.abs(values) < 0.05]
    # those near an obstacle, and each shifted a millimetre either way
    nudged = [p + np.array([dx, 0.0, 0.0]) for p in near[:300] for dx in (-1e-3, 0.0, 1e-3)]
    checked = 0
    for p in list(poses) + nudged:
        assert collides(*p, *args) == (clearance(*p, *args) <= CONTACT), p
        checked += 1
    assert checked > 4000 and len(near) > 100


def test_nearly_straight_arcs_beside_walls_agree_with_shapely():
    """Arcs of turning rate 1e-5 to 1e-4 (radii of hundreds to thousands) from poses a hair
    from the narrow spot's walls and obstacles, over one step: a contact is reported where
    shapely finds the footprint within a few micrometres (its samples lie 10 um apart), and none
    where it finds it overlapping nowhere."""
    from hjenv.maps import load_map
    from planners.geometry import clearances

    sc = load_map("narrow_spot")
    car = Car()
    problem = Problem(car, sc.workspace(), Goal(*sc.goals[0]))
    bounds, edges, footprint, radius, W, d, reach = problem.geometry.motion_args
    things = solid(problem.workspace)
    rng = np.random.default_rng(8)
    n = 40000
    poses = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(0.0, 0.7, n), rng.uniform(-np.pi, np.pi, n)])
    near = clearances(*(np.ascontiguousarray(poses[:, q]) for q in range(3)), bounds, edges, footprint, radius)
    poses = poses[(near > 1e-5) & (near < 5e-4)][:60]
    assert len(poses) >= 30
    controls = [np.array([rng.choice([-1.0, 1.0]), rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-5, -4)]) for _ in poses]
    # and one the expert met: past the spot's wall 0.18 mm away, where the angles' lost digits
    # once reported a contact
    poses = np.vstack([poses, [-0.00325469730785064, 0.30746479896065276, 1.4612771902533446]])
    controls.append(np.array([1.0, 1.2298711157183387e-05]))
    hits = 0
    for s, control in zip(poses, controls):
        ours = float(problem.first_contact(s, control, 0.02))
        fine = car.flow(s, control, np.linspace(0.0, 0.02, 2001))
        gap = shapely.distance(car.polygons_at(*fine.T), things).min()
        if np.isfinite(ours):
            hits += 1
            assert gap <= 2e-5, (s, control, ours, gap)
        else:
            assert gap > 0.0, (s, control, gap)
    assert 0 < hits < len(poses) - 1


def _shortest_paths_states(car, start, goal, dt):
    """States every ``dt`` along each of the Reeds-Shepp paths that tie for the shortest."""
    from planners.reeds_shepp import N_CANDIDATES, RS_WORDS, reeds_shepp_candidate, relative_pose, segment_control

    found = [reeds_shepp_candidate(*relative_pose(*start, *goal, car.W, car.d), m) for m in range(N_CANDIDATES)]
    best = min(L for ok, L, *_ in found if ok)
    paths = []
    for ok, L, word, *segments in found:
        if not ok or L > best + 1e-9:
            continue
        s, states = np.asarray(start, float), [np.asarray(start, float)[None]]
        for letter, length in zip(RS_WORDS[word], segments):
            if letter == 0 or abs(length) < 1e-12:
                continue
            v, w, duration = segment_control(letter, length, car.W)
            seg = car.flow(s, (v, w), np.linspace(0.0, duration, max(2, int(np.ceil(duration / dt)) + 1))[1:])
            states.append(seg)
            s = seg[-1]
        paths.append(np.concatenate(states))
    return paths


def test_free_space_path_checks_in_the_parking_slot_agree_with_shapely():
    """The seeding's check of a free-space path (seven probes, then the exact check, each of the
    shortest paths where several tie) against shapely on those paths sampled every 0.4 ms of
    driving: clear where shapely keeps one of them 10 um off everything, blocked where shapely
    finds every one overlapping something."""
    from hjenv.maps import load_map
    from planners.seeding import free_path_time

    sc = load_map("parallel_parking")
    car = Car()
    goal = np.array(sc.goals[0])
    problem = Problem(car, sc.workspace(), Goal(*goal))
    things = solid(problem.workspace)
    rng = np.random.default_rng(4)
    clear = blocked = draws = 0
    while (clear < 15 or blocked < 15) and draws < 3000:
        draws += 1
        s = goal + rng.uniform([-0.4, -0.1, -1.0], [0.4, 0.3, 1.0])  # in the slot and the lane beside it
        if not problem.admissible(*s) or free_space_time(car, s, goal) > 0.6:
            continue
        _, ok = free_path_time(*s, *goal, False, 0.6, *problem.geometry.motion_args)
        gap = max(shapely.distance(car.polygons_at(*states.T), things).min() for states in _shortest_paths_states(car, s, goal, 4e-4))
        if gap > 1e-5:
            assert ok, (s, gap)
        if gap <= 0.0:
            assert not ok, (s, gap)
        clear += bool(ok)
        blocked += not ok
    assert clear >= 15 and blocked >= 15, (clear, blocked)


@pytest.mark.parametrize("scene", ["free", "obstacles"])
def test_paths_proven_clear_are_clear_all_along_by_shapely(scene):
    """``paths_clear`` proves a pose's free-space paths clear without following them (their rear
    axle stays in an ellipse about its ends, the footprint within ``reach`` of it): wherever it
    does, every shortest path, sampled every millisecond of driving, keeps shapely's footprint off
    the walls and the obstacles; and it proves some, but not all, of the paths that shapely
    finds clear (a bound, not the check)."""
    from hjenv.maps import load_map
    from planners.geometry import paths_clear

    sc = load_map(scene)
    car = Car()
    problem = Problem(car, sc.workspace(), Goal(*sc.goals[0]))
    bounds, edges, footprint, radius, W, d, reach = problem.geometry.motion_args
    x0, x1, y0, y1 = problem.workspace.bounds
    things = solid(problem.workspace)
    rng = np.random.default_rng(11)
    proven = clear_unproven = 0
    for _ in range(300):
        s, g = rng.uniform([x0, y0, -np.pi], [x1, y1, np.pi], (2, 3))
        g[:2] = s[:2] + rng.uniform(-0.3, 0.3, 2)
        if not (problem.admissible(*s) and problem.admissible(*g)):
            continue
        length = free_space_time(car, s, g)  # the rear axle's path length at unit speed
        rear_s, rear_g = (q[:2] - car.d * np.array([np.cos(q[2]), np.sin(q[2])]) for q in (s, g))
        ok = paths_clear(*rear_s, *rear_g, length + 1e-9, bounds, edges, reach)
        gap = min(shapely.distance(car.polygons_at(*states.T), things).min() for states in _shortest_paths_states(car, s, g, 1e-3))
        if ok:
            proven += 1
            assert gap > 0.0, (s, g, gap)
        elif gap > 0.0:
            clear_unproven += 1
    assert proven >= 8 and clear_unproven >= 8, (proven, clear_unproven)


def test_motions_near_many_edged_obstacles_touch_where_shapely_says():
    """Past ``NEAR_BITS`` edges the edges a motion can reach are kept in an array rather than the
    bits of an integer: a round post of 128 edges, against shapely's distance sampled along
    each motion every 0.1 ms."""
    from planners.geometry import CONTACT, NEAR_BITS

    car = Car()
    post = shapely.Point(0.0, 0.0).buffer(0.1, quad_segs=32)
    problem = Problem(car, Workspace(obstacles=(tuple(post.exterior.coords)[:-1],)), Goal(-0.8, -0.8, 0.0))
    assert problem.geometry.edges.shape[0] > NEAR_BITS
    rng = np.random.default_rng(2)
    hits = misses = 0
    for _ in range(160):
        s = np.array([*rng.uniform(-0.4, 0.4, 2), rng.uniform(-np.pi, np.pi)])
        if not problem.admissible(*s):
            continue
        control = np.array([rng.choice([-1.0, 1.0]), rng.choice([-1.0, 0.0, 1.0])])
        ours = float(problem.first_contact(s, control, 0.2))
        fine = car.flow(s, control, np.linspace(0.0, 0.2, 2001))
        gaps = shapely.distance(car.polygons_at(*fine.T), problem.workspace.obstacle_union)
        if np.isfinite(ours):
            hits += 1
            # shapely comes within 0.1 mm, and no sample lies within CONTACT before the contact found
            first = np.linspace(0.0, 0.2, 2001)[np.argmax(gaps <= CONTACT)] if (gaps <= CONTACT).any() else np.inf
            assert gaps.min() <= 1e-4 and ours <= first + 1e-9, (s, control, ours, first)
        else:
            misses += 1
            assert gaps.min() > 0.0, (s, control, gaps.min())
    assert hits >= 8 and misses >= 8, (hits, misses)


def _placed(body, poses):
    """The body-frame polygon ``body`` placed at each pose ``(x, y, theta)``."""
    b = np.asarray(body.exterior.coords)
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    return shapely.polygons(np.stack([poses[:, :1] + c * b[:, 0] - s * b[:, 1], poses[:, 1:2] + s * b[:, 0] + c * b[:, 1]], axis=-1))


def _dense_min_distance(problem, state, control, t0, t1, n=200, body=None):
    """shapely's least distance from the footprint (or ``body``, in the body frame) to the
    obstacles over ``n`` poses of the motion between times ``t0`` and ``t1``."""
    ts = np.linspace(t0, t1, n)
    poses = problem.car.flow(np.broadcast_to(state, (n, 3)), np.broadcast_to(control, (n, 2)), ts)
    return shapely.distance(_placed(body if body is not None else problem.car.polygon, poses), problem.workspace.obstacle_union).min()


def _shrunk_to_clear(problem, state, margin, limit):
    """The footprint shrunk (a mitred inward buffer) by the least amount, found by bisection to
    ``margin / 8``, that keeps it ``margin`` clear of the obstacles at ``state``, and then by
    ``1.25 margin`` more (the kernel's margin, and what the two bisections may differ by);
    ``None`` where shrinking by ``limit`` does not clear it."""
    body = problem.car.polygon

    def clear(delta):
        small = body.buffer(-delta, join_style="mitre")
        return shapely.distance(_placed(small, state[None, :])[0], problem.workspace.obstacle_union) > margin

    lo, hi = 0.0, limit
    if not clear(hi):
        return None
    while hi - lo > margin / 8:
        lo, hi = (lo, (lo + hi) / 2) if clear((lo + hi) / 2) else ((lo + hi) / 2, hi)
    return body.buffer(-(hi + 1.25 * margin), join_style="mitre")


def test_each_control_steps_two_cells_of_the_rear_axle_or_the_heading():
    """step_times: driving, the rear axle moves tau_cells cells of the finer of x and y (or the
    heading that many heading cells, where that is more); turning in place, the heading moves
    tau_cells heading cells and the rear axle stays put."""
    from planners.semi_lagrangian import step_times

    car = Car()
    for grid in (Grid((101, 101, 72)), Grid((121, 114, 96), (-0.25, 0.25), (-0.2, 0.25)), Grid((41, 41, 96))):
        dx, dy, dt = grid.spacing
        times = step_times(car, grid, 2.0)
        start = np.array([0.0, 0.0, 0.3])
        for (v, w), t in zip(car.control_set, times):
            path = car.flow(start, (v, w), np.linspace(0.0, t, 2001))
            rx, ry = car.rear_axle(*path.T)
            axle = np.hypot(np.diff(rx), np.diff(ry)).sum()  # the rear axle's path length
            end = path[-1]
            turn = abs(end[2] - start[2])
            assert max(axle / min(dx, dy), turn / dt) == pytest.approx(2.0, rel=1e-6), (v, w, grid.shape)
            if v == 0:
                assert axle == pytest.approx(0.0, abs=1e-12) and turn == pytest.approx(2 * dt, rel=1e-9)


@pytest.mark.parametrize("footprint", [Car().vertices, [(0.0, -0.05), (0.08, -0.02), (0.06, 0.04), (-0.05, 0.05), (-0.07, -0.03)]])
def test_the_shrunk_footprint_is_shapelys_mitred_inward_buffer(footprint):
    """``inward_offsets``: the footprint shrunk by delta (each edge moved in by delta) is the
    polygon shapely's mitred buffer by -delta gives, for a rectangle and an irregular convex
    pentagon given clockwise."""
    from planners.geometry import inward_offsets

    fp = np.asarray(footprint, dtype=float)
    if len(fp) == 5:
        fp = fp[::-1]  # clockwise: the offsets must still point inwards
    for delta in (1e-4, 3e-3, 0.01):
        small = shapely.Polygon(fp + delta * inward_offsets(fp))
        expected = shapely.Polygon(fp).buffer(-delta, join_style="mitre")
        assert small.symmetric_difference(expected).area < 1e-12, delta
        assert shapely.Polygon(fp).exterior.distance(small.exterior) == pytest.approx(delta, rel=1e-9)


def test_steps_beside_obstacles_are_blocked_where_shapely_sees_them_collide():
    """The scheme's steps next to obstacles (``semi_lagrangian.wall_steps``) against shapely on
    200 poses of each motion from 150 nodes, for every column (each control's step and its multiples,
    and the half and quarter steps of factored nodes): from an admissible node a step is
    blocked if and only if it collides; from a ghost (an inadmissible node sharing a cell with
    an admissible one), a step counts if and only if the footprint, shrunk (shapely's mitred
    inward buffer) by the least amount that clears the obstacles at the ghost, stays clear all
    along it."""
    from planners.car import running_cost
    from planners.semi_lagrangian import GHOST_MARGIN, SemiLagrangian, ghost_shrink_limit

    car = Car()
    post = ((0.36, 0.49), (0.38, 0.49), (0.38, 0.51), (0.36, 0.51))
    bar = ((0.3, 0.59), (0.7, 0.59), (0.7, 0.61), (0.3, 0.61))
    problem = Problem(car, Workspace(obstacles=(post, bar)), Goal(0.5, 0.5, 0.0))
    grid = Grid((41, 41, 24), (0.1, 0.9), (0.2, 0.9))  # the walls far outside it
    mask = problem.admissible_mask(grid)
    scheme = SemiLagrangian(problem, grid, mask, running_cost(car.control_set, 0.0), 2.0, True, 1, 1e-6, 1e6, 1e3, BACKUP_STEPS)
    scheme.factor(problem, np.inf)  # every node factored: the short steps checked too
    limit = ghost_shrink_limit(grid, car)
    assert limit == pytest.approx(0.5 * np.hypot(*grid.spacing[:2]))  # half a cell's diagonal
    inadmissible = ~mask.transpose(2, 0, 1)
    n_controls = len(car.control_set)
    assert scheme.durations.shape == ((BACKUP_STEPS + 2) * n_controls,)  # steps of 1 to BACKUP_STEPS, 1/2 and 1/4
    # the grid's cell size bounds how far a corner moves between shapely's poses: 0.3 mm
    tol = 3e-4
    nodes = np.argwhere(scheme.walls >= 0)
    rng = np.random.default_rng(0)
    seen = {"blocked": 0, "clear": 0, "ghost blocked": 0, "ghost clear": 0}
    for q in rng.permutation(len(nodes))[:150]:
        k, i, j = nodes[q]
        state = np.array([grid.x[i], grid.y[j], grid.theta[k]])
        ghost = inadmissible[k, i, j]
        # a ghost none of whose steps counts stays an obstacle node
        assert scheme.ghost[k, i, j] == (ghost and not scheme.blocked[scheme.walls[k, i, j], :-1].all())
        for c in range(len(scheme.durations)):
            control, t = car.control_set[c % n_controls], scheme.durations[c]
            blocked = scheme.blocked[scheme.walls[k, i, j], c]
            if ghost:
                if c == 0:
                    small = _shrunk_to_clear(problem, state, GHOST_MARGIN, limit)
                if small is None:  # too deep for the shrunk car: every step blocked
                    assert blocked, (state, control, t)
                    seen["ghost blocked"] += 1
                    continue
                least = _dense_min_distance(problem, state, control, 0.0, t, body=small)
                if blocked:
                    assert least <= tol, (state, control, t, least)
                else:
                    assert least > 0, (state, control, t)
                seen["ghost blocked" if blocked else "ghost clear"] += 1
                continue
            end = car.flow(state, control, t)
            if not (grid.xlim[0] <= end[0] <= grid.xlim[1] and grid.ylim[0] <= end[1] <= grid.ylim[1]):
                continue  # leaves the grid: the scheme never takes it
            least = _dense_min_distance(problem, state, control, 0.0, t)
            if blocked:
                assert least <= tol, (state, control, t, least)
            else:
                assert least > 0, (state, control, t)
            seen["blocked" if blocked else "clear"] += 1
    assert min(seen.values()) >= 20, seen


@pytest.mark.parametrize("controls", ["box", "box_fine"])
def test_a_pass_along_rows_gives_the_node_by_node_pass_bit_for_bit(controls):
    """``semi_lagrangian_sweep`` takes each control's values along a row at once and the nodes
    with factor rows, ghosts or no whole stencil one by one; against the plain Gauss-Seidel pass
    (``_semi_lagrangian_node`` at every node in the same order) beside a post and a bar, with a
    factored point goal, blocked steps and ghosts, over every pass of a solve in both sweep
    orders: the same values, bit for bit, pass after pass, and the nodes it marks as moved are
    those that fell by more than the tolerance. With the finer control set the steps' flags do
    not fit the bits, and every node with checked steps goes node by node."""
    from numba import njit

    from planners.car import running_cost
    from planners.seeding import initial_values
    from planners.semi_lagrangian import SemiLagrangian, _semi_lagrangian_node, semi_lagrangian_sweep, sweep_orders

    @njit
    def plain(u, fixed, cost, n_base, rows, corr, u0, walls, blocked, limit, oi, oj, ok, wx, wy, wt, si, sj, sk):
        nt, nx, ny = u.shape
        for kk in range(nt):
            k = kk if sk > 0 else nt - 1 - kk
            for ii in range(nx):
                i = ii if si[k] > 0 else nx - 1 - ii
                for jj in range(ny):
                    j = jj if sj[k] > 0 else ny - 1 - jj
                    if not fixed[k, i, j]:
                        u[k, i, j] = _semi_lagrangian_node(u, fixed, cost, n_base, rows, corr, u0, walls, blocked, limit,
                                                           oi, oj, ok, wx, wy, wt, k, i, j)

    car = Car(controls=controls)
    post = ((0.36, 0.49), (0.38, 0.49), (0.38, 0.51), (0.36, 0.51))
    bar = ((0.3, 0.59), (0.7, 0.59), (0.7, 0.61), (0.3, 0.61))
    problem = Problem(car, Workspace(obstacles=(post, bar)), Goal(0.5, 0.5, 0.0))
    grid = Grid((41, 37, 24), (0.1, 0.9), (0.2, 0.9))
    mask = problem.admissible_mask(grid)
    scheme = SemiLagrangian(problem, grid, mask, running_cost(car.control_set, 0.0), 2.0, True, 1, 1e-6, 1e6, 1e3, BACKUP_STEPS)
    initial_values(problem, grid, mask, *scheme.node_views(), 0.2)
    scheme.factor(problem, 0.4)
    scheme.start()
    bits = scheme.bits
    assert (scheme.rows >= 0).sum() > 1000 and (scheme.walls >= 0).sum() > 1000 and scheme.ghost.sum() > 100
    flagged = (bits & ~np.uint64(1 << 63)).astype(bool)
    if scheme.n_base <= 63:
        assert flagged[scheme.rows < 0].sum() > 1000  # blocked steps masked along the rows
    else:
        assert not flagged.any() and (bits[scheme.walls >= 0] >> np.uint64(63)).all()  # node by node
    args = (scheme.fixed, scheme.cost, scheme.n_base, scheme.rows, scheme.corr, scheme.u0, scheme.walls, scheme.blocked, 1e3,
            *scheme.tables)
    assert scheme.in_row[1].sum() > 0  # controls whose feet read their own row, taken node by node
    u = scheme.u.copy()
    for n in range(24):
        order = sweep_orders(grid, n)
        expected = u.copy()
        plain(expected, *args, *order)
        before = u.copy()
        moved = np.zeros(u.shape, bool)
        semi_lagrangian_sweep(u, *args, *scheme.in_row, bits, *order, 1, moved, 1e-6)
        np.testing.assert_array_equal(u, expected)
        np.testing.assert_array_equal(moved, before - u > 1e-6)  # what the solve re-sweeps once few
    assert (u < 1e3).sum() > 0.5 * (~scheme.fixed).sum()  # the front has passed most nodes


def test_self_weight_is_the_nodes_weight_in_its_stencil():
    """``_self_weight`` against the interpolation of an indicator of the node (1 there, 0
    elsewhere) by the scheme's own trilinear stencil, on feet all round it: at grid edges,
    across theta's period and with fractions of zero (one corner along that axis)."""
    from planners.semi_lagrangian import _foot_cell, _self_weight, _stencil_value

    rng = np.random.default_rng(4)
    nt, nx, ny = 6, 5, 5
    hits = misses = 0
    for _ in range(2000):
        k, i, j = rng.integers(nt), rng.integers(nx), rng.integers(ny)
        offsets = [np.full((nt, 1), rng.integers(-2, 1)) for _ in range(3)]  # per heading slice and control
        fractions = [np.full((nt, 1), rng.choice([0.0, rng.uniform()])) for _ in range(3)]
        inside, a0, a1, b0, b1, t0, t1, fx, fy, ft = _foot_cell(i, j, k, 0, *offsets, *fractions, nx, ny, nt)
        if not inside:
            continue
        indicator = np.zeros((nt, nx, ny))
        indicator[k, i, j] = 1.0
        expected = _stencil_value(indicator, 0.0, a0, a1, b0, b1, t0, t1, fx, fy, ft)
        assert _self_weight(i, j, k, a0, a1, b0, b1, t0, t1, fx, fy, ft) == pytest.approx(expected, abs=1e-15)
        hits += expected > 0
        misses += expected == 0
    assert hits > 100 and misses > 100  # feet whose cell has the node as a corner, and others


def test_a_raised_node_next_to_the_goal_falls_back_in_one_update():
    """Beside the post and bar the free path from the goal's neighbourhood is blocked, so the
    nodes there are factored and take short steps whose feet lie within a cell of the node: the
    node is a corner of its own stencil. Their update is that step's fixed point (what repeated
    updates converge to at a rate of the node's own weight per pass), so a converged node raised
    by 0.1 falls back to its value in one update, given its neighbours."""
    from planners.car import running_cost
    from planners.seeding import initial_values
    from planners.semi_lagrangian import SemiLagrangian, _semi_lagrangian_node

    car = Car()
    post = ((0.36, 0.49), (0.38, 0.49), (0.38, 0.51), (0.36, 0.51))
    bar = ((0.3, 0.59), (0.7, 0.59), (0.7, 0.61), (0.3, 0.61))
    problem = Problem(car, Workspace(obstacles=(post, bar)), Goal(0.5, 0.5, 0.0))
    grid = Grid((41, 37, 24), (0.1, 0.9), (0.2, 0.9))
    vf = solve(car, grid, goal=problem.goal, workspace=problem.workspace, quiet=True, tol=1e-10, seed_horizon=0.5, factor_horizon=0.6)
    # the scheme's tables and flags for this problem, with the converged values in
    mask = problem.admissible_mask(grid)
    scheme = SemiLagrangian(problem, grid, mask, running_cost(car.control_set, 0.0), 2.0, True, 1, 1e-10, 1e6, 1e3, BACKUP_STEPS)
    initial_values(problem, grid, mask, *scheme.node_views(), 0.5)
    scheme.factor(problem, 0.6)
    u = np.where(np.isfinite(vf.theta_major), vf.theta_major, scheme.u)
    nodes = np.argwhere((scheme.rows >= 0) & (u < 1e3) & (scheme.walls < 0))
    assert len(nodes) > 500
    args = (scheme.fixed, scheme.cost, scheme.n_base, scheme.rows, scheme.corr, scheme.u0, scheme.walls, scheme.blocked, 1e3,
            *scheme.tables)
    restored = []
    for k, i, j in nodes:
        value = u[k, i, j]
        u[k, i, j] = value + 0.1
        restored.append(_semi_lagrangian_node(u, *args, k, i, j) - value)
        u[k, i, j] = value
    restored = np.array(restored)
    assert np.abs(restored).max() < 1e-8, np.abs(restored).max()


def test_entry_time_is_where_the_motion_first_enters_the_goal_set(car):
    """Against the motion sampled every 10 µs (``Car.flow``, ``Goal.contains``): the entry time is
    that of the first pose in the set, to within the sampling, and its pose lies in the set."""
    from planners.seeding import entry_time

    goal = Goal(0.5, 0.5, 0.3, position_tol=0.02, heading_tol=0.1)
    rng = np.random.default_rng(4)
    ts = np.arange(0.0, 0.2, 1e-5)
    found = 0
    for _ in range(150):
        start = np.array([0.5 + rng.uniform(-0.08, 0.08), 0.5 + rng.uniform(-0.08, 0.08), 0.3 + rng.uniform(-0.8, 0.8)])
        for v, w in car.control_set:
            poses = car.flow(start, (v, w), ts)
            inside = goal.contains(poses[:, 0], poses[:, 1], poses[:, 2])
            t = entry_time(*start, v, w, goal.row, 0.2, car.W, car.d)
            if inside.any():
                found += 1
                assert ts[np.argmax(inside)] - 1e-5 <= t <= ts[np.argmax(inside)]
            if t < np.inf:
                assert goal.contains(*(float(a) for a in car.flow(start, (v, w), t)))
            else:
                assert not inside.any()
    assert found > 30


def test_values_next_to_a_goal_set_are_below_two_independent_bounds(car):
    """Where seeding fixes a goal set's values (within 0.2 s of it, the parking slot), each is
    at most the quickest of two collision-free paths worked out independently: a control held
    until the pose is in the set (sampled every 0.1 ms, checked by ``motion_clear``), and the
    free-space path to the nearest of 6,720 poses filling the set (checked by ``rows_clear``; the
    27 poses alone were up to 0.04 s, twice the time, above it next to the pocket's goal); and
    at least the time the centre needs to reach the set's disc at its greatest speed."""
    from hjenv.maps import load_map
    from planners.seeding import initial_values

    sc = load_map("parallel_parking")
    goal = Goal(*sc.goals[0], position_tol=0.02, heading_tol=0.1)
    problem = Problem(car, sc.workspace(), goal)
    grid = sc.grid((101, 101, 48))
    mask = problem.admissible_mask(grid)
    u = np.where(mask, 1e6, np.inf).transpose(2, 0, 1).copy()
    fixed = ~mask.transpose(2, 0, 1).copy()
    initial_values(problem, grid, mask, u, fixed, 0.5)
    k, i, j = np.nonzero(fixed & (u > 0) & (u < 1e3))
    assert len(k) > 80
    # the horizon bounds the times tried, nothing else: the values within a shorter one agree
    short = np.where(mask, 1e6, np.inf).transpose(2, 0, 1).copy()
    initial_values(problem, grid, mask, short, ~mask.transpose(2, 0, 1).copy(), 0.1)
    np.testing.assert_array_equal(np.where(short <= 0.1, short, np.inf), np.where(u <= 0.1, u, np.inf))
    assert (short <= 0.1).sum() > 20
    a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    A, R, H = np.meshgrid(a, goal.position_tol * np.linspace(0, 1, 5), goal.theta + goal.heading_tol * np.linspace(-1, 1, 21), indexing="ij")
    dense = np.stack([goal.x + R * np.cos(A), goal.y + R * np.sin(A), H], -1).reshape(-1, 3)
    ts = np.arange(0.0, 0.2, 1e-4)
    speed = np.hypot(1.0, car.W * car.d)
    hits = 0
    for n in np.random.default_rng(2).choice(len(k), min(len(k), 150), replace=False):
        start = np.array([grid.x[i[n]], grid.y[j[n]], grid.theta[k[n]]])
        times = free_space_time(car, start[None], dense)
        best = dense[np.argmin(times)]
        sampled = times.min() if problem.rows_clear(start, free_space_path(car, start, best)) else np.inf
        entry = np.inf
        for v, w in car.control_set:
            poses = car.flow(start, (v, w), ts)
            inside = goal.contains(poses[:, 0], poses[:, 1], poses[:, 2])
            if inside.any() and problem.motion_clear(start, (v, w), ts[np.argmax(inside)]):
                entry = min(entry, ts[np.argmax(inside)])
        value = u[k[n], i[n], j[n]]
        # the seeding's own sample of the set is sparser than this one: a path to it may be
        # longer by a little (2.4 ms at most here)
        assert value <= min(entry, sampled + 3e-3)
        hits += entry < np.inf
        assert value >= (np.hypot(start[0] - goal.x, start[1] - goal.y) - goal.position_tol) / speed - 1e-9
    assert hits > 20


def test_time_to_go_next_to_a_goal_set_is_no_more_than_driving_straight_in(car):
    """Between the nodes within a step of a goal set, where the interpolation mixes the set's
    zeros with the values beside it, the time-to-go is at most that of holding a control until
    the pose is in the set (the motion sampled every 10 µs with ``Car.flow`` and
    ``Goal.contains``); and the expert's numba kernel reads the same values there."""
    from planners.interpolation import interpolate_point
    from planners.seeding import reach_limits
    from planners.time_to_go import value_at

    goal = Goal(0.5, 0.5, 0.0, position_tol=0.02, heading_tol=0.1)
    vf = solve(car, Grid((61, 61, 36)), goal=goal, quiet=True)
    rng = np.random.default_rng(7)
    a, r = rng.uniform(0, 2 * np.pi, 400), rng.uniform(0.02, 0.05, 400)
    poses = np.stack([0.5 + r * np.cos(a), 0.5 + r * np.sin(a), rng.uniform(-0.4, 0.4, 400)], -1)
    ts = np.arange(0.0, vf.lookahead, 1e-5)
    dx, dy, dt = vf.grid.spacing
    grid = np.array([vf.grid.xlim[0], vf.grid.ylim[0], dx, dy, dt])
    controls, cost = car.control_set.astype(float), vf.cost_rate.astype(float)
    entered = above = 0
    for pose in poses:
        entry = np.inf
        for v, w in car.control_set:
            ends = car.flow(pose, (v, w), ts)
            inside = goal.contains(ends[:, 0], ends[:, 1], ends[:, 2])
            if inside.any():
                entry = min(entry, ts[np.argmax(inside)])
        value = vf.time_to_go(*pose)
        assert value <= entry
        entered += entry < np.inf
        kernel = value_at(*pose, vf.theta_major, *grid, goal.row, controls, cost, vf.lookahead, *reach_limits(controls, car.W, car.d),
                          *vf.problem.geometry.motion_args)
        assert kernel == value
        above += interpolate_point(vf.theta_major, *grid, *pose) > entry + 1e-6  # the interpolation alone
    assert entered > 50 and above > 10


def test_each_bound_through_a_gateway_is_a_collision_free_path_of_that_length(car):
    """Every node the hops lower (:mod:`planners.hops`) holds the length of a real path: the
    free-space path to its gateway, then the gateway's own free-space path to the goal, which
    shapely finds clear every millimetre of the footprint's motion into the goal, at that length
    (the post and bar, whose point goal seeds each gateway with its free-space time). Only
    admissible nodes not seeded are lowered, and nothing below the free-space time."""
    from planners.hops import gateways, hop_values
    from planners.reeds_shepp import N_CANDIDATES, RS_WORDS, TIE, reeds_shepp_candidate, relative_pose, segment_control
    from planners.seeding import initial_values
    from planners.solver import FACTOR_HORIZON, HOP_HORIZON
    from planners.truth import verified_rows_time

    bar = ((0.3, 0.59), (0.7, 0.59), (0.7, 0.61), (0.3, 0.61))
    post = ((0.36, 0.49), (0.38, 0.49), (0.38, 0.51), (0.36, 0.51))
    problem, grid = Problem(car, Workspace(obstacles=(post, bar)), Goal(*GOAL)), Grid((61, 61, 36))
    mask = problem.admissible_mask(grid)
    admissible = mask.transpose(2, 0, 1)
    # as the scheme starts: admissible nodes at a large number, the others at a larger one
    u = np.ascontiguousarray(np.where(admissible, 1e6, 1e30))
    fixed = np.zeros(u.shape, bool)
    initial_values(problem, grid, mask, u, fixed, FACTOR_HORIZON)
    seeded = u.copy()
    gk, gi, gj = gateways(problem, grid, mask, seeded)
    via = np.full(u.shape, -1, np.int64)
    lowered = hop_values(problem, grid, mask, u, HOP_HORIZON, via)
    nodes = np.argwhere(u < seeded)
    assert lowered == len(nodes) > 50 and len(gk) > 0
    assert (seeded[tuple(nodes.T)] == 1e6).all() and admissible[tuple(nodes.T)].all() and (via[tuple(nodes.T)] >= 0).all()
    assert np.array_equal(u[seeded != 1e6], seeded[seeded != 1e6])

    def clear_paths(start, end):
        """Every shortest free-space path between two poses, as control rows (ties included)."""
        px, py, phi = relative_pose(*start, *end, car.W, car.d)
        found = [reeds_shepp_candidate(px, py, phi, index) for index in range(N_CANDIDATES)]
        least = min(f[1] for f in found if f[0])
        for ok, length, word, *seg in found:
            if ok and length <= least + TIE:
                rows = [segment_control(letter, s, car.W) for letter, s in zip(RS_WORDS[word], seg) if letter != 0 and abs(s) > 1e-12]
                yield np.array(rows, float).reshape(-1, 3)

    rng = np.random.default_rng(0)
    for k, i, j in nodes[rng.choice(len(nodes), 25, replace=False)]:
        start = np.array([grid.x[i], grid.y[j], grid.theta[k]])
        q = via[k, i, j]
        gate = np.array([grid.x[gi[q]], grid.y[gj[q]], grid.theta[gk[q]]])
        onward = free_space_path(car, gate, np.array(GOAL))
        times = [verified_rows_time(problem, start, np.concatenate([rows, onward])) for rows in clear_paths(start, gate)]
        assert min(times) == pytest.approx(u[k, i, j], abs=1e-9), (start, gate)
        assert u[k, i, j] >= free_space_time(car, start, np.array(GOAL)) - 1e-12
