from glob import glob

from setuptools import find_packages, setup

package_name = "exo_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.py")),
        ("share/" + package_name + "/config", glob("exo_bringup/config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="exo suite developers",
    maintainer_email="dev@exo.invalid",
    description="Bring-up of the exo suite and the simulated walk.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "exo-bringup = exo_bringup.bringup:main",
        "control_process = exo_bringup.control_process:main",
        "exo-demo = exo_bringup.demo:main",
        "recorder = exo_bringup.recorder_node:main",
        "exo-bag = exo_bringup.bag_cli:main",
        "exo-plot = exo_bringup.bag_plot:main",
        "exo-monitor = exo_bringup.monitor:main",
    ]},
)
