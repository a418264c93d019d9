"""Maps in: dicts, JSON and YAML files, ROS occupancy grids; the parking-lot family; solve-many on Ray."""

import json

import gymnasium as gym
import numpy as np
import pytest
import shapely
from PIL import Image

from hjenv.maps import Map, box, builtin_maps, load_map, occupancy_polygons
from hjenv.parking_lot import BOUNDS, TEST_SEEDS, TRAIN_SEEDS, parking_lot
from planners import Car, Goal, Problem

SMALL = {"grid_shape": (41, 41, 24)}
RING = {"exterior": box(-0.5, 0.5, -0.5, 0.5), "holes": [box(-0.2, 0.2, -0.2, 0.2)]}


def _cell_centres_blocked(polygons, shape, resolution, origin):
    """Which cells' centres lie in the polygons: the image the polygons stand for (row 0 on top)."""
    h, w = shape
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    x = origin[0] + (cols + 0.5) * resolution
    y = origin[1] + (h - 1 - rows + 0.5) * resolution
    union = shapely.union_all(polygons) if polygons else shapely.Polygon()
    return shapely.contains_xy(union, x, y)


def test_occupancy_polygons_cover_exactly_the_occupied_cells():
    rng = np.random.default_rng(3)
    occupied = rng.uniform(size=(30, 40)) < 0.3
    occupied[10:20, 10:20] = True
    occupied[13:17, 13:17] = False  # an enclosed free area: a hole
    polygons = occupancy_polygons(occupied, 0.05, (-1.0, -0.75))
    np.testing.assert_array_equal(_cell_centres_blocked(polygons, occupied.shape, 0.05, (-1.0, -0.75)), occupied)
    assert sum(p.area for p in polygons) == pytest.approx(occupied.sum() * 0.05**2)
    assert any(len(p.interiors) > 0 for p in polygons)


def _ros_map(tmp_path, pixels, **keys):
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(tmp_path / "map.png")
    doc = {"image": "map.png", "resolution": 0.02, "origin": [-1.0, -1.0, 0.0], "negate": 0,
           "occupied_thresh": 0.65, "free_thresh": 0.196, "goals": [[0.5, 0.5, 0.0]], **keys}
    import yaml

    (tmp_path / "map.yaml").write_text(yaml.safe_dump(doc))
    return tmp_path / "map.yaml"


def test_ros_occupancy_grid_follows_map_server_thresholds(tmp_path):
    pixels = np.full((100, 100), 254)  # free
    pixels[70:80, 10:30] = 0  # occupied: p = 1
    pixels[10:20, 60:70] = 205  # unknown: p = 0.196..., between the thresholds, counts as blocked
    pixels[40:50, 40:50] = 220  # p = 0.137 < free_thresh: free
    m = load_map(_ros_map(tmp_path, pixels))
    assert m.bounds == (-1.0, 1.0, -1.0, 1.0)
    blocked = _cell_centres_blocked(list(m.obstacles), pixels.shape, 0.02, (-1.0, -1.0))
    ros = (255 - pixels) / 255 > 0.196
    np.testing.assert_array_equal(blocked, ros)
    assert not blocked[40:50, 40:50].any() and blocked[10:20, 60:70].all()
    # negate: dark means free
    m = load_map(_ros_map(tmp_path, 255 - pixels, negate=1))
    np.testing.assert_array_equal(_cell_centres_blocked(list(m.obstacles), pixels.shape, 0.02, (-1.0, -1.0)), ros)


def test_example_ros_map_keeps_its_planter_hole_and_places_the_origin():
    m = load_map("examples/warehouse.yaml")
    assert m.bounds == pytest.approx((-1.0, 1.0, -0.75, 0.75))
    union = shapely.union_all(m.obstacles)
    assert union.contains(shapely.Point(-0.98, 0.0))  # the outer wall
    assert not union.contains(shapely.Point(-0.55, -0.475))  # the free inside of the planter
    assert union.contains(shapely.Point(-0.68, -0.475))  # the planter's rim
    assert union.contains(shapely.Point(0.8, 0.6))  # the unknown corner counts as blocked
    Problem(Car(), m.workspace(), Goal(*m.goals[0]))  # the goal bay fits the car


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_map_files_round_trip(tmp_path, suffix):
    m = Map("ring", obstacles=(RING, box(0.6, 0.8, -0.9, -0.6)), goals=((0.5, 0.7, 1.0),), starts={"a": (-0.7, -0.7, 0.0)},
            grid_shape=(61, 61, 36), solver={"seed_horizon": 0.3, "backup_steps": 3}, description="a ring with a hole")
    back = load_map(m.save(tmp_path / f"ring{suffix}"))
    assert back == m
    assert len(back.obstacles[0].interiors) == 1
    assert load_map(json.loads(json.dumps(m.to_dict()))) == m


