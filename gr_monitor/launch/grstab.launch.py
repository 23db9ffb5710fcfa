"""Launch the ground-resonance monitor and, by launch arguments, the simulator, a bag recorder,
the Foxglove bridge and diagnostic_aggregator.

    ros2 launch gr_monitor grstab.launch.py                                  # sim + monitor
    ros2 launch gr_monitor grstab.launch.py namespace:=rotor1 record:=true   # in /rotor1, recorded
    ros2 launch gr_monitor grstab.launch.py sim:=false params_file:=my_monitor.yaml
    ros2 launch gr_monitor grstab.launch.py --show-args                      # every argument

Precedence (docs/launch.md): each node gets its params file (``params_file``, ``sim_params_file``,
``aggregator_params_file``; defaults: the installed monitor.yaml, sim.yaml,
diagnostic_aggregator.yaml), then the launch arguments that set a parameter -- only those given
on the command line (not empty): a given argument overrides the file, an argument left empty
passes nothing, so the params file (or the node's own default) decides. No launch default wins
over a params file.

grstab.launch.xml includes this file: the same graph, one definition (the XML front-end has no
way to leave a parameter out when its argument is empty).
"""
import os

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, NotSubstitution, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

GIVEN = ' Passed only when given; it then overrides the params file (empty: the params file decides).'
GIVEN_NO_FILE = " Passed only when given (empty: the node's default)."


def node_parameters(context, parameters, params_file=None):
    """A node's launch_ros ``parameters``: its params file (if it has one), then, as one dictionary,
    the entries of ``parameters`` (node parameter -> (launch argument, value)) whose launch
    argument was given, i.e. is not empty; later entries win, so a given argument overrides the file."""
    given = {name: value for name, (argument, value) in parameters.items()
             if LaunchConfiguration(argument).perform(context) != ''}
    return ([] if params_file is None else [params_file]) + ([given] if given else [])


def installed_config(package, name):
    """share/<package>/config/<name> of the installed package."""
    return PathJoinSubstitution([FindPackageShare(package), 'config', name])


def text(argument):
    """A string parameter from a launch argument (launch_ros would read ``7`` as an integer)."""
    return ParameterValue(LaunchConfiguration(argument), value_type=str)


def check_flag(context, argument):
    """Refuse a given true/false argument that is neither, naming it, before any node starts."""
    value = LaunchConfiguration(argument).perform(context)
    if value != '' and value.lower() not in ('true', 'false'):
        raise RuntimeError(f'{argument}:={value}: expected true or false')


def check_params_file(context, argument, condition=None):
    """Refuse a params file that does not exist (launch_ros would skip it with a warning)."""
    path = LaunchConfiguration(argument).perform(context)
    if (condition is None or IfCondition(LaunchConfiguration(condition)).evaluate(context)) \
            and not os.path.isfile(path):
        raise RuntimeError(f'{argument}:={path}: no such file')


