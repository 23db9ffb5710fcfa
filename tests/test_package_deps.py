"""Each package.xml declares what its package uses, by real rosdep keys, and nothing else.

What a package uses: the third-party imports of its Python files (ast; for ``grstab`` the core
``grstab/`` its sources link to, plus the message packages of the topic table, which the nodes
import by name), what its launch files start and find (``Node(package=...)``,
``FindPackageShare``, ``<node pkg=...>``, ``$(find-pkg-share ...)``, the launch front-ends), and
for the message package the packages its field types name. Every such import maps to a key by the
explicit tables below; every key must be in ``tests/rosdep_keys.txt``, the list checked in the
ros/rosdistro rosdep database (no network here). What has no key is installed by the apt install's
pip step (docs/install.md), pinned to requirements.lock.
"""
import ast
import os
import pathlib
import re
import shutil
import sys
import xml.etree.ElementTree as ET

import pytest
from catkin_pkg.package import parse_package

from grstab import outputs

ROOT = pathlib.Path(__file__).resolve().parents[1]
WORKSPACE_SRC = ROOT / "ros2_ws" / "src"

IMPORT_KEYS = {  # import name -> rosdep key, where the two differ (a ROS package's key is its name)
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "yaml": "python3-yaml",
    "mcap_ros2": "mcap-ros2-support",
}
PIP_ONLY = {  # import name -> the PyPI requirement that installs it: no rosdep key (the apt install's pip step)
    "mcap": "mcap",
    "lz4": "mcap",  # mcap's own requirements
    "zstandard": "mcap",
    "dask": "dask",
    "distributed": "distributed",
    "pyarrow": "pyarrow",
    "foxglove": "foxglove-sdk",  # gr_foxglove_bridge
}
OPTIONAL_LAUNCH_PACKAGES = {  # started only when asked for, so not an exec_depend (docs/launch.md)
    "diagnostic_aggregator": "aggregator:=true, which refuses in one line when it is not installed",
}
BUILD_TOOL_KEYS = {  # what the build type itself needs, used by no import
    "ament_python": set(),
    "ament_cmake": {"ament_cmake", "rosidl_default_generators", "rosidl_default_runtime"},
}
LOOKUP_CALLS = {"FindPackageShare", "FindPackagePrefix", "get_package_share_directory", "get_package_prefix"}
XML_PACKAGE_REFERENCE = re.compile(r"\$\(find-pkg-(?:share|prefix) ([A-Za-z0-9_]+)\)")


def verified_keys() -> set[str]:
    lines = (ROOT / "tests" / "rosdep_keys.txt").read_text(encoding="utf-8").splitlines()
    return {line.split()[0] for line in lines if line.strip() and not line.startswith("#")}


def package_dirs() -> dict[str, pathlib.Path]:
    """The workspace's packages by name (ros2_ws/src/<name>, symlinks resolved)."""
    return {parse_package(xml).name: xml.parent.resolve() for xml in WORKSPACE_SRC.glob("*/package.xml")}


def manifest(package_dir: pathlib.Path):
    """package.xml as rosdep and colcon read it (catkin_pkg; ``<depend>`` counts as build and exec)."""
    package = parse_package(package_dir / "package.xml")
    package.validate()
    return package


def keys_of(dependencies) -> set[str]:
    return {dependency.name for dependency in dependencies}


def python_files(package_dir: pathlib.Path):
    """The package's Python files, through its symlinks (grstab's sources), without setup.py (the
    ament_python build script)."""
    for folder, _, names in os.walk(package_dir, followlinks=True):
        for name in names:
            if name.endswith(".py") and not (name == "setup.py" and pathlib.Path(folder) == package_dir):
                yield pathlib.Path(folder) / name


