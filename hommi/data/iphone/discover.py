"""Find the recordings under an export folder and group them: one ``Demonstration`` per shared name prefix (one
recording per phone), each gripper side linked to its gripper-calibration recording (``gripperCalibrationRunName``),
and every side its JSON lists in ``sidesPresent`` checked to be there. Problems are collected per group (the ingest
reports them and goes on with the others), never raised for the whole folder.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from hommi.data.iphone.layout import GRIPPER_SIDES, SIDES, RecordingName


@dataclass
class Demonstration:
    prefix: str
    session: str
    sides: dict[str, Path]  # side -> JSON path
    calibrations: dict[str, Path] = field(default_factory=dict)  # gripper side -> calibration JSON path
    sides_present: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


@dataclass
class Discovery:
    root: Path
    demonstrations: list[Demonstration]
    calibrations: dict[str, Path]  # calibration recording name -> JSON path
    ignored: list[str]  # files that are not recordings (with why)


def _read_keys(path: Path) -> dict:
    try:
        d = json.loads(path.read_bytes())
        return d if isinstance(d, dict) else {}
    except (OSError, ValueError):
        return {}


def discover(root: str | Path) -> Discovery:
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: export folder does not exist")
    groups: dict[str, dict[str, Path]] = {}
    calibrations: dict[str, Path] = {}
    ignored: list[str] = []
    for p in sorted(root.rglob("*.json")):
        name = RecordingName.parse(p.name[: -len(".json")])
        if name is None:
            ignored.append(f"{p}: not an iPhUMI recording name")
            continue
        if name.kind == "grippercalibration":
            calibrations[name.name] = p
            continue
        sides = groups.setdefault(name.prefix, {})
        if name.side in sides:
            ignored.append(f"{p}: second copy of {name.name} (using {sides[name.side]})")
            continue
        sides[name.side] = p

    demos: list[Demonstration] = []
    for prefix, sides in sorted(groups.items()):
        session = RecordingName.parse(f"{prefix}_left").session  # type: ignore[union-attr]
        d = Demonstration(prefix, session, dict(sorted(sides.items(), key=lambda kv: SIDES.index(kv[0]))))
        listed: set[str] = set()
        for side, p in d.sides.items():
            keys = _read_keys(p)
            sp = keys.get("sidesPresent") or []
            listed.update(sp)
            if side in GRIPPER_SIDES:
                cal = str(keys.get("gripperCalibrationRunName") or "")
                cal_path = _find_calibration(cal, side, calibrations)
                if cal_path is None:
                    d.problems.append(
                        f"{p}: gripper calibration recording {cal!r} for the {side} gripper is not in the export"
                    )
                else:
                    d.calibrations[side] = cal_path
        d.sides_present = [s for s in SIDES if s in listed] or list(d.sides)
        missing = [s for s in d.sides_present if s not in d.sides]
        if missing:
            d.problems.append(f"{prefix}: sidesPresent lists {d.sides_present} but {missing} missing from the export")
        demos.append(d)
    return Discovery(root, demos, calibrations, ignored)


def _find_calibration(run_name: str, side: str, calibrations: dict[str, Path]) -> Path | None:
    """The app stores the calibration's full recording name (with its side); older exports may omit the side."""
    if not run_name:
        return None
    if run_name in calibrations:
        return calibrations[run_name]
    base = run_name
    for s in SIDES:
        base = base.removesuffix(f"_{s}")
    return calibrations.get(f"{base}_{side}")


__all__ = ["Demonstration", "Discovery", "discover"]
