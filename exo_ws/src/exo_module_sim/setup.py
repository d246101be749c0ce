from setuptools import find_packages, setup

package_name = "exo_module_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="exo suite developers",
    maintainer_email="dev@exo.invalid",
    description="Emulated hip and knee modules (CiA 402 slaves with a leg plant) for HIL tests and the simulated walk.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "module_emulator = exo_module_sim.module_emulator_node:main",
    ]},
)
