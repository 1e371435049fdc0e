"""A seeded mutation fuzzer of the shipped scenarios (tests/test_fuzz.py, benchmarks/faults.py).

Each case is one shipped example with one mutation: a number scaled or replaced by an extreme
(0, -1, 1e-9, 1e9, NaN, inf, 1e300), a value of the wrong type or length, a key removed, an
unknown key added, or a string swapped for another valid word. dpct must answer every case
as a well-kept tool does: a plan that passes ``verify`` (exit 0), or one line naming the input
(exit 2) or the infeasibility (exit 3), in bounded time. Exit 1 (a bug) or a timeout fails.
"""

from __future__ import annotations

import copy
import json
import math
import random
import tomllib
from dataclasses import dataclass
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: Extremes that replace a number.
EXTREMES = (0.0, -0.0, -1.0, 1e-9, 1e9, 1e300, -1e300, math.nan, math.inf, -math.inf)
#: Factors that scale a number.
FACTORS = (0.0, -1.0, 1e-3, 1e-6, 1e3, 0.98, 1.02, 0.5, 2.0)
#: Values of a wrong type.
WRONG = ("x", True, [], {}, [1.0], [[1.0, 2.0]], "1.0")
#: Words that are valid somewhere in a scenario.
WORDS = ("pose", "xy", "xyz", "catch", "time", "tracking", "nodes", "samples", "auto", "integral")


@dataclass(frozen=True)
class Case:
    """One mutated scenario.

    Attributes:
        example: the shipped file it comes from, e.g. ``"paper_case1.toml"``.
        mutation: what was changed, e.g. ``"conveyor.velocity[0] *= 0.001"``.
        text: the scenario's TOML, with the URDF path made absolute.
    """

    example: str
    mutation: str
    text: str


def cases(examples: list[str], count: int, seed: int) -> list[Case]:
    """``count`` mutated scenarios of ``examples`` (names in examples/), from ``seed``."""
    rng = random.Random(seed)
    bases = {name: _base(name) for name in examples}
    made = []
    for _ in range(count):
        name = rng.choice(examples)
        table = copy.deepcopy(bases[name])
        mutation = _mutate(table, rng)
        made.append(Case(name, mutation, dumps(table)))
    return made


def _base(name: str) -> dict:
    table = tomllib.loads((EXAMPLES / name).read_text())
    robot = table.get("robot", {})
    if "urdf" in robot:
        robot["urdf"] = str((EXAMPLES / robot["urdf"]).resolve())
    if "package_dirs" in robot:
        robot["package_dirs"] = [str((EXAMPLES / d).resolve()) for d in robot["package_dirs"]]
    return table


def _leaves(table: dict, prefix: str = "") -> list[tuple[str, dict | list, str | int]]:
    """Every (dotted name, container, key) of a value that is not a table."""
    found: list[tuple[str, dict | list, str | int]] = []
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            found += _leaves(value, name + ".")
        else:
            found.append((name, table, key))
            if isinstance(value, list):
                found += [(f"{name}[{i}]", value, i) for i in range(len(value))]
    return found


def _mutate(table: dict, rng: random.Random) -> str:
    name, container, key = rng.choice(_leaves(table))
    value = container[key]  # type: ignore[index]
    kinds = ["wrong"]
    if _is_number(value):
        kinds += ["scale", "scale", "scale", "extreme", "extreme"]  # the deepest: weigh them
    if isinstance(value, list) and value:
        kinds += ["length", "extreme"]
    if isinstance(value, str):
        kinds += ["word", "word"]
    if isinstance(container, dict):
        kinds += ["remove", "unknown"]
    kind = rng.choice(kinds)
    if kind == "scale":
        factor = rng.choice(FACTORS)
        scaled = value * factor
        integral = isinstance(value, int) and factor == int(factor)
        container[key] = int(scaled) if integral else float(scaled)  # type: ignore[index]
        return f"{name} *= {factor:g}"
    if kind == "extreme":
        extreme = rng.choice(EXTREMES)
        container[key] = extreme  # type: ignore[index]
        return f"{name} = {extreme!r}"
    if kind == "remove":
        del container[key]  # type: ignore[arg-type]
        return f"del {name}"
    if kind == "unknown":
        container[f"{key}_typo"] = value  # type: ignore[index]
        return f"{name}_typo = (a copy)"
    if kind == "length":
        if rng.random() < 0.5:
            container[key] = value[:-1]  # type: ignore[index]
            return f"{name} drops its last entry"
        container[key] = [*value, value[-1]]  # type: ignore[index]
        return f"{name} repeats its last entry"
    if kind == "word":
        word = rng.choice(WORDS)
        container[key] = word  # type: ignore[index]
        return f"{name} = {word!r}"
    wrong = rng.choice(WRONG)
    container[key] = wrong  # type: ignore[index]
    return f"{name} = {wrong!r}"


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def dumps(table: dict) -> str:
    """A scenario table as TOML: top-level tables of keys, nested tables inline."""
    lines = []
    for name, value in table.items():
        if isinstance(value, dict):
            lines.append(f"[{name}]")
            lines += [f"{_key(k)} = {_value(v)}" for k, v in value.items()]
        else:
            lines.insert(0, f"{_key(name)} = {_value(value)}")
        lines.append("")
    return "\n".join(lines)


def _key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else json.dumps(key)


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int | str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML for {value!r}")