def used(package_dir: pathlib.Path) -> dict[str, str]:
    """What the package uses: rosdep key or pip requirement ("pip:<name>") -> where (one example)."""
    name = manifest(package_dir).name
    uses: dict[str, str] = {}

    def use(module: str, where: str):
        if module in sys.stdlib_module_names or module == name:
            return
        if module in PIP_ONLY:
            uses.setdefault(f"pip:{PIP_ONLY[module]}", where)
        elif module in IMPORT_KEYS:
            uses.setdefault(IMPORT_KEYS[module], where)
        elif module not in OPTIONAL_LAUNCH_PACKAGES:
            uses.setdefault(module, where)

    for path in python_files(package_dir):
        where = str(path.relative_to(package_dir))
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    use(alias.name.split(".")[0], where)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                use(node.module.split(".")[0], where)
            elif isinstance(node, ast.Call):  # packages a launch file starts or looks up
                callee = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
                named = [kw.value for kw in node.keywords if kw.arg == "package"]
                named += node.args[:1] if callee in LOOKUP_CALLS else []
                for value in named:
                    if isinstance(value, ast.Constant) and isinstance(value.value, str):
                        use(value.value, where)
    for path in sorted(package_dir.glob("launch/*.launch.xml")):
        where = str(path.relative_to(package_dir))
        use("launch_xml", where)  # the XML front-end
        text = path.read_text(encoding="utf-8")
        for element in ET.fromstring(text).iter():
            if element.tag == "node":
                use("launch_ros", where)  # <node> is launch_ros's tag
            if "pkg" in element.attrib:
                use(element.attrib["pkg"], where)
        for package in XML_PACKAGE_REFERENCE.findall(text):
            use(package, where)
    if name == "grstab":  # the nodes import the topic and service tables' types by name (grstab.ros.topics)
        for topic in outputs.TOPICS.values():
            use(topic.type_name.split("/")[0], "grstab/outputs.py TOPICS")
        for service in outputs.SERVICES.values():
            use(service.type_name.split("/")[0], "grstab/outputs.py SERVICES")
    for path in sorted(package_dir.glob("msg/*.msg")) + sorted(package_dir.glob("srv/*.srv")):
        for line in path.read_text(encoding="utf-8").splitlines():
            field = line.split("#", 1)[0].split()
            if field and field[0] != "---" and "/" in field[0]:
                use(field[0].split("/")[0], str(path.relative_to(package_dir)))
    return uses


def problems(package_dir: pathlib.Path, workspace: set[str], keys: set[str]) -> list[str]:
    """What is wrong with the package.xml of ``package_dir``, one line each."""
    package = manifest(package_dir)
    at_run_time = keys_of(package.exec_depends)
    all_declared = at_run_time | keys_of(package.build_depends + package.buildtool_depends + package.test_depends
                                         + package.build_export_depends + package.buildtool_export_depends)
    build_type = package.get_build_type()
    uses = used(package_dir)
    found = []
    for key, where in sorted(uses.items()):
        if key.startswith("pip:"):
            continue
        if key not in workspace and key not in keys:
            found.append(f"{where} uses {key}, which is neither a verified rosdep key (tests/rosdep_keys.txt) nor "
                         f"in IMPORT_KEYS / PIP_ONLY")
        elif key not in at_run_time:
            found.append(f"{where} uses {key}, which package.xml does not declare (exec_depend or depend)")
    for key in sorted(all_declared):
        if key not in workspace and key not in keys:
            found.append(f"package.xml declares {key}, which is not a verified rosdep key (tests/rosdep_keys.txt)")
        elif key not in uses and key not in BUILD_TOOL_KEYS[build_type] and key not in OPTIONAL_LAUNCH_PACKAGES:
            found.append(f"package.xml declares {key}, which nothing in the package uses")
    return found


@pytest.fixture(scope="module")
def workspace():
    return package_dirs()


def test_the_workspace_has_the_four_packages(workspace):
    assert set(workspace) == {"grstab", "gr_sim", "gr_monitor", "gr_stability_msgs"}


@pytest.mark.parametrize("name", ["grstab", "gr_sim", "gr_monitor", "gr_stability_msgs"])
def test_package_xml_matches_the_code(workspace, name):
    assert problems(workspace[name], set(workspace), verified_keys()) == []


