<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ddpc_experiment</name>
  <version>0.1.0</version>
  <description>The paper's three-tank experiment: scenario, in-process closed loop, metrics.</description>
  <maintainer email="dev@ddpc.invalid">ddpc developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ddpc_common</exec_depend>
  <exec_depend>ddpc_plant</exec_depend>
  <exec_depend>ddpc_quadruple_tank</exec_depend>
  <exec_depend>ddpc_estimator</exec_depend>
  <exec_depend>ddpc_controller</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- rosbags (CDR) and mcap (bag files, installed with mcap-ros2-support) are pip rosdep keys:
       `rosdep install` or requirements-ros.txt installs them. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
