import glob

from setuptools import setup

package_name = "gr_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob.glob("config/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="grstab maintainers",
    maintainer_email="grstab@example.com",
    description="Helicopter ground-resonance simulator node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["gr_sim_node = gr_sim.sim_node:main"]},
)
