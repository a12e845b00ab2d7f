"""Corpus cases: vehicle TOML files and ``--set`` values, each spoilt in one way. The files
start from the bundled ``fsae`` car and change one key. See :mod:`tests.robustness.corpus`."""

from __future__ import annotations

import re
from importlib import resources

from tests.robustness.corpus import case, folder, garbage, raw, sparse, text


def fsae_text() -> str:
    return resources.files("lapsim").joinpath("data", "vehicles", "fsae.toml").read_text("utf-8")


def replace_key(toml: str, key: str, value: str, table: str = "") -> str:
    """``toml`` with the first ``key = ...`` line after ``[table]`` set to ``value``."""
    start = toml.index(f"[{table}]\n") if table else 0
    head, tail = toml[:start], toml[start:]
    pattern = re.compile(rf"^{re.escape(key)} = .*$", re.M)
    if not pattern.search(tail):
        raise KeyError(key)
    return head + pattern.sub(lambda _: f"{key} = {value}", tail, count=1)


def _car(id: str, name: str, content, expect=(), **kw):
    """A case running ``simulate`` on fsg with the car file ``cars/<name>``."""
    writer = content if callable(content) else text(content)
    args = ["simulate", "--track", "fsg", "--car", f"{{dir}}/cars/{name}", "--no-plots"]
    return case(id, args, (name, *expect), [(f"cars/{name}", writer)], **kw)


def _key(
    id: str,
    key: str,
    value: str,
    table: str = "",
    expect=(),
    name: str | None = None,
    field: str | None = None,
):
    """A car file with one value changed; the error must name the dotted key (or ``field``)."""
    dotted = field or (f"{table}.{key}" if table else key)
    fname = name or f"{id.removeprefix('car-')}.toml"
    return _car(id, fname, replace_key(fsae_text(), key, value, table), (dotted, *expect))


