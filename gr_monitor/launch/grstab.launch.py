"""Launch the ground-resonance monitor and, by launch arguments, the simulator and a bag recorder.

    ros2 launch gr_monitor grstab.launch.py                                  # sim + monitor
    ros2 launch gr_monitor grstab.launch.py namespace:=rotor1 record:=true   # in /rotor1, recorded
    ros2 launch gr_monitor grstab.launch.py sim:=false params_file:=my_monitor.yaml

The same graph as grstab.launch.xml. Every node runs in ``namespace`` (its topics are relative:
``/rotor1/gr/rotor_state`` ...; /diagnostics stays at the root). Parameters come from the params
files (installed defaults: share/gr_monitor/config/monitor.yaml, share/gr_sim/config/sim.yaml;
the demo's: monitor_demo.yaml, sim_demo.yaml), then ``preset`` and ``use_sim_time`` from the
launch arguments. With ``use_sim_time:=true`` the simulator runs in sim time
(``real_time:=false``, publishing /clock).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, NotSubstitution, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    namespace = LaunchConfiguration('namespace')
    preset = LaunchConfiguration('preset')
    use_sim_time = LaunchConfiguration('use_sim_time')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='Namespace of every node (e.g. rotor1); empty = the root namespace'),
        DeclareLaunchArgument('preset', default_value='sanches2013',
                              description='Rotor description of simulator and monitor: a preset name or a YAML file'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='true: every node on /clock, the simulator in sim time (publishing it)'),
        DeclareLaunchArgument('sim', default_value='true', description='Start the simulator (gr_sim_node)'),
        DeclareLaunchArgument('record', default_value='false',
                              description='Record the suite topics into an MCAP bag (gr_recorder_node)'),
        DeclareLaunchArgument('params_file',
                              default_value=PathJoinSubstitution([FindPackageShare('gr_monitor'), 'config',
                                                                  'monitor.yaml']),
                              description='Parameters of the monitor (a ROS 2 params file)'),
        DeclareLaunchArgument('sim_params_file',
                              default_value=PathJoinSubstitution([FindPackageShare('gr_sim'), 'config', 'sim.yaml']),
                              description='Parameters of the simulator (a ROS 2 params file)'),
        DeclareLaunchArgument('output_dir', default_value='.',
                              description='Recorder: directory in which the bag is created'),
        DeclareLaunchArgument('bag_name', default_value='',
                              description='Recorder: bag directory name; empty = grstab_<date>-<time>'),
        Node(
            package='gr_monitor', executable='gr_monitor_node', name='gr_monitor', namespace=namespace,
            output='screen',
            parameters=[LaunchConfiguration('params_file'), {'preset': preset, 'use_sim_time': use_sim_time}]),
        Node(
            package='gr_sim', executable='gr_sim_node', name='gr_sim', namespace=namespace, output='screen',
            condition=IfCondition(LaunchConfiguration('sim')),
            parameters=[LaunchConfiguration('sim_params_file'),
                        {'preset': preset, 'real_time': NotSubstitution(use_sim_time)}]),
        Node(
            package='gr_monitor', executable='gr_recorder_node', name='gr_recorder', namespace=namespace,
            output='screen', condition=IfCondition(LaunchConfiguration('record')),
            parameters=[{'output_dir': LaunchConfiguration('output_dir'),
                         'bag_name': LaunchConfiguration('bag_name'), 'use_sim_time': use_sim_time}]),
    ])
