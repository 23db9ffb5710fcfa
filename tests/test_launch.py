"""The launch files and params files, checked statically against the packages (ros2 launch is not
installable here): gr_monitor/launch/grstab.launch.py and grstab.launch.xml are installed and
describe the same graph; every executable exists; every parameter they name is declared by that
node with a compatible type; every installed params file parses and loads with --params-file
into the real node. The launch files are read, not run: the Python one with ``ast`` (its calls
are the launch / launch_ros API), the XML one with ElementTree."""
import ast
import pathlib
import xml.etree.ElementTree as ET

import pytest
import rclpy
import yaml
from ament_index_python.packages import get_package_share_directory
from rclpy.parameter import Parameter

from gr_monitor import monitor_node, recorder_node
from gr_sim import sim_node
from grstab.ros.params import parameter_type
from ros_helpers import executable_path

ROOT = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_DIR = ROOT / "gr_monitor" / "launch"
NODE_CLASSES = {("gr_monitor", "gr_monitor_node"): monitor_node.MonitorNode, ("gr_sim", "gr_sim_node"): sim_node.SimNode,
                ("gr_monitor", "gr_recorder_node"): recorder_node.RecorderNode}
REQUIRED_ARGUMENTS = {"namespace": "", "preset": "sanches2013", "use_sim_time": "false", "sim": "true",
                      "record": "false", "params_file": "share(gr_monitor)/config/monitor.yaml"}
CONFIGS = {"gr_monitor": ("monitor.yaml", "monitor_demo.yaml"), "gr_sim": ("sim.yaml", "sim_demo.yaml")}
CONFIG_NODE = {"monitor": ("gr_monitor", "gr_monitor_node"), "sim": ("gr_sim", "gr_sim_node")}


# --- reading the launch files into one form -------------------------------------------------
# arguments: name -> default; nodes: (package, executable) -> {"name", "namespace", "condition",
# "params_files": [argument names], "params": {name: value}}; a value is a literal, ("arg", name)
# or ("not", ("arg", name)); a path is "share(<pkg>)/<rest>".

