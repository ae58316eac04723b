"""Every malformed scenario file is one clear line naming file and key, exit 2: no traceback, no hang,
no silently wrong run (issue 13: the 24 tracebacks, 5 hangs and 4 silent classes)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.cli import main
from mrcps.errors import ConfigError
from mrcps.limits import MAX_GRID, MAX_POPULATION, MAX_ROBOTS
from mrcps.sim.scenario import load_scenario

CLYDE_PRS = (ROOT / "examples" / "clyde.prs").as_posix()


def scenario(world: str = "", robot: str = "", extra: str = "", program: str = CLYDE_PRS) -> str:
    return (
        f'[scenario]\nname = "t"\nsteps = 5\n[world]\ngrid = [2, 2]\n{world}\n'
        f'[[robot]]\nprogram = "{program}"\n{robot}\n{extra}\n'
    )


CASES = {
    "count_string": (scenario(robot='count = "x"'), "robot[1].count"),
    "count_table": (scenario(robot="count = {}"), "robot[1].count"),
    "width_nan": (scenario(world="width = nan"), "world.width"),
    "width_inf": (scenario(world="width = inf"), "world.width"),
    "width_huge_int": (scenario(world="width = " + "9" * 400), "world.width"),
    "fast_inf": (scenario(world="robot_fast_speed = inf"), "world.robot_fast_speed"),
    "fast_nan": (scenario(world="robot_fast_speed = nan"), "world.robot_fast_speed"),
    "robot_speed_nan": (scenario(world="robot_speed = nan"), "world.robot_speed"),
    "elephant_speed_nan": (scenario(world="elephant_speed = nan"), "world.elephant_speed"),
    "epsilon_nan": (scenario(robot="epsilon = nan"), "robot[1].epsilon"),
    "epsilon_minus_inf": (scenario(robot="epsilon = -inf"), "robot[1].epsilon"),
    "payoff_nan": (scenario(extra="[payoff]\nrats_caught = nan"), "payoff.rats_caught"),
    "deep_nesting": (scenario(extra="x = " + "[" * 5000 + "]" * 5000), "nested too deep"),
    "digits_5000": (scenario(world="rats = " + "9" * 5000), "not valid TOML"),
    "count_1e5": (scenario(robot="count = 100000"), f"{MAX_ROBOTS}"),
    "payload_1e8": (scenario(extra="[system]\npayload = 100000000"), "system.payload"),
    "grid_1e5": (scenario().replace("grid = [2, 2]", "grid = [100000, 100000]"), f"1..{MAX_GRID}"),
    "rats_1e8": (scenario(world="rats = 100000000"), f"{MAX_POPULATION}"),
    "program_dev_zero": (scenario(program="/dev/zero"), "not a regular file"),
    "program_directory": (scenario(program="/tmp"), "not a regular file"),
    "population": (scenario(world="rats = 600000\nducks = 600000"), "MAX_POPULATION"),
    "locks_quadrant_smaller_than_a_robot": (
        scenario(world="locks = true").replace("[2, 2]", "[256, 256]"),
        "with locks a quadrant must be wider than a robot",
    ),
    "seed_negative": (scenario().replace("steps = 5", "steps = 5\nseed = -1"), "scenario.seed"),
    # issue 21: the lock look-ahead's samples were allocated before anything checked them (2.4 GB at
    # robot_radius 1e-5; 'Maximum allowed size exceeded' at 1e-300 or a fast speed of 1e300)
    "locks_radius_1e-5": (scenario(world="locks = true\nrobot_radius = 1e-5"), "MAX_LOOKAHEAD_SAMPLES"),
    "locks_radius_1e-300": (scenario(world="locks = true\nrobot_radius = 1e-300"), "MAX_LOOKAHEAD_SAMPLES"),
    "locks_fast_1e300": (scenario(world="locks = true\nrobot_fast_speed = 1e300"), "MAX_LOOKAHEAD_SAMPLES"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_bad_scenario_is_one_line_naming_file_and_key(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text, fragment = CASES[name]
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["sim", str(path), "--steps", "2", "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert len(err.splitlines()) == 1 and len(err) < 500, err
    assert err.startswith("mrcps: error: ") and str(path) in err and fragment in err, err


def test_the_limits_themselves_are_accepted(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "big.toml"
    path.write_text(scenario(world="rats = 0\nhumans = 0\nducks = 0").replace("[2, 2]", f"[{MAX_GRID}, {MAX_GRID}]"))
    sc = load_scenario(path)
    assert sc.world.grid == (MAX_GRID, MAX_GRID)
    many = tmp_path / "many.toml"
    many.write_text(scenario(robot=f"count = {MAX_ROBOTS}"), encoding="utf-8")
    assert len(load_scenario(many).system.robots) == MAX_ROBOTS


def test_json_output_is_strict_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a judge that returns nan is the one way left to a non-finite payoff: refused, never printed as NaN
    assert main(["sim", "clyde", "--steps", "3", "--json", "--judge", "learning.judges:not_a_number"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "not finite" in err
    assert main(["sim", "clyde", "--steps", "3", "--payoff", "rats_caught=nan"]) == 2
    assert "finite" in capsys.readouterr().err
    assert main(["sim", "clyde", "--steps", "3", "--json"]) == 0
    json.loads(capsys.readouterr().out.splitlines()[-1], parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))


@settings(max_examples=40, deadline=None)
@given(
    key=st.sampled_from(["width", "height", "robot_speed", "robot_fast_speed", "reach", "vision_range", "rats"]),
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-(10**30), 10**30),
        st.text(max_size=5),
        st.booleans(),
    ),
)
def test_any_world_value_is_a_world_or_a_config_error(key: str, value: object, tmp_path_factory) -> None:  # type: ignore[no-untyped-def]
    if isinstance(value, float):
        literal = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    else:
        literal = json.dumps(value)
    path = tmp_path_factory.mktemp("w") / "w.toml"
    path.write_text(scenario(world=f"{key} = {literal}"), encoding="utf-8")
    try:
        sc = load_scenario(path)
    except ConfigError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
        return
    got = getattr(sc.world, key)
    assert isinstance(got, int | float) and math.isfinite(got)