def file_cases() -> list:
    base = fsae_text()
    gears = ", ".join(f"{3.0 - i * 0.0003:.4f}" for i in range(9000))
    torque_speed = ", ".join(str(1000 + 10 * i) for i in range(2000))
    torque_values = ", ".join("30" for _ in range(2000))
    return [
        _car("car-empty-file", "empty.toml", "", ["name is missing"]),
        _car(
            "car-invalid-toml",
            "syntax.toml",
            base.replace('mass = "335 kg"', "mass = = 3"),
            ["invalid TOML", "line 11"],
        ),
        _car("car-binary", "binary.toml", raw(garbage(1000, 21) + b"\0"), ["binary"]),
        _car(
            "car-latin1",
            "latin1.toml",
            text(base.replace("Representative", "Représentative"), "latin-1"),
            ["not UTF-8"],
        ),
        _car("car-utf16", "utf16.toml", text(base, "utf-16"), ["UTF-16"]),
        _car(
            "car-deep-array",
            "deeparray.toml",
            base + "\n[x]\ny = " + "[" * 3000 + "]" * 3000 + "\n",
            ["nested too deeply"],
        ),
        _car(
            "car-deep-tables",
            "deeptables.toml",
            base + "\n[" + ".".join(f"t{i}" for i in range(40)) + "]\nv = 1\n",
            ["nested"],
        ),
        _car("car-oversized", "huge.toml", sparse(300 * 1024), ["larger than"]),
        _car("car-folder", "folder.toml", folder("x.txt"), ["is a folder"]),
        _key("car-mass-wrong-dimension", "mass", '"3 m"', expect=["expected a mass"]),
        _key("car-mass-nan", "mass", "nan", expect=["finite"]),
        _key("car-mass-overflowing-float", "mass", "1e400", expect=["finite"]),
        _key("car-mass-huge-integer", "mass", "1" * 400, expect=["finite"]),
        _key("car-mass-digit-separator-text", "mass", '"1_000 kg"'),
        _key("car-mass-negative", "mass", "-5", expect=["between 30 and 10000"]),
        _key("car-mass-list", "mass", "[1, 2]"),
        _car(
            "car-unknown-key",
            "unknown.toml",
            base.replace('mass = "335 kg"', 'masss = "335 kg"'),
            ["masss", "not a known key"],
        ),
        _car(
            "car-unknown-table",
            "table.toml",
            base + "\n[turbo]\nboost = 1\n",
            ["turbo", "not a known key"],
        ),
        _car(
            "car-table-is-a-number",
            "chassis5.toml",
            base.replace("[chassis]\n", "chassis = 5\n[chassis_]\n", 1),
            [],
        ),
        _key(
            "car-name-escape", "name", '"\\u001b[31mred car"', expect=["control character", "ESC"]
        ),
        _key("car-name-newline", "name", '"two\\nlines"', expect=["control character"]),
        _key("car-name-bidi-override", "name", '"abc\\u202edcba"', expect=["control character"]),
        _key(
            "car-name-200k-characters",
            "name",
            '"' + "n" * 200_000 + '"',
            expect=["200000 characters"],
        ),
        _key("car-name-empty", "name", '"   "', expect=["empty"]),
        _key("car-name-number", "name", "5", expect=["string"]),
        _key(
            "car-description-too-long",
            "description",
            '"' + "d" * 600 + '"',
            expect=["more than the 500"],
        ),
        _key(
            "car-description-escape",
            "description",
            '"\\u001b]0;title\\u0007"',
            expect=["control character"],
        ),
        _key(
            "car-note-escape",
            "note",
            '"\\u001b[2J"',
            "engine.torque_curve",
            expect=["control character"],
        ),
        _key(
            "car-gears-9000",
            "gear_ratios",
            f"[{gears}]",
            "transmission",
            expect=["9000 items", "12"],
        ),
        _key(
            "car-gears-13",
            "gear_ratios",
            "[" + ", ".join(str(3 - i * 0.1) for i in range(13)) + "]",
            "transmission",
            expect=["13 items"],
        ),
        _key(
            "car-gears-increasing",
            "gear_ratios",
            "[1.0, 2.0, 3.0]",
            "transmission",
            expect=["strictly decreasing"],
        ),
        _key("car-gears-empty", "gear_ratios", "[]", "transmission", expect=["at least one"]),
        _key("car-gears-negative", "gear_ratios", "[2.0, -1.0]", "transmission"),
        _key(
            "car-torque-speeds-not-increasing",
            "speed",
            "[1500, 7000, 6000, 8500, 9000, 10000, 11000, 12000, 12500, 12900]",
            "engine.torque_curve",
            expect=["strictly increasing"],
        ),
        _key(
            "car-torque-length-mismatch",
            "torque",
            "[35.0, 35.0]",
            "engine.torque_curve",
            field="engine.torque_curve",
            expect=["10 speeds but 2 torques"],
        ),
        _key(
            "car-torque-negative",
            "torque",
            "[35.0, -35.0, 37.9, 43.9, 46.4, 42.5, 35.2, 28.8, 25.4, 22.7]",
            "engine.torque_curve",
        ),
        _key(
            "car-torque-nan",
            "torque",
            "[35.0, nan, 37.9, 43.9, 46.4, 42.5, 35.2, 28.8, 25.4, 22.7]",
            "engine.torque_curve",
            expect=["finite"],
        ),
        _car(
            "car-torque-2000-points",
            "torque2000.toml",
            replace_key(
                replace_key(base, "speed", f"[{torque_speed}]", "engine.torque_curve"),
                "torque",
                f"[{torque_values}]",
                "engine.torque_curve",
            ),
            ["engine.torque_curve", "2000 items"],
        ),
        _key(
            "car-torque-ends-below-rev-limit",
            "rev_limit",
            '"14000 rpm"',
            "engine",
            field="engine.torque_curve.speed",
            expect=["below rev_limit"],
        ),
        _key(
            "car-rev-limit-wrong-dimension",
            "rev_limit",
            '"7000 kg"',
            "engine",
            expect=["speed of rotation"],
        ),
        _key("car-rev-limit-hertz", "rev_limit", '"200 Hz"', "engine", expect=["ambiguous"]),
        _key("car-rev-limit-long-unit", "rev_limit", '"7000 ' + "x" * 500 + '"', "engine"),
        _key(
            "car-idle-above-rev-limit",
            "idle_speed",
            '"13000 rpm"',
            "engine",
            field="engine.rev_limit",
            expect=["above idle_speed"],
        ),
        _key("car-width-too-large", "width", '"5 m"', "chassis", expect=["between 0.3 and 3.5"]),
        _key("car-weight-distribution", "weight_dist_front", "1.5", "chassis"),
        _key("car-pressure-out-of-range", "pressure", '"999 psi"', "tire"),
        _key(
            "car-brakes-both",
            "max_decel",
            '"2.0 g0"\nmax_force = "9000 N"',
            "brakes",
            expect=["exactly one"],
            name="brakes-both.toml",
            field="brakes",
        ),
        _key("car-driven-axle", "driven_axle", '"middle"', "transmission"),
        _key("car-launch-speed", "launch_speed", '"100000 rpm"', "transmission"),
        _car(
            "car-grip-coefficients-100-rows",
            "grip100.toml",
            base.replace(
                "# grip_surface not set: no pressure/speed data for these tyres",
                '[tire.grip_surface]\nkind = "polynomial"\npressure_ref = "12 psi"\n'
                'speed_ref = 20\npressure_range = ["10 psi", "14 psi"]\n'
                "speed_range = [0, 40]\ncoefficients = [" + ", ".join(["[1.0]"] * 100) + "]\n",
            ),
            ["coefficients", "100 rows"],
        ),
        _car(
            "car-grip-surface-blows-up",
            "gripinf.toml",
            base.replace(
                "# grip_surface not set: no pressure/speed data for these tyres",
                '[tire.grip_surface]\nkind = "polynomial"\npressure_ref = "12 psi"\n'
                'speed_ref = 0.001\npressure_range = ["10 psi", "14 psi"]\n'
                "speed_range = [0, 40]\ncoefficients = [[1.0" + ", 0.0" * 62 + ", 1e300]]\n",
            ),
            ["grip_surface"],
        ),
    ]


