"""Launch the exo node graph on a real ROS 2 Jazzy install (the exo computer).

    ros2 launch exo_bringup exo.launch.py                 # real modules on can0
    ros2 launch exo_bringup exo.launch.py emulate:=true   # emulated modules on vcan0 (HIL)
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

Each node reads its package's parameter file (installed to share/<pkg>/config); the arguments
below choose the bus and the graph profile (exo_common.profile: realtime, the default, = those
files as they are). Every node runs in the graph's namespace (exo_common.contract.NAMESPACE,
"exo"), so their relative topic names resolve to /exo/reference etc. Not exercised on the
development machine (no launch there): the same graph is started there by exo-bringup / exo-demo,
whose argument lists this mirrors.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from exo_common import contract
from exo_common import profile as graph_profile


def params(pkg, name):
    return os.path.join(get_package_share_directory(pkg), "config", name)


def profiled_nodes(context):
    """The nodes, each with the graph profile's parameters for its process over its files'."""
    prof = graph_profile.load(LaunchConfiguration("profile").perform(context))
    emulate = LaunchConfiguration("emulate")
    # evaluated to the text of a YAML list, which launch_ros parses into the string-array parameter
    channels = PythonExpression(["\"['vcan0']\" if '", emulate, "' == 'true' else \"['can0']\""])
    ns = contract.NAMESPACE
    # the model node declares its file's keys by their nested names (model_node.load, gait.speed_m_s)
    return [
        Node(package="exo_model", executable="model_node", name=contract.MODEL_NODE, namespace=ns,
             parameters=[params("exo_model", "exo_model.yaml"),
                         {"model_node.load": PythonExpression(["'suspended' if '", emulate, "' == 'true' else 'ground'"])},
                         prof.parameters("model_node")]),
        Node(package="exo_module_sim", executable="module_emulator", name=contract.MODULE_EMULATOR, namespace=ns,
             parameters=[params("exo_can_driver", "can_driver.yaml"), prof.parameters("module_emulator"),
                         {"channels": ["vcan0"]}],
             condition=IfCondition(emulate)),
        # the CAN driver and the controller composed in one process (nodes can_driver, controller):
        # the controller's update runs in the driver's bus cycle. Both parameter files apply to both
        # nodes ('/**'); each node declares its own.
        Node(package="exo_bringup", executable="control_process", namespace=ns,
             parameters=[params("exo_can_driver", "can_driver.yaml"), params("exo_control", "exo_control.yaml"),
                         prof.parameters("control_process"),
                         {"channels": channels, "autostart": True, "can_log": LaunchConfiguration("can_log")}]),
    ]


def generate_launch_description():
    return LaunchDescription([
        # anyone who can discover the graph can publish into it (README: the graph's threat): by
        # default only processes of this computer can; a tablet or a second computer is let in on
        # purpose, by range or by name
        DeclareLaunchArgument("discovery_range", default_value="LOCALHOST",
                              choices=["LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT"],
                              description="ROS_AUTOMATIC_DISCOVERY_RANGE of every node"),
        DeclareLaunchArgument("static_peers", default_value="",
                              description="ROS_STATIC_PEERS: ';'-separated hosts let in beyond the range"),
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", LaunchConfiguration("discovery_range")),
        SetEnvironmentVariable("ROS_STATIC_PEERS", LaunchConfiguration("static_peers")),
        DeclareLaunchArgument("emulate", default_value="false", description="module emulator on vcan0"),
        DeclareLaunchArgument("profile", default_value="realtime", choices=list(graph_profile.names()),
                              description="graph profile: timeouts and rate (exo_common/config/graph.yaml)"),
        DeclareLaunchArgument("record", default_value="true", description="record the walk (recorder node)"),
        DeclareLaunchArgument("bag", default_value="", description="bag directory; '' = rosbag2_<date> here"),
        DeclareLaunchArgument("can_log", default_value="", description="CAN log of the driver (.log / .asc); '' = none"),
        DeclareLaunchArgument("panel", default_value="true", description="the operator panel (exo_panel, port 8080)"),
        DeclareLaunchArgument("panel_host", default_value="127.0.0.1",
                              description="address the panel serves on; 0.0.0.0 = the exo's network (token for all)"),
        OpaqueFunction(function=profiled_nodes),
        Node(package="exo_panel", executable="exo_panel", name=contract.PANEL, namespace=contract.NAMESPACE,
             parameters=[params("exo_panel", "exo_panel.yaml"), {"host": LaunchConfiguration("panel_host")}],
             condition=IfCondition(LaunchConfiguration("panel"))),
        Node(package="exo_bringup", executable="recorder", name=contract.RECORDER, namespace=contract.NAMESPACE,
             parameters=[params("exo_bringup", "recorder.yaml"), {"output": LaunchConfiguration("bag")}],
             condition=IfCondition(LaunchConfiguration("record"))),
    ])
