"""Read a ROS 2 parameter file (``/**: ros__parameters: ...``) outside ROS (rclpy-free).

Each package keeps its facts in one such file under its ``config/`` so that its node reads it with
``--ros-args --params-file`` and its library reads the very same file through ``load``. A nested
mapping is what ROS makes of it: parameter names with dots (``flatten``: ``gait.speed_m_s``). The
file's comments describe its keys (``descriptions``): the nodes' parameter descriptors take their
text from there, so a key is described in one place.
"""
from __future__ import annotations

import functools
import re
from importlib import resources
from pathlib import Path

import yaml


def package_config(package: str, name: str) -> Path:
    """Path of ``config/<name>`` inside the Python package ``package`` (installed as package data)."""
    return Path(str(resources.files(package) / "config" / name))


def load(path: str | Path) -> dict:
    """The ``ros__parameters`` mapping of the parameter file at ``path`` (cached: treat as read-only)."""
    return _load_cached(str(path))


@functools.lru_cache(maxsize=16)
def _load_cached(path: str) -> dict:
    with open(path, encoding="utf-8") as fh:
        doc = yaml.safe_load(fh)
    try:
        return doc["/**"]["ros__parameters"]
    except (KeyError, TypeError):
        raise ValueError(f"{path}: expected a ROS 2 parameter file with a '/**: ros__parameters:' "
                         "section") from None


def flatten(p: dict, prefix: str = "") -> dict:
    """Nested mapping -> ROS parameter names with dots ({'gait': {'speed_m_s': 0.8}} -> {'gait.speed_m_s': 0.8})."""
    out = {}
    for k, v in p.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def unflatten(flat: dict) -> dict:
    """ROS parameter names with dots -> the nested mapping (``flatten``'s inverse)."""
    out: dict = {}
    for k, v in flat.items():
        d = out
        *parents, leaf = k.split(".")
        for part in parents:
            d = d.setdefault(part, {})
        d[leaf] = v
    return out


# a unit given by the end of a key (the files' convention), longest first; a key without one takes
# its parent's (link_lengths_m.foot_ankle is in m)
UNITS = (("_Nms_per_rad", "N m s/rad"), ("_Nm_per_rad", "N m/rad"), ("_N_per_kg", "N/kg"), ("_rad_s", "rad/s"),
         ("_m_s", "m/s"), ("_Nm", "N m"), ("_deg", "deg"), ("_hz", "Hz"), ("_kg", "kg"), ("_m", "m"), ("_s", "s"))


def unit_of(name: str) -> str:
    """The unit of parameter ``name`` by the suffix of its last component that has one ('' = none)."""
    for part in reversed(name.split(".")):
        for suffix, unit in UNITS:
            if part.endswith(suffix):
                return unit
    return ""


_KEY = re.compile(r"(?P<key>/\*\*|[A-Za-z_][A-Za-z0-9_]*):(?=\s|$)(?P<rest>.*)")
_WRAPPERS = ("/**", "ros__parameters")


def _split_comment(rest: str) -> tuple[str, int]:
    """(value text, index of the comment's '#' in ``rest`` or -1): a '#' after blank, outside quotes."""
    quote = ""
    for i, ch in enumerate(rest):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or rest[i - 1].isspace()):
            return rest[:i].strip(), i
    return rest.strip(), -1


def descriptions(path: str | Path) -> dict:
    """Parameter name (dots) -> the file's text for it: the comment after the key (with the comment
    lines below it aligned with it), else the comment lines right above the key, else its parent
    mapping's text ('' if none). Lists written over several lines are skipped over."""
    return dict(_descriptions_cached(str(path)))


@functools.lru_cache(maxsize=16)
def _descriptions_cached(path: str) -> tuple:
    text: dict[str, str] = {}
    stack: list[tuple[int, str]] = []       # (indent, key) of the mappings around the line
    above: list[str] = []                   # comment lines right above the next key
    last: tuple[str, int] | None = None     # (name, column of its comment) for continued comments
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    for line in lines:
        body = line.lstrip()
        indent = len(line) - len(body)
        if not body:
            above, last = [], None
            continue
        if body.startswith("#"):
            if last is not None and indent == last[1]:
                text[last[0]] += " " + body[1:].strip()
            else:
                above.append(body[1:].strip())
                last = None
            continue
        m = _KEY.match(body)
        if m is None:                        # the rest of a flow list spread over lines
            continue
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path_keys = [k for _, k in stack if k not in _WRAPPERS] + [m["key"]]
        value, hash_at = _split_comment(m["rest"])
        name = ".".join(path_keys)
        if m["key"] not in _WRAPPERS:
            text[name] = m["rest"][hash_at + 1:].strip() if hash_at >= 0 else " ".join(above)
        last = (name, indent + len(m["key"]) + 1 + hash_at) if hash_at >= 0 else None
        above = []
        if not value:
            stack.append((indent, m["key"]))
    for name in sorted(text):                # a key without text: its parent's (parents sort first)
        if not text[name] and "." in name:
            text[name] = text.get(name.rsplit(".", 1)[0], "")
    return tuple(text.items())
