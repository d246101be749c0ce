<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>exo_panel</name>
  <version>0.1.0</version>
  <description>Operator panel of the exo suite: a node that serves a web page (state, live joint plots, the operator's controls) and an HTTP API, talking to the graph through its topics and services.</description>
  <maintainer email="dev@exo.invalid">exo suite developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>exo_common</exec_depend>
  <exec_depend>exo_control</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-aiohttp</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the page's charts: uPlot from npm (package.json, package-lock.json: npm ci before the build) -->
  <build_depend>npm</build_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-selenium</test_depend>
  <test_depend>chromedriver</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>chromium-browser</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