def _set(id: str, *items: str, expect=(), track: str = "fsg", **kw):
    """``simulate`` on fsg with the fsae car and these ``--set`` items."""
    args = ["simulate", "--track", track, "--car", "fsae", "--no-plots"]
    for item in items:
        args += ["--set", item]
    return case(id, args, expect, **kw)


def set_cases() -> list:
    many = "[" + ", ".join(f"{3.0 - i * 0.002:.3f}" for i in range(1000)) + "]"
    huge = "[" + ", ".join(f"{3.0 - i * 0.0003:.4f}" for i in range(9000)) + "]"
    return [
        _set("set-no-equals", "mass", expect=["--set", "'mass'"]),
        _set("set-no-key", "=5", expect=["--set", "'=5'"]),
        _set("set-unknown-key", "masss=300", expect=["masss", "valid keys"]),
        _set("set-unknown-nested-key", "engine.turbo=1", expect=["engine.turbo"]),
        _set("set-wrong-unit", "mass=3 m", expect=["mass", "expected a mass", "mass=3 m"]),
        _set("set-nan", "mass=nan", expect=["mass", "finite"]),
        _set("set-overflow", "mass=1e400", expect=["mass", "finite"]),
        _set("set-digit-separator", "mass=1_000", expect=["mass=1_000", "'_'"]),
        _set("set-empty-value", "mass=", expect=["mass=", "no value"]),
        _set("set-negative", "mass=-1", expect=["mass", "between 30 and 10000"]),
        _set("set-word", "mass=abc", expect=["mass", "expected a mass"]),
        _set(
            "set-rev-limit-wrong-dimension",
            "engine.rev_limit=7000 kg",
            expect=["engine.rev_limit", "speed of rotation"],
        ),
        _set("set-table-to-number", "engine=5", expect=["engine"]),
        _set("set-value-into-value", "mass.unit=5", expect=["mass.unit", "not a table"]),
        _set("set-name-escape", "name=\x1b[31mred", expect=["name", "control character"]),
        _set("set-name-5000-characters", "name=" + "n" * 5000, expect=["name", "5000 characters"]),
        _set(
            "set-gears-1000",
            f"transmission.gear_ratios={many}",
            expect=["transmission.gear_ratios", "1000 items", "12"],
        ),
        _set(
            "set-gears-9000",
            f"transmission.gear_ratios={huge}",
            expect=["transmission.gear_ratios", "72000 characters"],
        ),
        _set(
            "set-gears-increasing",
            "transmission.gear_ratios=[1,2,3]",
            expect=["transmission.gear_ratios", "strictly decreasing"],
        ),
        _set(
            "set-gears-empty",
            "transmission.gear_ratios=[]",
            expect=["transmission.gear_ratios", "at least one"],
        ),
        _set(
            "set-car-too-wide-for-track",
            "chassis.width=3.4",
            expect=["fsg", "does not fit", "3.40 m"],
        ),
        _set("set-double-dot-key", "a..b=1", expect=["'a..b'", "dotted path"]),
        _set("set-deep-value", "mass=" + "[" * 3000 + "]" * 3000, expect=["mass"]),
        _set("set-pressure-out-of-range", "tire.pressure=999 psi", expect=["tire.pressure"]),
        _set("set-idle-too-fast", "engine.idle_speed=100000rpm", expect=["engine.idle_speed"]),
        _set("set-newline-in-value", "mass=\n5", expect=["mass", "one line"]),
        _set("set-escape-in-key", "ma\x1bss=5", expect=["ma\\x1bss", "dotted path"]),
        _set("set-101-overrides", *["mass=300kg"] * 101, expect=["101 overrides"]),
        _set(
            "set-description-bidi",
            "description=\u202eevil",
            expect=["description", "control character"],
        ),
        _set("set-long-key", "k" * 300 + "=1", expect=["300 characters"]),
    ]


def cases() -> list:
    return file_cases() + set_cases()