def launch_nodes(context):
    """The nodes, their parameters decided by which arguments were given; checked before any starts."""
    if IfCondition(LaunchConfiguration('aggregator')).evaluate(context):
        try:
            get_package_share_directory('diagnostic_aggregator')
        except PackageNotFoundError:
            raise RuntimeError('aggregator:=true needs diagnostic_aggregator, which is not installed '
                               '(apt install ros-jazzy-diagnostic-aggregator)') from None
    check_flag(context, 'use_sim_time')
    check_params_file(context, 'params_file')
    check_params_file(context, 'sim_params_file', 'sim')
    check_params_file(context, 'aggregator_params_file', 'aggregator')
    namespace = LaunchConfiguration('namespace')
    use_sim_time = ('use_sim_time', ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool))
    return [
        Node(
            package='gr_monitor', executable='gr_monitor_node', name='gr_monitor', namespace=namespace,
            output='screen',
            parameters=node_parameters(context, {
                'preset': ('preset', text('preset')), 'hardware_id': ('rotor_id', text('rotor_id')),
                'use_sim_time': use_sim_time}, LaunchConfiguration('params_file'))),
        Node(
            package='gr_sim', executable='gr_sim_node', name='gr_sim', namespace=namespace, output='screen',
            condition=IfCondition(LaunchConfiguration('sim')),
            parameters=node_parameters(context, {
                'preset': ('preset', text('preset')),
                'real_time': ('use_sim_time', NotSubstitution(LaunchConfiguration('use_sim_time'))),
                'wait_for_subscribers': ('wait_for_subscribers', LaunchConfiguration('wait_for_subscribers'))},
                LaunchConfiguration('sim_params_file'))),
        Node(
            package='gr_monitor', executable='gr_recorder_node', name='gr_recorder', namespace=namespace,
            output='screen', condition=IfCondition(LaunchConfiguration('record')),
            parameters=node_parameters(context, {
                'output_dir': ('output_dir', text('output_dir')), 'bag_name': ('bag_name', text('bag_name')),
                'use_sim_time': use_sim_time})),
        Node(
            package='gr_monitor', executable='gr_foxglove_bridge', name='gr_foxglove_bridge', namespace=namespace,
            output='screen', condition=IfCondition(LaunchConfiguration('foxglove')),
            parameters=node_parameters(context, {
                'port': ('foxglove_port', LaunchConfiguration('foxglove_port')), 'use_sim_time': use_sim_time})),
        # graph-wide (/diagnostics -> /diagnostics_agg), so in the root namespace; its node is
        # "analyzers" (no name= here: renaming it would unmatch the params file's "analyzers:" key)
        Node(
            package='diagnostic_aggregator', executable='aggregator_node', output='screen',
            condition=IfCondition(LaunchConfiguration('aggregator')),
            parameters=node_parameters(context, {'use_sim_time': use_sim_time},
                                       LaunchConfiguration('aggregator_params_file'))),
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='Namespace of the monitor, simulator, recorder and Foxglove bridge '
                                          '(e.g. rotor1); empty = the root namespace (diagnostic_aggregator '
                                          'always runs in the root one)'),
        DeclareLaunchArgument('params_file',
                              default_value=installed_config('gr_monitor', 'monitor.yaml'),
                              description='Parameters of the monitor (a ROS 2 params file; a copy of the '
                                          'installed monitor.yaml is a good start). Launch arguments given '
                                          'on the command line override it'),
        DeclareLaunchArgument('sim_params_file',
                              default_value=installed_config('gr_sim', 'sim.yaml'),
                              description='Parameters of the simulator (a ROS 2 params file). Launch arguments '
                                          'given on the command line override it'),
        DeclareLaunchArgument('preset', default_value='',
                              description='Rotor description of simulator and monitor: a preset name or a YAML '
                                          'file.' + GIVEN),
        DeclareLaunchArgument('use_sim_time', default_value='',
                              description='true: every node on /clock and the simulator in sim time '
                                          '(real_time:=false, publishing /clock); false: every node on the wall '
                                          'clock, the simulator in real time.' + GIVEN),
        DeclareLaunchArgument('rotor_id', default_value='',
                              description="The monitor's hardware_id (the rotor's id in its diagnostics; the "
                                          "node's default: the namespace, else the preset)." + GIVEN),
        DeclareLaunchArgument('wait_for_subscribers', default_value='',
                              description="The simulator's wait_for_subscribers: publish nothing until "
                                          "gr/rotor_state has this many subscribers (2 with record:=true "
                                          "records from the first sample)." + GIVEN),
        DeclareLaunchArgument('sim', default_value='true', description='Start the simulator (gr_sim_node)'),
        DeclareLaunchArgument('record', default_value='false',
                              description='Record the suite topics into an MCAP bag (gr_recorder_node)'),
        DeclareLaunchArgument('output_dir', default_value='',
                              description="Recorder: directory in which the bag is created (the node's "
                                          "default: the current directory)." + GIVEN_NO_FILE),
        DeclareLaunchArgument('bag_name', default_value='',
                              description="Recorder: bag directory name (the node's default: "
                                          "grstab_<date>-<time>)." + GIVEN_NO_FILE),
        DeclareLaunchArgument('foxglove', default_value='false',
                              description='Serve the monitor to the Foxglove app (gr_foxglove_bridge, '
                                          'ws://127.0.0.1:8765)'),
        DeclareLaunchArgument('foxglove_port', default_value='',
                              description="Foxglove bridge: TCP port (the node's default: 8765); a second "
                                          "namespace's bridge needs another." + GIVEN_NO_FILE),
        DeclareLaunchArgument('aggregator', default_value='false',
                              description='Start diagnostic_aggregator (aggregator_node, root namespace: '
                                          '/diagnostics_agg for rqt_robot_monitor; one per ROS graph) where it '
                                          'is installed'),
        DeclareLaunchArgument('aggregator_params_file',
                              default_value=installed_config('gr_monitor', 'diagnostic_aggregator.yaml'),
                              description="diagnostic_aggregator's analyzers (default: every monitor's "
                                          "statuses under Ground resonance, whatever its namespace)"),
        OpaqueFunction(function=launch_nodes),
    ])
