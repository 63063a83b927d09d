"""The scenario schema: every malformed table, key and value is one ScenarioError line that names
the file, the table, the key, the bad value and what is allowed; written scenarios load again."""

import math
import tomllib
from pathlib import Path

import pytest

from aerialftc.scenario import (
    MAX_DURATION,
    MAX_STEPS,
    SCHEMA,
    ScenarioError,
    load_scenario,
    scenario_from_mapping,
    shipped_scenarios,
)
from aerialftc.schema import check_table, number

ROOT = Path(__file__).resolve().parents[1] / "aerialftc" / "scenarios"
SAMPLE = (ROOT / "sample-mission.toml").read_text()
FARM = (ROOT / "farm-coverage.toml").read_text()
CHATTER = (ROOT / "pitch-chatter.toml").read_text()


def _sub(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


# (label, TOML text, substrings the one-line error must contain)
BAD = [
    ("table as a value", "plant = 0.001\n" + _sub(SAMPLE, "[plant]\ntime_step = 0.001", ""),
     ["plant = 0.001 is a number", "allowed: a table"]),
    ("faults as a string", 'faults = "3:0.1@1"\n' + _sub(SAMPLE, "[[faults]]", "[fdd.x]"),
     ["faults = '3:0.1@1' is a string", "an array of tables"]),
    ("mission as a string", 'mission = "coverage"\n' + SAMPLE.split("[mission]")[0],
     ["mission = 'coverage' is a string"]),
    ("gains = 5", _sub(SAMPLE, "period = 0.002", "gains = 5\nperiod = 0.002"),
     ["[controller] gains = 5", "a table"]),
    ("misspelt plant key", _sub(SAMPLE, "time_step = 0.001", "timestep = 0.001"),
     ["[plant] unknown key 'timestep'", "did you mean 'time_step'?"]),
    ("misspelt controller key", _sub(SAMPLE, 'name = "ISMC_h"', 'nmae = "ISMC_h"'),
     ["[controller] unknown key 'nmae'", "did you mean 'name'?"]),
    ("misspelt fault key", _sub(SAMPLE, "t = 23.0", "rampp = 1.0\nt = 23.0"),
     ["[[faults]] #1 unknown key 'rampp'", "'ramp'?"]),
    ("misspelt mission key", _sub(SAMPLE, "waypoints = [", "waypoint = ["),
     ["[mission] unknown key 'waypoint'", "'waypoints'?"]),
    ("misspelt coverage key", _sub(FARM, "samples =", "sampels ="), ["'sampels'", "'samples'?"]),
    ("misspelt disturbance key", _sub(CHATTER, "torque =", "torq ="), ["'torq'", "'torque'?"]),
    ("rotor 3.7", _sub(SAMPLE, "rotor = 3", "rotor = 3.7"),
     ["rotor = 3.7 is not an integer", "in [1, 4]"]),
    ("rotor '3'", _sub(SAMPLE, "rotor = 3", 'rotor = "3"'), ["rotor = '3' is a string"]),
    ("rotor true", _sub(SAMPLE, "rotor = 3", "rotor = true"), ["rotor = True is a boolean"]),
    ("a datetime", _sub(SAMPLE, "seed = 0", "seed = 1979-05-27T07:32:00Z"),
     ["seed = ", "a TOML date/time"]),
    ("number as a string", _sub(SAMPLE, "time_step = 0.001", 'time_step = "0.001"'),
     ["[plant] time_step = '0.001' is a string", "[1e-05, 0.05] s"]),
    ("short arm cycle", _sub(SAMPLE, "[[9.5, 4.6], [29.5, 4.6]]", "[[9.5], [29.5, 4.6]]"),
     ["arm_cycles[0] = [9.5] is not a row of 2 numbers"]),
    ("arm cycle of 1 ns", _sub(SAMPLE, "[[9.5, 4.6], [29.5, 4.6]]", "[[9.5, 1e-9]]"),
     ["arm_cycles[0] duration = 1e-09", ">= 0.05 s"]),
    ("PID given ISMC gains",
     _sub(_sub(SAMPLE, '"ISMC_h"', '"PID"'), "[plant]", "[controller.gains]\nk1 = [1]\n[plant]"),
     ["[controller.gains] given for PID, which takes no gains"]),
    ("unknown gain", _sub(SAMPLE, "[plant]", "[controller.gains]\nk9 = 1\n[plant]"),
     ["[controller.gains] unknown key 'k9'"]),
    ("gain not a list", _sub(SAMPLE, "[plant]", "[controller.gains]\nk1 = 1\n[plant]"),
     ["[controller.gains] k1 = 1 is an integer", "a list of 6 numbers"]),
    ("tiny control period", _sub(SAMPLE, "period = 0.002", "period = 1e-9"),
     ["[controller] period = 1e-09 is out of range", "[0.0001, 0.1] s"]),
    ("huge plant step", _sub(SAMPLE, "time_step = 0.001", "time_step = 1e308"),
     ["[plant] time_step = 1e+308 is out of range"]),
    ("hover_time nan", _sub(FARM, "hover_time = 5.6", "hover_time = nan"),
     ["[mission] hover_time = nan is not finite"]),
    ("sample_tolerance inf", _sub(FARM, "sample_tolerance = 0.02", "sample_tolerance = inf"),
     ["sample_tolerance = inf is not finite"]),
    ("field circumradius 1e9", _sub(FARM, "circumradius = 12.0", "circumradius = 1e9"),
     ["circumradius = 1000000000.0 is out of range", "(0, 5000] m"]),
    ("5 cm swath", _sub(FARM, "swath = 4.0", "swath = 0.05"),
     ["swath = 0.05 m over a field 24 m across", "at most 300"]),
    ("duration inf", _sub(SAMPLE, "duration = 48.0", "duration = inf"),
     ["duration = inf is not finite"]),
    ("duration too long", _sub(SAMPLE, "duration = 48.0", "duration = 1e5"),
     [f"(0, {MAX_DURATION:g}] s"]),
    ("too many steps", _sub(_sub(SAMPLE, "duration = 48.0", "duration = 3000.0"),
                            "period = 0.002", "period = 0.0001"),
     [f"at most {MAX_STEPS:g} steps"]),
    ("deep nesting", 'name = "x"\nmission = ' + "[" * 5000 + "]" * 5000 + "\n",
     ["nested too deeply"]),
    ("unknown vehicle", _sub(SAMPLE, '"LARGE_AM"', '"LARGE_A"'), ["unknown vehicle 'LARGE_A'"]),
    ("controller typo", _sub(SAMPLE, '"ISMC_h"', '"ISMC_x"'), ["did you mean 'ISMC_h'?"]),
    ("unknown top-level key", _sub(SAMPLE, "seed = 0", "sed = 0"), ["'sed'", "'seed'?"]),
    ("tuning pop float", SAMPLE + "\n[tuning]\npop = 2.5\n", ["[tuning] pop = 2.5"]),
]  # fmt: skip


@pytest.mark.parametrize("label, text, needles", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_is_one_line_naming_file_table_key_value(label, text, needles, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path) + ":")
    for needle in needles:
        assert needle in message, message


def test_key_check_limits_match_their_statement():
    # the range printed is the range enforced, at both ends
    key = number(lo=1e-5, hi=0.05, also=(0.0,), unit="s")
    for ok in (0.0, 1e-5, 0.05):
        assert check_table({"x": ok}, {"x": key}, "[t]")["x"] == ok
    for bad in (-0.0001, 0.9e-5, 0.0500001, math.nan, math.inf):
        with pytest.raises(ValueError, match="allowed: a finite number: 0 or in"):
            check_table({"x": bad}, {"x": key}, "[t]")


@pytest.mark.parametrize("name", shipped_scenarios())
def test_written_scenario_loads_again_even_with_quotes_in_its_name(name):
    weird = 'a "quoted" \\ name\twith\x7f é'
    s = load_scenario(name).replace(name=weird)
    text = s.to_toml()
    again = scenario_from_mapping(tomllib.loads(text))
    assert again.name == weird
    assert again.to_toml() == text


def test_schema_covers_every_table_of_the_shipped_scenarios():
    for name in shipped_scenarios():
        data = tomllib.loads((ROOT / f"{name}.toml").read_text())
        for key, value in data.items():
            assert key in SCHEMA[""]
            if isinstance(value, dict) and key != "mission":
                assert set(value) <= set(SCHEMA[key]) | {"gains"}
