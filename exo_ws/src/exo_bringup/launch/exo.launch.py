"""Launch the exo node graph on a real ROS 2 Jazzy install (the exo computer).

    ros2 launch exo_bringup exo.launch.py                 # real modules on can0
    ros2 launch exo_bringup exo.launch.py emulate:=true   # emulated modules on vcan0 (HIL)
    ros2 launch exo_bringup exo.launch.py enable_on_start:=true
                                                          # configure and enable the modules at start
    ros2 launch exo_bringup exo.launch.py bag:=/data/walk_042 can_log:=/data/walk_042.log
                                                          # recorder on (default; bag "" = rosbag2_<date>)
    ros2 launch exo_bringup exo.launch.py emulate:=true profile:=simulation
                                                          # a graph profile's timeouts and rate
    ros2 launch exo_bringup exo.launch.py panel_host:=0.0.0.0
                                                          # the operator panel for a tablet on the
                                                          # exo's network (default: this computer only)
    ros2 launch exo_bringup exo.launch.py static_peers:=192.168.1.20
                                                          # a monitoring computer let into the graph
                                                          # (default: discovery on this computer only)

A thin adapter over exo_bringup.launch_args: it declares that module's arguments, hands their
text to ``launch_args.parse`` (each argument parsed there, once, and tested) and starts the
processes ``launch_args.processes`` lists, each with its package's parameter files (installed to
share/<pkg>/config) and the graph profile's values over them (exo_common.profile: realtime, the
default, = those files as they are). The modules are configured and enabled at start only with
``enable_on_start:=true``. Every node runs in the graph's namespace (exo_common.contract.NAMESPACE,
"exo") under its own name (no ``name=``: it would rename every node of a composed process).
Not run on the development machine (no launch there); tests/test_launch_file.py runs this file
against stand-ins of launch's classes.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from exo_bringup import launch_args
from exo_common import contract


def share_file(package: str, name: str) -> str:
    return os.path.join(get_package_share_directory(package), "config", name)


def graph(context):
    """The environment and the processes of the arguments as given (launch_args, parsed once)."""
    args = launch_args.parse({k: LaunchConfiguration(k).perform(context) for k in launch_args.ARGUMENTS})
    env = [SetEnvironmentVariable(k, v) for k, v in launch_args.environment(args).items()]
    return env + [Node(package=p.package, executable=p.executable, namespace=contract.NAMESPACE,
                       parameters=[*(share_file(pkg, f) for pkg, f in p.files), p.parameters])
                  for p in launch_args.processes(args).values()]


def generate_launch_description():
    return LaunchDescription([
        *(DeclareLaunchArgument(k, default_value=default, description=text)
          for k, (default, text) in launch_args.ARGUMENTS.items()),
        OpaqueFunction(function=graph),
    ])
