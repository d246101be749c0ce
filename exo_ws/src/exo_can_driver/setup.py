from glob import glob

from setuptools import find_packages, setup

package_name = "exo_can_driver"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["config/*.yaml", "config/*.eds", "config/drives/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("exo_can_driver/config/*.*")),
        ("share/" + package_name + "/config/drives", glob("exo_can_driver/config/drives/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="exo suite developers",
    maintainer_email="dev@exo.invalid",
    description="CANopen CiA 402 driver of the hip and knee motor-reduction modules over SocketCAN.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "can_driver_node = exo_can_driver.can_driver_node:main",
    ]},
)
