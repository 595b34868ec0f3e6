<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rths_nodes</name>
  <version>0.1.0</version>
  <description>Virtual real-time hybrid simulation of a moored 1:12 wave energy converter: WEC body,
    rate transition / Froude scaler, MoorDyn mooring, actuator proxy, lock-step clock and MCAP
    recorder as rclpy nodes.</description>
  <maintainer email="rths@example.org">rths_nodes developers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>rths_interfaces</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
