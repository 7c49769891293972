<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ddpc_controller</name>
  <version>0.1.0</version>
  <description>Min-norm LS and predictive controllers (eqs. 22-32) and their ROS 2 node.</description>
  <maintainer email="dev@ddpc.invalid">ddpc developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ddpc_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>ddpc_estimator</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- osqp (the QP solver) and daqp (the optional exact backend) have no Debian package and no rosdep
       key: pip installs them from requirements-ros.txt (README, "On ROS 2"). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
