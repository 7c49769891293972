from glob import glob

from setuptools import find_packages, setup

package_name = "ddpc_experiment"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["bench/*.json"]},  # the benchmark's baseline figures
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),  # the shipped scenarios as params files
    ],
    install_requires=["setuptools"],
    extras_require={"peers": ["do-mpc==5.1.2", "casadi==3.8.2"],  # ddpc.py compare's true-model NMPC
                    "console": ["nicegui==4.2.0"]},  # ddpc console (requirements-console.txt pins the rest)
    zip_safe=True,
    maintainer="ddpc developers",
    maintainer_email="dev@ddpc.invalid",
    description="The paper's three-tank experiment: scenario, in-process closed loop, metrics.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["ddpc_container = ddpc_experiment.stack.container:main",
                                      "ddpc = ddpc_experiment.cli:main",
                                      "ddpc_console = ddpc_experiment.console.app:main"]},
)
