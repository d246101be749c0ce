from glob import glob

from setuptools import find_packages, setup

package_name = "exo_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("exo_common/config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="exo suite developers",
    maintainer_email="dev@exo.invalid",
    description="Shared runtime, contract and graph profile of the exo suite's nodes.",
    license="Apache-2.0",
    tests_require=["pytest"],
)
