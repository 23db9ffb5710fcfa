"""The launch files and params files, checked statically against the packages (ros2 launch is not
installable here, docs/launch.md).

grstab.launch.py is executed against a stand-in of the launch / launch_ros API (below: the classes
it imports, with Jazzy's signatures and the semantics the file relies on: launch configurations,
``IfCondition``, ``NotSubstitution``, launch_ros' typed ``ParameterValue``), so every argument's
precedence is checked by what the nodes would get: a params file first, then only the launch
arguments given. grstab.launch.xml includes the Python file (the same graph by construction);
every executable exists; every parameter named is declared by that node with a compatible type;
every installed params file parses and loads with --params-file into the real node; a copy of
the installed monitor.yaml given as params_file is what the monitor runs on (its header says
so); and no launch example in the README, docs/launch.md or docs/install.md can wait forever for
subscribers."""
import importlib.util
import os
import pathlib
import re
import shutil
import sys
import types
import xml.etree.ElementTree as ET

import pytest
import rclpy
import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.parameter import Parameter

from gr_monitor import foxglove_bridge, monitor_node, recorder_node
from gr_sim import sim_node
from grstab import outputs
from grstab.ros.params import effective_parameters, parameter_type
from ros_helpers import executable_path

ROOT = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_DIR = ROOT / "gr_monitor" / "launch"
MONITOR, SIM = ("gr_monitor", "gr_monitor_node"), ("gr_sim", "gr_sim_node")
RECORDER, BRIDGE = ("gr_monitor", "gr_recorder_node"), ("gr_monitor", "gr_foxglove_bridge")
AGGREGATOR = ("diagnostic_aggregator", "aggregator_node")  # Jazzy's package and executable (its CMakeLists)
NODE_CLASSES = {MONITOR: monitor_node.MonitorNode, SIM: sim_node.SimNode, RECORDER: recorder_node.RecorderNode,
                BRIDGE: foxglove_bridge.FoxgloveBridge}
CONDITIONS = {MONITOR: None, SIM: "sim", RECORDER: "record", BRIDGE: "foxglove", AGGREGATOR: "aggregator"}
ALL_NODES = {"record": "true", "foxglove": "true", "aggregator": "true"}
CONFIGS = {"gr_monitor": ("monitor.yaml", "monitor_demo.yaml"), "gr_sim": ("sim.yaml", "sim_demo.yaml")}
CONFIG_NODE = {"gr_monitor": MONITOR, "gr_sim": SIM}
PARAMS_FILE_ARGUMENTS = {"params_file": (MONITOR, "share(gr_monitor)/config/monitor.yaml"),
                         "sim_params_file": (SIM, "share(gr_sim)/config/sim.yaml"),
                         "aggregator_params_file": (AGGREGATOR, "share(gr_monitor)/config/diagnostic_aggregator.yaml")}
NODE_ARGUMENTS = {"namespace": "", "sim": "true", "record": "false", "foxglove": "false", "aggregator": "false"}

# launch argument -> (a value a user gives, what each node then gets: {node: {parameter: value}});
# the sim's real_time follows use_sim_time
PARAMETER_ARGUMENTS = {
    "preset": ("hammond1974", {MONITOR: {"preset": "hammond1974"}, SIM: {"preset": "hammond1974"}}),
    "use_sim_time": ("true", {MONITOR: {"use_sim_time": True}, SIM: {"real_time": False},
                              RECORDER: {"use_sim_time": True}, BRIDGE: {"use_sim_time": True},
                              AGGREGATOR: {"use_sim_time": True}}),
    "rotor_id": ("7", {MONITOR: {"hardware_id": "7"}}),  # a string, though it reads as a number
    "wait_for_subscribers": ("2", {SIM: {"wait_for_subscribers": 2}}),
    "output_dir": ("out", {RECORDER: {"output_dir": "out"}}),
    "bag_name": ("run1", {RECORDER: {"bag_name": "run1"}}),
    "foxglove_port": ("8766", {BRIDGE: {"port": 8766}}),
}


# --- a stand-in of the launch API the Python file uses ---------------------------------------

