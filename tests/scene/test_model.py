"""Scene values and scene files (docs/scene.md)."""

import math

import pytest

from robolang.errors import InputError
from robolang.scene import Box, Cylinder, Scene, SceneError, Sphere, load_scene


def test_names_are_case_insensitive_and_reported_as_written():
    s = Scene((Box("Wall", (1, 0, 0.5), (0.1, 1, 1)),))
    assert "WALL" in s and "wall" in s
    assert s.get("wALL").name == "Wall"
    with pytest.raises(InputError, match="'Wall' and 'WALL'"):
        Scene((Box("Wall", (1, 0, 0.5), (0.1, 1, 1)), Sphere("WALL", (0, 0, 1), 0.1)))


def test_adding_replaces_removing_and_floor():
    s = Scene()
    assert s.floor and s.clearance == 0.0 and s.obstacles == ()
    s = s.with_obstacle(Box("table", (1, 0, 0.2), (1, 1, 0.4)))
    s = s.with_obstacle(Sphere("TABLE", (0, 0, 1), 0.1))      # replaces, any case
    assert s.names == ("TABLE",) and isinstance(s.get("table"), Sphere)
    assert s.without("Table").obstacles == ()
    with pytest.raises(InputError, match="no obstacle called 'chair'"):
        s.without("chair")
    assert not s.with_floor(False).floor
    with pytest.raises(InputError, match="clearance"):
        s.with_clearance(-0.001)


@pytest.mark.parametrize("make, match", [
    (lambda: Box("b", (0, 0, 0), (0.1, 0.0, 0.1)), "size must be a positive"),
    (lambda: Box("b", (0, 0), (0.1, 0.1, 0.1)), "centre must be 3"),
    (lambda: Box("b", (0, 0, math.nan), (0.1, 0.1, 0.1)), "centre must be 3 finite"),
    (lambda: Cylinder("c", (0, 0, 0), -1.0, 1.0), "radius must be a positive"),
    (lambda: Sphere("1x", (0, 0, 0), 1.0), "an obstacle name"),
    (lambda: Scene((Box("floor", (0, 0, 0), (1, 1, 1)),)), "the floor's name"),
])
def test_bad_obstacles_are_refused(make, match):
    with pytest.raises(InputError, match=match):
        make()


def test_scene_file_in_mm_and_degrees(tmp_path):
    f = tmp_path / "cell.toml"
    f.write_text("""
clearance = 10
floor = false

[[box]]
name = "Table"
centre = [800, 0, 200]
size = [600, 1000, 400]
yaw = 90

[[cylinder]]
name = "post"
centre = [0, 900, 500]
radius = 50
height = 1000

[[sphere]]
name = "ball"
centre = [-500, -500, 300]
radius = 100
""")
    s = load_scene(f)
    assert s.clearance == pytest.approx(0.010) and s.floor is False
    t = s.get("table")
    assert t.name == "Table" and t.centre == pytest.approx((0.8, 0.0, 0.2))
    assert t.size == pytest.approx((0.6, 1.0, 0.4)) and t.yaw == pytest.approx(math.pi / 2)
    assert s.get("POST").radius == pytest.approx(0.05) and s.get("post").height == 1.0
    assert s.get("ball").centre == pytest.approx((-0.5, -0.5, 0.3))


@pytest.mark.parametrize("text, match", [
    ("clearance = \n", r"cell\.toml:1:\d+: not valid TOML"),
    ("walls = 1\n", r"cell\.toml: unknown key 'walls'"),
    ("clearance = -5\n", r"cell\.toml: clearance: expected a distance in mm ≥ 0, got -5"),
    ("floor = 1\n", r"cell\.toml: floor: expected true or false, got 1"),
    ('[[box]]\nname = "a"\ncentre = [0, 0, 0]\n', r"box\[1\]: missing 'size'"),
    ('[[box]]\nname = "a"\ncentre = [0, 0]\nsize = [1, 1, 1]\n',
     r"box\[1\]\.centre: expected \[x, y, z\] in mm, got \[0, 0\]"),
    ('[[box]]\nname = "a"\ncentre = [0, 0, 0]\nsize = [1, 0, 1]\n',
     r"box\[1\]\.size: expected \[dx, dy, dz\]: 3 positive lengths in mm"),
    ('[[sphere]]\nname = "a"\ncentre = [0, 0, 0]\nradius = 1\ncolour = 3\n',
     r"sphere\[1\]: unknown key 'colour'"),
    ('[[sphere]]\nname = "a"\ncentre = [0, 0, 0]\nradius = 1\n'
     '[[sphere]]\nname = "A"\ncentre = [0, 0, 0]\nradius = 1\n',
     r"sphere\[2\]\.name: expected a name not used before"),
])
def test_scene_file_errors_name_file_key_and_expectation(tmp_path, text, match):
    f = tmp_path / "cell.toml"
    f.write_text(text)
    with pytest.raises(SceneError, match=match) as info:
        load_scene(f)
    assert info.value.file == str(f)


def test_missing_scene_file(tmp_path):
    with pytest.raises(SceneError, match="cannot read the scene file"):
        load_scene(tmp_path / "none.toml")
