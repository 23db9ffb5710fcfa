"""The grstab core as a colcon (ament_python) package of the workspace.

The sources are the repository's top-level ``grstab/`` (``grstab`` here is a symlink to it), the
same ones ``pip install -e .`` (pyproject.toml) puts into the venv; this package makes them a ROS
package that ``gr_sim`` and ``gr_monitor`` declare (``<exec_depend>grstab</exec_depend>``), so
that ``rosdep install`` + ``colcon build`` + ``ros2 run`` work on an apt-installed Jazzy.
"""
from setuptools import find_packages, setup

package_name = "grstab"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["grstab", "grstab.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="grstab maintainers",
    maintainer_email="grstab@example.com",
    description="Ground-resonance stability analysis core.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["grstab = grstab.cli:main"]},
)