def _expr(node):
    """A launch-file expression (Python AST) in the common form."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return ("var", node.id)
    if isinstance(node, ast.Call):
        func = node.func.id if isinstance(node.func, ast.Name) else node.func.attr
        args = [_expr(a) for a in node.args]
        if func == "LaunchConfiguration":
            return ("arg", args[0])
        if func == "NotSubstitution":
            return ("not", args[0])
        if func == "IfCondition":
            return ("if", args[0])
        if func == "FindPackageShare":
            return f"share({args[0]})"
        if func == "PathJoinSubstitution":
            return "/".join(args[0])
    if isinstance(node, ast.List):
        return [_expr(e) for e in node.elts]
    if isinstance(node, ast.Dict):
        return {_expr(k): _expr(v) for k, v in zip(node.keys, node.values)}
    raise AssertionError(f"unexpected expression in the launch file: {ast.dump(node)}")


def read_python_launch(path: pathlib.Path):
    tree = ast.parse(path.read_text())
    imports = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
    assert ("launch", "LaunchDescription") in imports and ("launch_ros.actions", "Node") in imports
    (function,) = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert function.name == "generate_launch_description"
    variables = {}
    for statement in function.body:
        if isinstance(statement, ast.Assign):
            variables[statement.targets[0].id] = _expr(statement.value)

    def resolve(value):
        if isinstance(value, tuple) and value[0] == "var":
            return variables[value[1]]
        if isinstance(value, tuple):
            return (value[0], resolve(value[1]))
        if isinstance(value, dict):
            return {k: resolve(v) for k, v in value.items()}
        if isinstance(value, list):
            return [resolve(v) for v in value]
        return value

    arguments, nodes = {}, {}
    for call in (n for n in ast.walk(function) if isinstance(n, ast.Call)):
        name = call.func.id if isinstance(call.func, ast.Name) else getattr(call.func, "attr", "")
        kwargs = {k.arg: resolve(_expr(k.value)) for k in call.keywords}
        if name == "DeclareLaunchArgument":
            arguments[_expr(call.args[0])] = kwargs.get("default_value")
        elif name == "Node":
            params = kwargs.get("parameters", [])
            nodes[(kwargs["package"], kwargs["executable"])] = {
                "name": kwargs.get("name"), "namespace": kwargs.get("namespace"),
                "condition": kwargs.get("condition"),
                "params_files": [p[1] for p in params if isinstance(p, tuple)],
                "params": {k: v for p in params if isinstance(p, dict) for k, v in p.items()}}
    return arguments, nodes


def _substitution(text: str):
    """An XML attribute: a literal, $(var x), $(not $(var x)), $(find-pkg-share p)/rest."""
    if text.startswith("$(var ") and text.endswith(")") and text.count("$(") == 1:
        return ("arg", text[6:-1])
    if text.startswith("$(not $(var ") and text.endswith("))"):
        return ("not", ("arg", text[12:-2]))
    if text.startswith("$(find-pkg-share "):
        package, rest = text[len("$(find-pkg-share "):].split(")", 1)
        return f"share({package}){rest}"
    assert "$(" not in text, f"unexpected substitution {text!r}"
    return text


def read_xml_launch(path: pathlib.Path):
    root = ET.parse(path).getroot()
    assert root.tag == "launch"
    arguments = {a.get("name"): _substitution(a.get("default", "")) for a in root.iter("arg")}
    nodes = {}
    for node in root.iter("node"):
        condition = node.get("if")
        nodes[(node.get("pkg"), node.get("exec"))] = {
            "name": node.get("name"), "namespace": _substitution(node.get("namespace", "")),
            "condition": None if condition is None else ("if", _substitution(condition)),
            "params_files": [_substitution(p.get("from"))[1] for p in node.iter("param") if p.get("from")],
            "params": {p.get("name"): _substitution(p.get("value")) for p in node.iter("param") if p.get("name")}}
    return arguments, nodes


LAUNCH_FILES = {"grstab.launch.py": read_python_launch, "grstab.launch.xml": read_xml_launch}


@pytest.fixture(scope="module", params=sorted(LAUNCH_FILES))
def launch(request):
    return request.param, LAUNCH_FILES[request.param](LAUNCH_DIR / request.param)


# --- the checks -----------------------------------------------------------------------------

def test_launch_files_are_installed():
    installed = pathlib.Path(get_package_share_directory("gr_monitor")) / "launch"
    for name in LAUNCH_FILES:
        assert (installed / name).read_text() == (LAUNCH_DIR / name).read_text()
    for package, names in CONFIGS.items():
        for name in names:
            installed = pathlib.Path(get_package_share_directory(package)) / "config" / name
            assert installed.read_text() == (ROOT / package / "config" / name).read_text()


def test_python_and_xml_describe_the_same_graph():
    assert read_python_launch(LAUNCH_DIR / "grstab.launch.py") == read_xml_launch(LAUNCH_DIR / "grstab.launch.xml")


def test_arguments_and_conditions(launch):
    _, (arguments, nodes) = launch
    for name, default in REQUIRED_ARGUMENTS.items():
        assert arguments[name] == default, name
    assert set(nodes) == set(NODE_CLASSES)
    assert nodes[("gr_monitor", "gr_monitor_node")]["condition"] is None  # the monitor always runs
    assert nodes[("gr_sim", "gr_sim_node")]["condition"] == ("if", ("arg", "sim"))
    assert nodes[("gr_monitor", "gr_recorder_node")]["condition"] == ("if", ("arg", "record"))
    for (package, executable), node in nodes.items():
        assert node["namespace"] == ("arg", "namespace")
        assert node["name"] == NODE_CLASSES[(package, executable)].NODE_NAME
        used = set(_arguments_used(node))  # every launch configuration a node uses is a declared argument
        assert used <= set(arguments), used - set(arguments)


def _arguments_used(node):
    def walk(value):
        if isinstance(value, tuple):
            if value[0] == "arg":
                yield value[1]
            else:
                yield from walk(value[1])
    for value in [*node["params"].values(), node["condition"], node["namespace"]]:
        yield from walk(value)
    yield from node["params_files"]


def test_executables_exist(launch):
    _, (_, nodes) = launch
    for package, executable in nodes:
        assert executable_path(package, executable).is_file()


def _compatible(spec_type: Parameter.Type, value) -> bool:
    kinds = {Parameter.Type.BOOL: bool, Parameter.Type.STRING: str, Parameter.Type.INTEGER: int,
             Parameter.Type.DOUBLE: (int, float), Parameter.Type.STRING_ARRAY: list}
    if isinstance(value, bool) and spec_type != Parameter.Type.BOOL:
        return False
    ok = isinstance(value, kinds[spec_type])
    if spec_type == Parameter.Type.STRING_ARRAY:
        ok = ok and all(isinstance(v, str) for v in value)
    return ok


def _launch_value(value, arguments):
    """What a launch value becomes on the node: launch_ros reads a substituted string as YAML."""
    if isinstance(value, tuple) and value[0] == "arg":
        return yaml.safe_load(arguments[value[1]]) if arguments[value[1]] != "" else ""
    if isinstance(value, tuple) and value[0] == "not":
        inner = _launch_value(value[1], arguments)
        assert isinstance(inner, bool), f"not of {inner!r}"
        return not inner
    return value


def _declared_types(package, executable) -> dict:
    types = {spec.name: parameter_type(spec) for spec in NODE_CLASSES[(package, executable)].PARAMETERS}
    types["use_sim_time"] = Parameter.Type.BOOL  # every rclpy node declares it
    return types


def test_every_parameter_named_is_declared_with_a_compatible_type(launch):
    _, (arguments, nodes) = launch
    for key, node in nodes.items():
        declared = _declared_types(*key)
        for name, value in node["params"].items():
            assert name in declared, f"{key[1]} declares no parameter {name!r}"
            assert _compatible(declared[name], _launch_value(value, arguments)), (key, name, value)
        for argument in node["params_files"]:
            default = arguments[argument]
            package, rest = default[len("share("):].split(")", 1)
            assert (pathlib.Path(get_package_share_directory(package)) / rest.lstrip("/")).is_file(), default


def _params_files():
    return [(package, name) for package, names in CONFIGS.items() for name in names]


@pytest.mark.parametrize("package, name", _params_files())
def test_params_file_parses_and_names_declared_parameters(package, name):
    data = yaml.safe_load((ROOT / package / "config" / name).read_text())
    assert list(data) == ["/**"] and list(data["/**"]) == ["ros__parameters"]
    values = data["/**"]["ros__parameters"]
    declared = _declared_types(*CONFIG_NODE["monitor" if package == "gr_monitor" else "sim"])
    for key, value in values.items():
        assert key in declared and _compatible(declared[key], value), (key, value)


@pytest.mark.parametrize("package, name", [(p, n) for p, n in _params_files() if not n.endswith("_demo.yaml")])
def test_default_params_files_hold_the_defaults(package, name):
    """The installed defaults are the tables' defaults (one definition), every parameter listed."""
    values = yaml.safe_load((ROOT / package / "config" / name).read_text())["/**"]["ros__parameters"]
    node_class = NODE_CLASSES[CONFIG_NODE["monitor" if package == "gr_monitor" else "sim"]]
    expected = {s.name: list(s.default) if isinstance(s.default, tuple) else s.default for s in node_class.PARAMETERS}
    assert values == expected


