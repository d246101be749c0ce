from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

package_name = "exo_panel"
UPLOT = ["node_modules/uplot/dist/uPlot.iife.min.js", "node_modules/uplot/dist/uPlot.min.css"]
missing = [f for f in UPLOT if not (Path(__file__).parent / f).is_file()]
if missing:
    raise SystemExit(f"exo_panel: {', '.join(missing)} missing: run 'npm ci' in {Path(__file__).parent} first "
                     "(scripts/bootstrap does)")

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("exo_panel/config/*.yaml")),
        ("share/" + package_name + "/web", glob("web/*.html") + glob("web/*.js") + glob("web/*.css")),
        ("share/" + package_name + "/web/vendor", UPLOT),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="exo suite developers",
    maintainer_email="dev@exo.invalid",
    description="Operator panel of the exo suite (web page and HTTP API).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": ["exo_panel = exo_panel.panel_node:main"]},
)