@pytest.mark.parametrize(
    "data, match",
    [
        ({"goals": [[0.0, 0.0, 0.0]], "obstacles": [box(-0.1, 0.1, -0.1, 0.1)]}, "goals\\[0\\].*lies in an obstacle"),
        ({"goals": [[0.5, 0.5, 0.0]], "obstacles": [[[0, 0], [0.2, 0.2], [0.2, 0], [0, 0.2]]]}, "Self-intersection"),
        ({"goals": [[2.0, 0.5, 0.0]]}, "outside the bounds"),
        ({"goals": []}, "no goals"),
        ({"obstacles": []}, "no goals"),
        ({"goals": [[0.5, 0.5]]}, "finite pose"),
        ({"goals": [[0.5, 0.5, 0.0]], "bounds": [1, -1, -1, 1]}, "bounds"),
        ({"goals": [[0.5, 0.5, 0.0]], "grid_shape": [41, 41]}, "grid_shape"),
        ({"goals": [[0.5, 0.5, 0.0]], "colour": "red"}, "unknown keys \\['colour'\\]"),
        ({"goals": [[0.5, 0.5, 0.0]], "solver": {"tol": 1e-3}}, "unknown solver settings \\['tol'\\]; allowed"),
        ({"goals": [[0.5, 0.5, 0.0]], "solver": {"seed_horizon": "far"}}, "seed_horizon must be a finite number >= 0, got 'far'"),
        ({"goals": [[0.5, 0.5, 0.0]], "solver": {"backup_steps": 2.5}}, "backup_steps must be .* \\(an integer\\), got 2.5"),
        ({"goals": [[0.5, 0.5, 0.0]], "solver": [0.3]}, "solver must be a mapping"),
    ],
)
def test_bad_maps_are_clear_errors(data, match):
    with pytest.raises(ValueError, match=match):
        load_map(data)


@pytest.mark.parametrize(
    "keys, match",
    [
        ({"image": "missing.png"}, "image 'missing.png' not found"),
        ({"resolution": 0}, "resolution must be a number > 0"),
        ({"resolution": -0.05}, "resolution must be a number > 0"),
        ({"origin": [0.0, 0.0, 0.3]}, "origin yaw must be 0"),
        ({"mode": "raw"}, "mode must be"),
        ({"free_thresh": 0.9}, "free_thresh <= occupied_thresh"),
    ],
)
def test_bad_occupancy_grids_are_clear_errors(tmp_path, keys, match):
    path = _ros_map(tmp_path, np.full((20, 20), 254), **keys)
    with pytest.raises(ValueError, match=match):
        load_map(path)


def test_unknown_map_names_and_files_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown map 'nowhere'.*built-in name"):
        load_map("nowhere")
    with pytest.raises(ValueError, match="not found"):
        load_map(tmp_path / "nothing.yaml")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_map(tmp_path / "bad.json")


def test_env_takes_a_map_as_dict_file_or_map(tmp_path):
    spec = {"name": "post", "obstacles": [box(-0.1, 0.1, -0.1, 0.1)], "goals": [[0.5, 0.5, 0.0]], "grid_shape": [41, 41, 24]}
    path = Map.from_dict(spec).save(tmp_path / "post.yaml")
    for source in (spec, str(path), load_map(spec)):
        env = gym.make("HJCar-v0", map=source)
        obs, info = env.reset(seed=0)
        assert env.unwrapped.map.name == "post"
        assert not env.unwrapped.problem.admissible(0.0, 0.0, 0.0)  # the post is where the map says
        assert np.isfinite(info["time_to_go"])


def test_a_maps_solver_settings_are_its_value_functions():
    """A map's ``solver`` settings are its value functions' (the env's, cached under their own
    key): the seeding and hop horizons the solve records are the map's, else the defaults, and
    the values differ."""
    from planners.solver import HOP_HORIZON, SEED_HORIZON

    spec = {"name": "post", "obstacles": [box(-0.1, 0.1, -0.1, 0.1)], "goals": [[0.5, 0.5, 0.0]], "grid_shape": [31, 31, 16]}
    plain = gym.make("HJCar-v0", map=spec).unwrapped.value_function(0)
    tuned = gym.make("HJCar-v0", map={**spec, "solver": {"seed_horizon": 0.2}}).unwrapped.value_function(0)
    assert plain.info.seed_horizon == SEED_HORIZON and tuned.info.seed_horizon == 0.2
    assert plain.info.seeded > tuned.info.seeded > 0
    assert not np.array_equal(plain.values, tuned.values)
    hops = gym.make("HJCar-v0", map={**spec, "solver": {"hop_horizon": HOP_HORIZON}}).unwrapped.value_function(0)
    assert plain.info.hop_horizon == 0 and plain.info.hopped == 0
    assert hops.info.hop_horizon == HOP_HORIZON and hops.info.hopped > 0
    # the hops only lower values, and only where nothing was seeded (u at least 1e3 before)
    finite = np.isfinite(plain.values)
    assert np.array_equal(finite, np.isfinite(hops.values)) and (hops.values[finite] <= plain.values[finite] + 1e-9).all()


