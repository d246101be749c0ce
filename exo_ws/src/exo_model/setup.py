from glob import glob

from setuptools import find_packages, setup

package_name = "exo_model"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tools"]),
    # The parameter file and data travel inside the Python package (the library loads them with
    # importlib.resources) and are also installed to share/ for --params-file on a ROS install.
    package_data={package_name: ["config/*.yaml", "data/*.csv", "data/*.md"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("exo_model/config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="exo suite developers",
    maintainer_email="dev@exo.invalid",
    description="Models of the exoskeleton (kinematics, knee linkage, dynamics, gait, requirements).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "exo-model = exo_model.report:main",
            "model_node = exo_model.model_node:main",
        ],
    },
)
