<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>exo_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the exo suite: starts the model, controller, CAN driver and module emulator nodes with their parameter files, and the simulated walk (exo-demo).</description>
  <maintainer email="dev@exo.invalid">exo suite developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>exo_common</exec_depend>
  <exec_depend>exo_module_sim</exec_depend>
  <exec_depend>exo_model</exec_depend>
  <exec_depend>exo_control</exec_depend>
  <exec_depend>exo_can_driver</exec_depend>
  <exec_depend>exo_panel</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <!-- rosbag2 bags: written with rosbags (pip), read by exo-plot / exo-bag with mcap (the pip
       package mcap-ros2-support brings it; tests/test_package_deps.py checks every import) -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
