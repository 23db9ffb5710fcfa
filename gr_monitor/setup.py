import glob

from setuptools import setup

package_name = "gr_monitor"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", sorted(glob.glob("launch/*.launch.py") + glob.glob("launch/*.launch.xml"))),
        ("share/" + package_name + "/config", sorted(glob.glob("config/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="grstab maintainers",
    maintainer_email="grstab@example.com",
    description="Online ground-resonance stability monitor, bag recorder and player.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "gr_monitor_node = gr_monitor.monitor_node:main",
            "gr_recorder_node = gr_monitor.recorder_node:main",
            "gr_player_node = gr_monitor.player_node:main",
            "gr_foxglove_bridge = gr_monitor.foxglove_bridge:main",
        ]
    },
)
