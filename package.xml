<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bha_advisor</name>
  <version>0.1.0</version>
  <description>Digital-twin drilling advisor for a point-the-bit rotary steerable system: predicts build rate, bit tilt and overgauge from the stationary BHA model and publishes advisories.</description>
  <maintainer email="maintainers@bha-advisor.invalid">bha_advisor maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages the code imports (tests/test_packaging.py compares with the imports) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>bha_advisor_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- std_msgs: the Header of every bha_advisor_msgs message the node fills -->
  <exec_depend>std_msgs</exec_depend>
  <!-- the launch files (launch/*.launch.py) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <!-- Python libraries by rosdep key (rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-defusedxml</exec_depend>
  <!-- pyserial: the WITS bridge's serial source (wits.source: serial; the `serial` extra of setup.py) -->
  <exec_depend>python3-serial</exec_depend>
  <!-- No rosdep key; installed by pip from setup.py's install_requires: mcap, mcap-ros2-support,
       lz4, zstandard (MCAP chunk compression), rerun-sdk, lasio. Optional extras, by pip:
       dask[distributed] (fleet), asyncua (opcua). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
