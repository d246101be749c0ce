from glob import glob

from setuptools import find_packages, setup

package_name = "exo_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("exo_control/config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="exo suite developers",
    maintainer_email="dev@exo.invalid",
    description="Controller of the exoskeleton: joint references to motor commands through the knee linkage map, with limits and safety states.",
    license="Apache-2.0",
    tests_require=["pytest"],
    # no executable of its own: the controller runs in the CAN driver's cycle, composed by
    # exo_bringup's control_process (ros2 run exo_bringup control_process)
    entry_points={"console_scripts": []},
)
