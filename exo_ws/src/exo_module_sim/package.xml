<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>exo_module_sim</name>
  <version>0.1.0</version>
  <description>Test equipment: emulated hip and knee motor-reduction modules (CANopen CiA 402 slaves with a leg plant) for hardware-in-the-loop tests on vcan and the simulated walk. Not for the exo computer's product graph.</description>
  <maintainer email="dev@exo.invalid">exo suite developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>exo_common</exec_depend>
  <exec_depend>exo_model</exec_depend>
  <exec_depend>exo_can_driver</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>canopen-pip</exec_depend>
  <exec_depend>python3-hypothesis</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