def _perform(value, context):
    """A substitution (or a list of them, or text) performed to text, as launch does."""
    if isinstance(value, str):
        return value
    if isinstance(value, list):
        return "".join(_perform(v, context) for v in value)
    return value.perform(context)


def _as_bool(text: str) -> bool:
    """launch's bool coercion (type_utils.coerce_to_type: true/false, 1/0)."""
    lowered = text.lower()
    if lowered in ("true", "1"):
        return True
    if lowered in ("false", "0"):
        return False
    raise ValueError(f"cannot convert {text!r} to bool")


def launch_api() -> dict[str, types.ModuleType]:
    """Modules standing in for launch and launch_ros: only the names grstab.launch.py imports,
    keyword-only where Jazzy's are (a call the real API would refuse fails here too)."""

    class Context:
        def __init__(self, configurations):
            self.launch_configurations = dict(configurations)

    class LaunchConfiguration:
        def __init__(self, variable_name, *, default=None):
            self.variable_name, self.default = variable_name, default

        def perform(self, context):
            return context.launch_configurations[self.variable_name]  # unset: KeyError, as launch fails

    class NotSubstitution:
        def __init__(self, value):
            self.value = value

        def perform(self, context):
            return str(not _as_bool(_perform(self.value, context))).lower()

    class PathJoinSubstitution:
        def __init__(self, substitutions):
            self.substitutions = list(substitutions)

        def perform(self, context):
            return os.path.join(*(_perform(s, context) for s in self.substitutions))

    class FindPackageShare:
        def __init__(self, package):
            self.package = package

        def perform(self, context):
            return f"share({self.package})"  # resolved by the tests (diagnostic_aggregator is not installed)

    class IfCondition:
        def __init__(self, predicate_expression):
            self.predicate_expression = predicate_expression

        def evaluate(self, context):
            return _as_bool(_perform(self.predicate_expression, context))

    class ParameterValue:
        def __init__(self, value, *, value_type=None):
            self.value, self.value_type = value, value_type

    class DeclareLaunchArgument:
        def __init__(self, name, *, default_value=None, description=None, choices=None):
            self.name, self.default_value, self.description = name, default_value, description

    class OpaqueFunction:
        def __init__(self, *, function, args=None, kwargs=None):
            self.function = function

    class Node:
        def __init__(self, *, executable, package=None, name=None, namespace=None, parameters=None,
                     condition=None, output=None):
            self.kwargs = dict(executable=executable, package=package, name=name, namespace=namespace,
                               parameters=parameters, condition=condition)

    class LaunchDescription:
        def __init__(self, initial_entities=None):
            self.entities = list(initial_entities or [])

    modules = {}
    for name, members in {
            "launch": {"LaunchDescription": LaunchDescription, "LaunchContext": Context},
            "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument, "OpaqueFunction": OpaqueFunction},
            "launch.conditions": {"IfCondition": IfCondition},
            "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration, "NotSubstitution": NotSubstitution,
                                     "PathJoinSubstitution": PathJoinSubstitution},
            "launch_ros": {}, "launch_ros.actions": {"Node": Node},
            "launch_ros.descriptions": {"ParameterValue": ParameterValue},
            "launch_ros.substitutions": {"FindPackageShare": FindPackageShare}}.items():
        modules[name] = types.ModuleType(name)
        modules[name].__dict__.update(members)
    return modules


