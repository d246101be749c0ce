"""Every import of each package is declared in its package.xml with a valid rosdep key, so that
``rosdep install --from-paths exo_ws/src`` brings all it needs on the exo computer: the imports of
the package's modules (its launch files and tools too) as exec_depend (or depend), those of its
tests as exec_depend or test_depend. Imports are read by AST (inside functions too); the keys come
from KEYS below, checked by hand against ros/rosdistro (rosdep/base.yaml, rosdep/python.yaml and
jazzy/distribution.yaml, 2026-08 snapshot). Every key a package.xml declares must be one of them
or a package of this workspace."""
import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "exo_ws" / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").exists())

#: import name -> rosdep key
KEYS = {
    # ROS 2 Jazzy packages (jazzy/distribution.yaml)
    **{m: m for m in ("rclpy", "std_msgs", "sensor_msgs", "trajectory_msgs", "diagnostic_msgs", "std_srvs",
                      "lifecycle_msgs", "rcl_interfaces", "builtin_interfaces", "ament_index_python", "launch",
                      "launch_ros")},
    # Debian/Ubuntu packages (rosdep/python.yaml)
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "matplotlib": "python3-matplotlib",
    "can": "python3-can", "aiohttp": "python3-aiohttp", "ruamel": "python3-ruamel.yaml", "pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis", "selenium": "python3-selenium",
    # pip keys (rosdep/python.yaml): on Ubuntu 24.04 rosdep needs PIP_BREAK_SYSTEM_PACKAGES=1 for them
    "canopen": "canopen-pip", "rosbags": "python3-rosbags-pip",
    "mcap": "mcap-ros2-support", "mcap_ros2": "mcap-ros2-support",   # the pip package mcap-ros2-support brings mcap
}
#: keys declared for what is not a Python import: the panel's npm build, the browser its tests drive
OTHER_KEYS = {"npm", "chromedriver", "chromium-browser"}


def imports(files) -> set[str]:
    """Top-level module names the files import (absolute imports; the standard library left out)."""
    names = set()
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"), str(f))):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {"__future__"}


def sources(pkg: str, part: str) -> list[Path]:
    root = SRC / pkg
    if part == "test":
        return sorted((root / "test").rglob("*.py"))
    return sorted(f for d in (root / pkg, root / "launch", root / "tools") for f in d.rglob("*.py"))


def declared(pkg: str) -> dict[str, set[str]]:
    xml = ET.parse(SRC / pkg / "package.xml").getroot()
    tags = lambda *names: {e.text.strip() for n in names for e in xml.findall(n)}  # noqa: E731
    return {"run": tags("exec_depend", "depend"), "test": tags("exec_depend", "depend", "test_depend"),
            "all": tags("exec_depend", "depend", "test_depend", "build_depend", "buildtool_depend")}


def key_of(module: str, pkg: str, part: str) -> str:
    if module in PACKAGES:
        return module
    assert module in KEYS, f"{pkg} ({part}) imports {module}: add its rosdep key to KEYS in {Path(__file__).name}"
    return KEYS[module]


@pytest.mark.parametrize("pkg", PACKAGES)
@pytest.mark.parametrize("part", ["run", "test"])
def test_every_import_is_declared(pkg, part):
    need = {key_of(m, pkg, part) for m in imports(sources(pkg, part)) if m != pkg}
    missing = sorted(need - declared(pkg)[part])
    tag = "exec_depend" if part == "run" else "test_depend (or exec_depend)"
    assert not missing, f"{pkg}/package.xml lacks {tag} {missing}"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_every_declared_key_is_valid(pkg):
    valid = set(KEYS.values()) | OTHER_KEYS | set(PACKAGES) | {"ament_python"}
    unknown = sorted(declared(pkg)["all"] - valid)
    assert not unknown, f"{pkg}/package.xml: {unknown} are no rosdep keys known here (see KEYS)"
