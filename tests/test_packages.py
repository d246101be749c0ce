"""Every package in exo_ws/src is a standard ament_python package that colcon can build and whose
console scripts this project's install put in .venv/bin."""
import configparser
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "exo_ws" / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").exists())
BIN = Path(sys.executable).parent


def test_the_design_card_layout_is_there():
    assert {"exo_model", "exo_control", "exo_can_driver"} <= set(PACKAGES)


@pytest.mark.parametrize("pkg", PACKAGES)
def test_ament_python_package(pkg):
    root = SRC / pkg
    xml = ET.parse(root / "package.xml").getroot()
    assert xml.get("format") == "3"
    assert xml.findtext("name") == pkg
    assert xml.find("export/build_type").text == "ament_python"
    assert (root / "resource" / pkg).is_file()
    assert (root / pkg / "__init__.py").is_file()
    cfg = configparser.ConfigParser()
    cfg.read(root / "setup.cfg")
    # colcon installs executables where `ros2 run <pkg> <exe>` looks for them
    assert cfg["install"]["install_scripts"] == f"$base/lib/{pkg}"
    assert cfg["develop"]["script_dir"] == f"$base/lib/{pkg}"
    setup_py = (root / "setup.py").read_text()
    assert re.search(rf'package_name = "{pkg}"', setup_py)
    assert "share/ament_index/resource_index/packages" in setup_py


@pytest.mark.parametrize("pkg", PACKAGES)
def test_console_scripts_are_installed(pkg):
    setup_py = (SRC / pkg / "setup.py").read_text()
    for exe, module, func in re.findall(r'"([\w-]+) = ([\w.]+):(\w+)"', setup_py):
        path = BIN / exe
        assert path.is_file(), f"{exe} missing from {BIN}: run ./scripts/test or ./scripts/demo to install"
        out = subprocess.run([sys.executable, "-c", f"import {module}; assert callable({module}.{func})"],
                             capture_output=True, text=True, timeout=60,
                             env={**os.environ, "PYTHONWARNINGS": "ignore"})
        assert out.returncode == 0, out.stderr


def test_exo_model_cli_answers_help():
    out = subprocess.run([str(BIN / "exo-model"), "report", "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--speed" in out.stdout
