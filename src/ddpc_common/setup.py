from setuptools import find_packages, setup

package_name = "ddpc_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ddpc developers",
    maintainer_email="dev@ddpc.invalid",
    description="Shared by the ddpc nodes: topic contract, parameters, the rclpy node base and executor.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