def test_messages_depend_as_the_cmake_file_says(workspace):
    cmake = (workspace["gr_stability_msgs"] / "CMakeLists.txt").read_text(encoding="utf-8")
    dependencies = set(re.search(r"DEPENDENCIES([^)]*)\)", cmake).group(1).split())
    field_packages = set(used(workspace["gr_stability_msgs"]))
    package = manifest(workspace["gr_stability_msgs"])
    assert dependencies == field_packages <= keys_of(package.build_depends) & keys_of(package.exec_depends)


def test_a_wrong_package_xml_is_found(workspace, tmp_path):
    broken = tmp_path / "gr_sim"
    shutil.copytree(workspace["gr_sim"], broken)
    xml = (broken / "package.xml").read_text(encoding="utf-8")
    xml = xml.replace("<exec_depend>rclpy</exec_depend>", "<exec_depend>python3-foxglove-sdk-pip</exec_depend>")
    xml = xml.replace("</package>", "  <exec_depend>std_srvs</exec_depend>\n</package>")
    (broken / "package.xml").write_text(xml, encoding="utf-8")
    found = problems(broken, set(workspace), verified_keys())
    assert any("uses rclpy, which package.xml does not declare (exec_depend or depend)" in line for line in found), \
        found
    assert "package.xml declares python3-foxglove-sdk-pip, which is not a verified rosdep key " \
           "(tests/rosdep_keys.txt)" in found
    assert "package.xml declares std_srvs, which nothing in the package uses" in found
    (broken / "gr_sim" / "extra.py").write_text("import pandas\n")
    assert "gr_sim/extra.py uses pandas, which is neither a verified rosdep key (tests/rosdep_keys.txt) nor " \
           "in IMPORT_KEYS / PIP_ONLY" in problems(broken, set(workspace), verified_keys())


def test_a_launch_file_without_its_dependencies_is_found(workspace, tmp_path):
    package = tmp_path / "demo_pkg"
    (package / "launch").mkdir(parents=True)
    (package / "package.xml").write_text(
        '<package format="3"><name>demo_pkg</name><version>0.1.0</version><description>d</description>'
        '<maintainer email="m@example.com">m</maintainer><license>Apache-2.0</license>'
        '<export><build_type>ament_python</build_type></export></package>')
    (package / "launch" / "a.launch.xml").write_text(
        '<launch><include file="$(find-pkg-share gr_monitor)/launch/x.py"/><node pkg="gr_sim" exec="x"/></launch>')
    found = problems(package, set(workspace), verified_keys())
    assert {line.split(" uses ")[1].split(",")[0] for line in found} == {"gr_monitor", "gr_sim", "launch_ros",
                                                                         "launch_xml"}


APT_INSTALL_HEADING = re.compile(r"^#+ On an apt-installed ROS 2 Jazzy$", re.M)


def pip_step() -> dict[str, str]:
    """The pip step of the apt install (README.md's section, or a docs page's if it moved there):
    requirement -> pinned version."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    text = next(page.read_text(encoding="utf-8") for page in pages
                if APT_INSTALL_HEADING.search(page.read_text(encoding="utf-8")))
    section = text[APT_INSTALL_HEADING.search(text).end():].replace("\\\n", " ")
    line = next(line for line in section.splitlines() if line.startswith("pip install"))
    return dict(re.findall(r'"([A-Za-z0-9_.-]+)==([^"]+)"', line))


def test_the_apt_install_pip_step_installs_what_has_no_key_at_the_locked_versions(workspace):
    lock = dict(re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)", (ROOT / "requirements.lock").read_text(), re.M))
    lock = {name.lower(): version for name, version in lock.items()}
    needed = {key[4:] for directory in workspace.values() for key in used(directory)
              if key.startswith("pip:")}
    step = pip_step()
    assert needed <= set(step), f"the apt install's pip step lacks {sorted(needed - set(step))}"
    assert {name: version for name, version in step.items() if lock.get(name.lower()) != version} == {}