def test_builtin_maps_are_package_data_with_the_scenarios_layouts():
    maps = builtin_maps()
    assert set(maps) == {"free", "obstacles", "parallel_parking", "narrow_spot", "pocket"}
    course = maps["obstacles"]
    union = shapely.union_all(course.obstacles)
    # the course's three obstacles as its docstring gives them
    for x, y in ((0.15, -0.1), (-0.3, 0.15), (0.6, -0.4)):
        assert union.contains(shapely.Point(x, y))
    assert gym.make("HJCar-v0").unwrapped.map == course


def test_parking_lots_are_seeded_and_fit_the_car():
    car = Car()
    kinds = set()
    for seed in [*range(25), *TEST_SEEDS[:5]]:
        m = parking_lot(seed)
        assert m == parking_lot(seed)  # the same lot for the same seed
        p = Problem(car, m.workspace(), Goal(*m.goals[0]))  # the goal admits the car
        assert all(p.admissible(*s) for s in m.starts.values())
        x0, x1, y0, y1 = BOUNDS
        assert all(x0 <= o.bounds[0] and o.bounds[2] <= x1 and y0 <= o.bounds[1] and o.bounds[3] <= y1 for o in m.obstacles)
        kinds.add(m.description.rsplit("a ", 1)[-1])
    assert kinds == {"kerbside gap", "perpendicular bay"}
    assert parking_lot(0) != parking_lot(1)
    assert TRAIN_SEEDS.stop <= TEST_SEEDS.start
    with pytest.raises(ValueError, match="map_seed must be an integer >= 0"):
        parking_lot(-1)


def test_parking_lot_env_draws_lots_from_its_seeds():
    env = gym.make("HJCarParkingLot-v0", map_seed=range(3), **SMALL)
    assert env.observation_space.shape == (8 + 16,)  # range rays by default
    seen = set()
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        assert info["map_seed"] in range(3)
        assert env.unwrapped.map == parking_lot(info["map_seed"])
        seen.add(info["map_seed"])
    assert len(seen) > 1
    _, info = env.reset(seed=0, options={"map_seed": 1050})
    assert info["map_seed"] == 1050 and env.unwrapped.map.name == "parking-lot-1050"
    with pytest.raises(ValueError, match="map_seed"):
        gym.make("HJCarParkingLot-v0", map_seed=-3, **SMALL)
    with pytest.raises(TypeError, match="map_seed, not map"):
        gym.make("HJCarParkingLot-v0", map="free", **SMALL)


@pytest.mark.slow  # starts a local Ray cluster: about 20 s before the first solve
def test_solve_many_on_a_local_ray_solves_once_and_reports_failures(tmp_path):
    from agents.solve_many import _solve_one, family_problem, family_settings, solve_family
    from hjenv.cache import cache_path

    grid = (33, 25, 16)
    report = solve_family("parking-lot", range(3), grid_shape=grid, num_cpus=2, progress=False, directory=tmp_path)
    assert report["solved"] == 3 and report["skipped"] == 0 and not report["failed"], report
    assert report["workers"] == 2
    for seed in range(3):
        assert cache_path(*family_problem("parking-lot", seed, grid), directory=tmp_path, **family_settings("parking-lot", seed)).is_file()
    again = solve_family("parking-lot", range(4), grid_shape=grid, num_cpus=2, progress=False, directory=tmp_path)
    assert again["skipped"] == 3 and again["solved"] == 1
    assert "map_seed must be an integer >= 0" in _solve_one("parking-lot", -1, grid, str(tmp_path))["error"]
    from hjenv.cache import cached_value_function

    vf = cached_value_function(*family_problem("parking-lot", 2, grid), directory=tmp_path, **family_settings("parking-lot", 2))
    assert vf.memory_mapped and vf.info.converged  # read back, as the env will


def test_holes_are_free_space_for_the_collision_rule_and_for_pymunk():
    from hjenv.physics import CollisionWorld
    from planners import Workspace

    car = Car()
    ring = {"exterior": box(-0.5, 0.5, -0.5, 0.5), "holes": [box(-0.3, 0.3, -0.3, 0.3)]}
    ws = Workspace(obstacles=[ring])
    problem, world = Problem(car, ws, Goal(0.8, 0.8, 0.0)), CollisionWorld(car, ws)
    rng = np.random.default_rng(7)
    poses = np.column_stack([rng.uniform(-0.9, 0.9, 400), rng.uniform(-0.9, 0.9, 400), rng.uniform(-np.pi, np.pi, 400)])
    ours = problem.collides(*poses.T)
    theirs = world.collides_many(poses)
    clear = problem.clearance(*poses.T)
    decided = np.abs(clear) > 1e-9  # away from exact contact the two must agree
    np.testing.assert_array_equal(ours[decided], theirs[decided])
    assert not problem.collides(0.0, 0.0, 0.3) and problem.collides(0.4, 0.0, 0.0)
    assert (~ours).sum() > 50 and ours.sum() > 50
