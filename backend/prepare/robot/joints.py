"""A quadruped's 12 joints and the 36-signal order used everywhere.

Canonical joint names are Menagerie's Spot's (``fl_hx`` ... ``hr_kn``), for every robot
(:mod:`prepare.robot.robots`): legs front-left,
front-right, hind-left, hind-right; each with hip x (abduction), hip y and knee.
A signal is ``<joint>.<kind>`` with kind position [rad], velocity [rad/s] or
effort [N m]. The order is kind-major::

    SIGNALS[0:12]  = positions of JOINTS
    SIGNALS[12:24] = velocities of JOINTS
    SIGNALS[24:36] = efforts of JOINTS

Names from the Spot SDK (``fl.hx``), the Spot ROS drivers (``front_left_hip_x``,
``front_left_knee``, optionally namespaced ``spot/...``), Menagerie and Unitree
(``FR_hip_joint``, ``FR_thigh``, ``RL_calf``) map without configuration; other names need a
joint map (see :func:`load_joint_map`).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Literal, get_args

from prepare.errors import BadRequest

# the robot of every run and model made before robots were told apart (prepare.robot.robots)
DEFAULT_ROBOT = "boston_dynamics_spot"
Leg = Literal["fl", "fr", "hl", "hr"]  # the one declaration of the legs, in signal order
LEGS: tuple[str, ...] = get_args(Leg)
_PARTS: tuple[str, ...] = ("hx", "hy", "kn")
JOINTS: tuple[str, ...] = tuple(f"{leg}_{part}" for leg in LEGS for part in _PARTS)
KINDS: tuple[str, ...] = ("position", "velocity", "effort")
SIGNALS: tuple[str, ...] = tuple(f"{j}.{k}" for k in KINDS for j in JOINTS)


# A block of samples is (..., 36) in SIGNALS order: the 12 positions, velocities, efforts.
def positions(block):
    """The 12 joint positions [rad] of a (..., 36) block, in JOINTS order (a view)."""
    return block[..., 0:12]


def velocities(block):
    """The 12 joint velocities [rad/s] of a (..., 36) block, in JOINTS order (a view)."""
    return block[..., 12:24]


def efforts(block):
    """The 12 joint efforts [N m] of a (..., 36) block, in JOINTS order (a view)."""
    return block[..., 24:36]


def knee_efforts(block):
    """The 4 knee efforts [N m] of a (..., 36) block, legs in LEGS order (a view)."""
    return block[..., 26:36:3]


_ROS_LEG = {
    "front_left": "fl",
    "front_right": "fr",
    "rear_left": "hl",
    "rear_right": "hr",
    "hind_left": "hl",
    "hind_right": "hr",
}
_ROS_PART = {"hip_x": "hx", "hip_y": "hy", "knee": "kn"}

_ALIASES: dict[str, str] = {}
for _leg in LEGS:
    for _part in _PARTS:
        _ALIASES[f"{_leg}_{_part}"] = f"{_leg}_{_part}"  # Menagerie; SDK "fl.hx" normalises here
for _ros_leg, _leg in _ROS_LEG.items():
    for _ros_part, _part in _ROS_PART.items():
        _ALIASES[f"{_ros_leg}_{_ros_part}"] = f"{_leg}_{_part}"
_SPOT_NAMES = frozenset(_ALIASES)
# Unitree's names (FR_hip_joint in its URDF and MJCF, FR_hip in its SDK and CSV exports,
# JointPosFR_hip once the CSV reader took its kind off): legs FL FR RL RR, hip thigh calf
UNITREE_LEGS = {"FL": "fl", "FR": "fr", "RL": "hl", "RR": "hr"}
UNITREE_PARTS = {"hip": "hx", "thigh": "hy", "calf": "kn"}
for _u_leg, _leg in UNITREE_LEGS.items():
    for _u_part, _part in UNITREE_PARTS.items():
        _ALIASES[f"{_u_leg.lower()}_{_u_part}"] = f"{_leg}_{_part}"


def _normalise(name: str) -> str:
    name = name.strip().lower().rsplit("/", 1)[-1]  # drop a ROS namespace like "spot/"
    name = re.sub(r"[.\-\s]+", "_", name)
    return re.sub(r"_joint$", "", name)


def canonical_joint(name: str, joint_map: dict[str, str] | None = None) -> str | None:
    """The canonical joint for a name from a log, or ``None`` when no known robot uses it.

    >>> canonical_joint("fl.hx"), canonical_joint("spot/rear_right_knee")
    ('fl_hx', 'hr_kn')
    >>> canonical_joint("arm0.sh0") is None
    True
    >>> canonical_joint("FR_calf", {"FR_calf": "fr_kn"})
    'fr_kn'
    """
    if joint_map and name in joint_map:
        return joint_map[name]
    return _ALIASES.get(_normalise(name))


def naming_scheme(name: str) -> str | None:
    """Whose naming a log's joint name is: ``"spot"`` (the SDK's, the ROS drivers' and
    Menagerie's), ``"unitree"``, or None (a name a joint map must give).

    >>> naming_scheme("front_left_knee"), naming_scheme("FR_calf_joint"), naming_scheme("j0")
    ('spot', 'unitree', None)
    """
    key = _normalise(name)
    if key not in _ALIASES:
        return None
    return "spot" if key in _SPOT_NAMES else "unitree"


def signal_index(joint: str, kind: str) -> int:
    """Column of ``<joint>.<kind>`` in the 36-signal order."""
    return KINDS.index(kind) * len(JOINTS) + JOINTS.index(joint)


def load_joint_map(path: Path) -> dict[str, str]:
    """Read a joint map: a JSON object ``{"<name in the log>": "<canonical joint>"}``.

    Values may use any spelling :func:`canonical_joint` understands (``fl_hx``,
    ``fl.hx``, ``front_left_hip_x``). Raises :class:`ValueError` naming the bad entry.
    """
    try:
        raw = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadRequest(
            f"joint map {path}: cannot read it as JSON ({exc})", path=str(path)
        ) from None
    return parse_joint_map(raw, source=f"joint map {path}")


def parse_joint_map(raw: object, *, source: str = "joint map") -> dict[str, str]:
    """Validate a decoded joint map (see :func:`load_joint_map`)."""
    if not isinstance(raw, dict) or not all(isinstance(v, str) for v in raw.values()):
        raise BadRequest(f"{source}: expected a JSON object of name -> joint strings")
    result = {}
    for name, target in raw.items():
        joint = canonical_joint(target)
        if joint is None:
            raise BadRequest(
                f"{source}: {name!r} -> {target!r}, but {target!r} is not "
                f"a Spot joint; expected one of {', '.join(JOINTS)}"
            )
        result[str(name)] = joint
    return result
