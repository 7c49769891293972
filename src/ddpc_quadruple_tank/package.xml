<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ddpc_quadruple_tank</name>
  <version>0.1.0</version>
  <description>Johansson's quadruple-tank process (IEEE TCST 2000), a second benchmark plant, and its ROS 2 node.</description>
  <maintainer email="dev@ddpc.invalid">ddpc developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ddpc_common</exec_depend>
  <exec_depend>ddpc_plant</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