@pytest.fixture
def launch_file(monkeypatch):
    """grstab.launch.py imported against the stand-in API, with diagnostic_aggregator 'installed'."""
    api = launch_api()
    for name, module in api.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("grstab_launch", LAUNCH_DIR / "grstab.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.api = api

    def share(package):
        return "/opt/ros/jazzy/share/diagnostic_aggregator" if package == "diagnostic_aggregator" \
            else get_package_share_directory(package)
    monkeypatch.setattr(module, "get_package_share_directory", share)
    return module


def resolve_share(text: str) -> str:
    """share(<pkg>)/rest -> the installed path."""
    match = re.fullmatch(r"share\(([^)]+)\)(.*)", text)
    return get_package_share_directory(match.group(1)) + match.group(2) if match else text


def declared_arguments(module) -> dict:
    description = module.generate_launch_description()
    return {e.name: e for e in description.entities if type(e).__name__ == "DeclareLaunchArgument"}


def parameter_value(value, context):
    """What a node gets for a launch_ros parameter value: a typed ParameterValue is coerced, an
    untyped substitution is read as YAML (launch_ros evaluate_parameter_dict)."""
    if type(value).__name__ == "ParameterValue":
        text = _perform(value.value, context)
        return {str: str, bool: _as_bool, int: int, None: yaml.safe_load}[value.value_type](text)
    return yaml.safe_load(_perform(value, context))


def evaluate(module, **given):
    """What `ros2 launch gr_monitor grstab.launch.py name:=value ...` starts: (package, executable)
    -> name, namespace, whether it runs, params files (paths), given parameters {name: value}."""
    arguments = declared_arguments(module)
    assert set(given) <= set(arguments), set(given) - set(arguments)
    context = module.api["launch"].LaunchContext({})
    context.launch_configurations.update(
        {name: resolve_share(_perform(a.default_value, context)) for name, a in arguments.items()})
    context.launch_configurations.update(given)
    (opaque,) = [e for e in module.generate_launch_description().entities if type(e).__name__ == "OpaqueFunction"]
    nodes = {}
    for node in opaque.function(context):
        kw = node.kwargs
        files, params = [], {}
        for entry in kw["parameters"] or []:
            if isinstance(entry, dict):
                assert not params, "one dictionary of given arguments, after the params file"
                params = {name: parameter_value(value, context) for name, value in entry.items()}
            else:
                assert not params, "a params file after the given arguments would override them"
                files.append(_perform(entry, context))
        nodes[(kw["package"], kw["executable"])] = {
            "name": kw["name"], "namespace": None if kw["namespace"] is None else _perform(kw["namespace"], context),
            "condition": None if kw["condition"] is None else kw["condition"].predicate_expression.variable_name,
            "runs": kw["condition"] is None or kw["condition"].evaluate(context),
            "params_files": files, "params": params}
    return nodes


# --- the checks -----------------------------------------------------------------------------

def test_launch_files_are_installed():
    installed = pathlib.Path(get_package_share_directory("gr_monitor")) / "launch"
    for name in ("grstab.launch.py", "grstab.launch.xml"):
        assert (installed / name).read_text() == (LAUNCH_DIR / name).read_text()
    for package, names in {**CONFIGS, "gr_monitor": (*CONFIGS["gr_monitor"], "diagnostic_aggregator.yaml")}.items():
        for name in names:
            installed = pathlib.Path(get_package_share_directory(package)) / "config" / name
            assert installed.read_text() == (ROOT / package / "config" / name).read_text()
    # the dashboards' copy is the installed one
    assert (ROOT / "dashboards" / "diagnostic_aggregator.yaml").resolve() == \
        (ROOT / "gr_monitor" / "config" / "diagnostic_aggregator.yaml").resolve()


def test_the_xml_launch_file_is_the_python_one_included():
    """Every argument given to the XML file reaches the included Python file (launch
    configurations are inherited), so both give the same nodes, parameters and conditions."""
    root = ET.parse(LAUNCH_DIR / "grstab.launch.xml").getroot()
    assert root.tag == "launch"
    (include,) = list(root)
    assert include.tag == "include" and dict(include.attrib) == {
        "file": "$(find-pkg-share gr_monitor)/launch/grstab.launch.py"}
    assert list(include) == []  # no <arg> overrides: nothing the user gives is replaced


def test_arguments_nodes_and_conditions(launch_file):
    arguments = declared_arguments(launch_file)
    for name, default in NODE_ARGUMENTS.items():
        assert arguments[name].default_value == default, name
    for name, (_, default) in PARAMS_FILE_ARGUMENTS.items():
        assert _perform(arguments[name].default_value, None) == default, name
    assert set(arguments) == {*NODE_ARGUMENTS, *PARAMS_FILE_ARGUMENTS, *PARAMETER_ARGUMENTS}
    nodes = evaluate(launch_file, namespace="rotor1", **ALL_NODES)
    assert set(nodes) == set(CONDITIONS)
    for key, node in nodes.items():
        assert node["condition"] == CONDITIONS[key] and node["runs"]
        if key == AGGREGATOR:  # graph-wide, under its own node name "analyzers" (its params file's key)
            assert node["namespace"] is None and node["name"] is None
        else:
            assert node["namespace"] == "rotor1" and node["name"] == NODE_CLASSES[key].NODE_NAME
    off = evaluate(launch_file, sim="false")
    assert {key for key, node in off.items() if node["runs"]} == {MONITOR}


def test_defaults_pass_the_params_files_and_nothing_else(launch_file):
    """No launch default wins over a params file: without arguments every node gets its params
    file (or nothing) and no parameter."""
    nodes = evaluate(launch_file, **ALL_NODES)
    files = {node: [resolve_share(default)] for node, default in PARAMS_FILE_ARGUMENTS.values()}
    for key, node in nodes.items():
        assert node["params"] == {}, key
        assert node["params_files"] == files.get(key, []), key


@pytest.mark.parametrize("argument", sorted(PARAMETER_ARGUMENTS))
def test_a_parameter_argument_is_passed_only_when_given_after_the_params_file(launch_file, argument):
    value, expected = PARAMETER_ARGUMENTS[argument]
    assert declared_arguments(launch_file)[argument].default_value == ""  # empty: not given
    nodes = evaluate(launch_file, **ALL_NODES, **{argument: value})
    files = {node: [resolve_share(default)] for node, default in PARAMS_FILE_ARGUMENTS.values()}
    for key, node in nodes.items():
        assert node["params"] == expected.get(key, {}), key
        assert node["params_files"] == files.get(key, []), key  # the file first, the given value after it


def test_every_argument_documents_its_precedence(launch_file):
    """What ros2 launch --show-args prints: each parameter argument says it is passed only when
    given; each params file argument that given arguments override it."""
    arguments = declared_arguments(launch_file)
    for name in PARAMETER_ARGUMENTS:
        nodes_with_files = {n for n, _ in PARAMS_FILE_ARGUMENTS.values()}
        suffix = launch_file.GIVEN if set(PARAMETER_ARGUMENTS[name][1]) & nodes_with_files else launch_file.GIVEN_NO_FILE
        assert arguments[name].description.endswith(suffix), name
    for name in ("params_file", "sim_params_file"):
        assert "given on the command line override it" in arguments[name].description, name
    assert "Passed only when given" in launch_file.GIVEN and "params file decides" in launch_file.GIVEN
    page = (ROOT / "docs" / "launch.md").read_text()
    assert [name for name in arguments if f"`{name}`" not in page] == []  # each one documented there


def test_given_parameters_are_declared_with_a_compatible_type(launch_file):
    given = {argument: value for argument, (value, _) in PARAMETER_ARGUMENTS.items()}
    for key, node in evaluate(launch_file, **ALL_NODES, **given).items():
        if key == AGGREGATOR:
            assert set(node["params"]) == {"use_sim_time"}  # every node has it
            continue
        declared = _declared_types(*key)
        for name, value in node["params"].items():
            assert name in declared, f"{key[1]} declares no parameter {name!r}"
            assert _compatible(declared[name], value), (key, name, value)


def test_refusals_before_any_node_starts(launch_file, monkeypatch):
    with pytest.raises(RuntimeError, match=r"^use_sim_time:=maybe: expected true or false$"):
        evaluate(launch_file, use_sim_time="maybe")
    with pytest.raises(RuntimeError, match=r"^params_file:=/no/such\.yaml: no such file$"):
        evaluate(launch_file, params_file="/no/such.yaml")
    with pytest.raises(RuntimeError, match=r"^sim_params_file:=/no/such\.yaml: no such file$"):
        evaluate(launch_file, sim_params_file="/no/such.yaml")
    evaluate(launch_file, sim="false", sim_params_file="/no/such.yaml")  # not used: not checked

    def not_installed(package):
        raise PackageNotFoundError(package)
    monkeypatch.setattr(launch_file, "get_package_share_directory", not_installed)
    with pytest.raises(RuntimeError, match="aggregator:=true needs diagnostic_aggregator"):
        evaluate(launch_file, aggregator="true")
    evaluate(launch_file)  # without aggregator:=true it is not looked for


def test_executables_exist(launch_file):
    for package, executable in evaluate(launch_file, **ALL_NODES):
        if package != "diagnostic_aggregator":  # not installable here (AGGREGATOR names Jazzy's)
            assert executable_path(package, executable).is_file()


def _compatible(spec_type: Parameter.Type, value) -> bool:
    kinds = {Parameter.Type.BOOL: bool, Parameter.Type.STRING: str, Parameter.Type.INTEGER: int,
             Parameter.Type.DOUBLE: (int, float), Parameter.Type.STRING_ARRAY: list, Parameter.Type.DOUBLE_ARRAY: list}
    if isinstance(value, bool) and spec_type != Parameter.Type.BOOL:
        return False
    ok = isinstance(value, kinds[spec_type])
    if spec_type == Parameter.Type.STRING_ARRAY:
        ok = ok and all(isinstance(v, str) for v in value)
    if spec_type == Parameter.Type.DOUBLE_ARRAY:
        ok = ok and all(isinstance(v, float) for v in value)
    return ok


def _declared_types(package, executable) -> dict:
    types_ = {spec.name: parameter_type(spec) for spec in NODE_CLASSES[(package, executable)].PARAMETERS}
    types_["use_sim_time"] = Parameter.Type.BOOL  # every rclpy node declares it
    return types_


def _params_files():
    return [(package, name) for package, names in CONFIGS.items() for name in names]


@pytest.mark.parametrize("package, name", _params_files())
def test_params_file_parses_and_names_declared_parameters(package, name):
    data = yaml.safe_load((ROOT / package / "config" / name).read_text())
    assert list(data) == ["/**"] and list(data["/**"]) == ["ros__parameters"]
    values = data["/**"]["ros__parameters"]
    declared = _declared_types(*CONFIG_NODE[package])
    for key, value in values.items():
        assert key in declared and _compatible(declared[key], value), (key, value)


@pytest.mark.parametrize("package, name", [(p, n) for p, n in _params_files() if not n.endswith("_demo.yaml")])
def test_default_params_files_hold_the_defaults(package, name):
    """The installed defaults are the tables' defaults (one definition), every parameter listed
    (but those declared without a value: a params file cannot hold an unset value)."""
    values = yaml.safe_load((ROOT / package / "config" / name).read_text())["/**"]["ros__parameters"]
    node_class = NODE_CLASSES[CONFIG_NODE[package]]
    expected = {s.name: list(s.default) if isinstance(s.default, tuple) else s.default for s in node_class.PARAMETERS
                if not isinstance(s.default, Parameter.Type)}
    assert values == expected


def _node_parameters(node_class, params_files, namespace="/rotor7"):
    """The real node built with ``--params-file F ...`` in order (in this process, on its own
    domain, never spun): {name: value} of every parameter it declares (None: unset)."""
    args = ["test", "--ros-args", *[a for f in params_files for a in ("--params-file", str(f))], "-r", f"__ns:={namespace}"]
    rclpy.init(args=args, domain_id=91)
    node = None
    try:
        node = node_class()
        assert node.get_fully_qualified_name() == f"{namespace}/{node_class.NODE_NAME}"
        return effective_parameters(node, node_class.PARAMETERS)
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close:
                close(0)
            node.destroy_node()
        rclpy.shutdown()


@pytest.mark.parametrize("package, name", _params_files())
def test_params_file_loads_into_the_real_node(package, name):
    path = pathlib.Path(get_package_share_directory(package)) / "config" / name
    values = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
    loaded = _node_parameters(NODE_CLASSES[CONFIG_NODE[package]], [path])
    for key, value in values.items():
        assert loaded[key] == value, key


def test_a_copy_of_the_installed_monitor_yaml_is_what_the_monitor_runs_on(launch_file, tmp_path):
    """What the header of monitor.yaml says: copy it, edit the copy, pass it as params_file. The
    launch passes the copy alone; a preset given on the command line still wins over it."""
    installed = pathlib.Path(get_package_share_directory("gr_monitor")) / "config" / "monitor.yaml"
    header = installed.read_text()
    assert "copy it" in header and "ros2 launch gr_monitor grstab.launch.py params_file:=" in header
    copy = tmp_path / "mine.yaml"
    copy.write_text(header.replace("preset: sanches2013", "preset: hammond1974").replace(
        "margin_period_s: 10.0", "margin_period_s: 5.0"))
    for given, preset in (({}, "hammond1974"), ({"preset": "sanches2013"}, "sanches2013")):
        node = evaluate(launch_file, params_file=str(copy), **given)[MONITOR]
        files = list(node["params_files"])
        if node["params"]:  # launch_ros writes the given dictionary as one more params file
            files.append(tmp_path / "given.yaml")
            files[-1].write_text(yaml.safe_dump({"/**": {"ros__parameters": node["params"]}}))
        loaded = _node_parameters(monitor_node.MonitorNode, files)
        assert (loaded["preset"], loaded["margin_period_s"]) == (preset, 5.0)


# --- the launch examples in the docs --------------------------------------------------------

def launch_examples() -> list[tuple[str, dict]]:
    """Every `ros2 launch gr_monitor grstab.launch.*` command of README.md, docs/launch.md and
    docs/install.md (the apt install's):
    (where, its name:=value arguments; a value may hold a shell ``$(...)``)."""
    found = []
    for doc in ("README.md", "docs/launch.md", "docs/install.md"):
        text = (ROOT / doc).read_text().replace("\\\n", " ")
        for number, line in enumerate(text.splitlines(), 1):  # numbers of the joined lines
            for command in re.findall(r"ros2 launch gr_monitor grstab\.launch\.(?:py|xml)([^#`]*)", line):
                arguments = re.findall(r"\s([a-z_]+):=((?:\$\([^)]*\)|[^\s`$])*)", command)
                found.append((f"{doc}:{number}", dict(arguments)))
    return found


def _installed_path(text: str) -> str:
    """``$(ros2 pkg prefix P)/share/...`` as the shell would expand it."""
    match = re.fullmatch(r"\$\(ros2 pkg prefix ([a-z_]+)\)/share/\1/(.*)", text)
    return os.path.join(get_package_share_directory(match.group(1)), match.group(2)) if match else text


def test_the_docs_have_launch_examples():
    examples = launch_examples()
    assert len(examples) >= 4
    assert any("sim_demo.yaml" in args.get("sim_params_file", "") and "record" not in args
               for _, args in examples)  # the README's demo example, without a recorder


@pytest.mark.parametrize("where, args", launch_examples(), ids=[where for where, _ in launch_examples()])
def test_no_launch_example_waits_forever(launch_file, where, args, tmp_path):
    """The simulator waits for wait_for_subscribers subscribers of its rotor state: never more
    than the launch starts (the monitor; the recorder, which records it)."""
    given = dict(args)
    for name, (_, default) in PARAMS_FILE_ARGUMENTS.items():
        if name in given and not given[name].startswith("$("):  # a user's own file: here a copy of the default
            given[name] = str(shutil.copy(resolve_share(default), tmp_path / pathlib.Path(given[name]).name))
        elif name in given:
            given[name] = _installed_path(given[name])
    nodes = evaluate(launch_file, **given)
    sim = nodes[SIM]
    if not sim["runs"]:
        return
    wait = sim["params"].get("wait_for_subscribers")
    if wait is None:
        values = yaml.safe_load(pathlib.Path(sim["params_files"][0]).read_text())["/**"]["ros__parameters"]
        wait = values.get("wait_for_subscribers", 0)
    recorded = outputs.TOPICS[outputs.ROTOR_STATE].name in recorder_node.DEFAULT_TOPICS
    subscribers = 1 + (nodes[RECORDER]["runs"] and recorded)
    assert wait <= subscribers, f"{where}: the simulator waits for {wait} subscribers, the launch starts {subscribers}"


def test_the_demo_starts_the_nodes_from_the_installed_demo_params_files():
    spec = importlib.util.spec_from_file_location("scenario", ROOT / "tools" / "scenario.py")
    scenario = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("scenario", scenario)
    spec.loader.exec_module(scenario)
    demo = scenario.SCENARIOS["stiffness_drift"]
    assert demo.params_files == {"sim": ("gr_sim", "sim_demo.yaml"), "monitor": ("gr_monitor", "monitor_demo.yaml")}
    for package, name in demo.params_files.values():
        assert pathlib.Path(scenario.params_file(package, name)).is_file()