@pytest.mark.parametrize("package, name", _params_files())
def test_params_file_loads_into_the_real_node(package, name, tmp_path):
    """The node built with ``--ros-args --params-file FILE -r __ns:=/rotor7`` (in this process, on
    its own domain, never spun) has every value of the file."""
    path = pathlib.Path(get_package_share_directory(package)) / "config" / name
    values = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
    node_class = NODE_CLASSES[CONFIG_NODE["monitor" if package == "gr_monitor" else "sim"]]
    rclpy.init(args=["test", "--ros-args", "--params-file", str(path), "-r", "__ns:=/rotor7"], domain_id=23)
    node = None
    try:
        node = node_class()
        assert node.get_fully_qualified_name() == f"/rotor7/{node_class.NODE_NAME}"
        for key, value in values.items():
            assert node.get_parameter(key).value == value, key
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close:
                close(0)
            node.destroy_node()
        rclpy.shutdown()


def test_the_demo_starts_the_nodes_from_the_installed_demo_params_files():
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("scenario", ROOT / "tools" / "scenario.py")
    scenario = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("scenario", scenario)
    spec.loader.exec_module(scenario)
    demo = scenario.SCENARIOS["stiffness_drift"]
    assert demo.params_files == {"sim": ("gr_sim", "sim_demo.yaml"), "monitor": ("gr_monitor", "monitor_demo.yaml")}
    for package, name in demo.params_files.values():
        assert pathlib.Path(scenario.params_file(package, name)).is_file()
