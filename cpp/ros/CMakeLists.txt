# The deployment layer around the core (included by the top-level CMakeLists.txt when lcm is
# found):
#
#   pas_deploy        pure code, no ROS: safety gate, scan -> grid stack conversion, laser-cluster
#                     person detector, the person tracker and obs-orca's action (the prior of a
#                     policy that corrects obs-orca), guarded LCM decoders (core + generated
#                     pas_lcm headers), the policy file's geometry (model_metadata), the replay's
#                     order from the driver's receipt log (receipt_log)
#   pas_deploy_tests  GoogleTest suite of pas_deploy (when GTest is found)
#   pas_driver_lib    the driver's code: ObservationStream (inputs -> observations) and the ROS
#                     I/O class Driver                      } when roscpp, tf2_ros, sensor_msgs,
#   pas_driver        ROS 1 driver node                     } geometry_msgs and nav_msgs are
#   pas_fake_robot    ROS 1 fake robot node                 } found with pkg-config
#   pas_replay        a rosbag of the driver's inputs -> its observations (LCM log), through
#                     pas_driver_lib (python -m pas.replay); when rosbag_storage is also found
#
# The nodes are also placed in <build>/ros/pas_ros/ beside a generated package.xml, with
# pas_infer and pas_lcm_hub wrapper scripts, so that with ROS_PACKAGE_PATH=<build>/ros roslaunch
# finds them as package "pas_ros" (launch/sim.launch, launch/turtlebot2i.launch).

add_library(pas_deploy STATIC
  src/command_gate.cc
  src/scan_conversion.cc
  src/cluster_detector.cc
  src/person_tracker.cc
  src/obs_orca.cc
  src/lcm_guard.cc
  src/model_metadata.cc
  src/receipt_log.cc
)
target_include_directories(pas_deploy PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(pas_deploy PUBLIC pas_core pas_lcm_cpp)
target_compile_options(pas_deploy PRIVATE -Wall -Wextra)
# The tracker's velocities and obs-orca's inputs must be the simulator's bit for bit: no FMA
# contraction there, as in the core.
set_source_files_properties(src/person_tracker.cc src/obs_orca.cc PROPERTIES
                            COMPILE_OPTIONS "-ffp-contract=off;-fno-fast-math")

find_package(GTest QUIET)
if(GTest_FOUND AND PAS_BUILD_TESTS)
  add_executable(pas_deploy_tests
    tests/command_gate_test.cc
    tests/scan_conversion_test.cc
    tests/cluster_detector_test.cc
    tests/person_tracker_test.cc
    tests/obs_orca_test.cc
    tests/lcm_guard_test.cc
    tests/model_metadata_test.cc
    tests/receipt_log_test.cc
  )
  target_link_libraries(pas_deploy_tests PRIVATE pas_deploy GTest::gtest GTest::gtest_main)
  include(GoogleTest)
  gtest_discover_tests(pas_deploy_tests DISCOVERY_TIMEOUT 60)
endif()

find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(PAS_ROS1 QUIET IMPORTED_TARGET
    roscpp tf2_ros sensor_msgs geometry_msgs nav_msgs)
endif()
if(NOT PAS_ROS1_FOUND)
  message(STATUS "pas: roscpp not found (pkg-config), skipping pas_driver and pas_fake_robot")
  return()
endif()
message(STATUS "pas: building the ROS 1 driver and fake robot (roscpp ${PAS_ROS1_roscpp_VERSION})")

set(PAS_ROS_PKG_DIR ${CMAKE_BINARY_DIR}/ros/pas_ros)
add_library(pas_driver_lib STATIC src/driver.cc src/observation_stream.cc)
target_link_libraries(pas_driver_lib PUBLIC pas_deploy PkgConfig::PAS_ROS1 lcm Threads::Threads)
target_compile_options(pas_driver_lib PRIVATE -Wall -Wextra)
add_executable(pas_driver nodes/driver_node.cc)
target_link_libraries(pas_driver PRIVATE pas_driver_lib)
add_executable(pas_fake_robot nodes/fake_robot_node.cc src/fake_robot.cc)
target_link_libraries(pas_fake_robot PRIVATE pas_core PkgConfig::PAS_ROS1)
target_include_directories(pas_fake_robot PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
set(PAS_ROS_NODES pas_driver pas_fake_robot)

# rosbag_storage (librosbag-storage-dev) for pas_replay. Its pkg-config file requires pluginlib,
# which Debian ships without one (and whose CMake config needs ament), and rosbag/bag.h includes
# pluginlib's headers, which include class_loader's, ament_index_cpp's, rcpputils' and rcutils':
# so the library and each header directory are found one by one.
find_library(PAS_ROSBAG_STORAGE_LIB rosbag_storage)
set(PAS_ROSBAG_INCLUDE_DIRS)
set(PAS_ROSBAG_FOUND ${PAS_ROSBAG_STORAGE_LIB})
foreach(h rosbag/bag.h pluginlib/class_loader.hpp class_loader/class_loader.hpp
          ament_index_cpp/get_resource.hpp rcpputils/shared_library.hpp rcutils/logging_macros.h)
  string(MAKE_C_IDENTIFIER "PAS_INC_${h}" var)
  find_path(${var} ${h} PATH_SUFFIXES pluginlib class_loader ament_index_cpp rcpputils rcutils)
  if(${var})
    list(APPEND PAS_ROSBAG_INCLUDE_DIRS ${${var}})
  else()
    set(PAS_ROSBAG_FOUND OFF)
  endif()
endforeach()
if(PAS_ROSBAG_FOUND)
  add_executable(pas_replay tools/replay.cc)
  target_include_directories(pas_replay SYSTEM PRIVATE ${PAS_ROSBAG_INCLUDE_DIRS})
  # boost/property_tree's JSON writer still includes the deprecated boost/bind.hpp
  target_compile_definitions(pas_replay PRIVATE BOOST_BIND_GLOBAL_PLACEHOLDERS)
  target_link_libraries(pas_replay PRIVATE pas_driver_lib ${PAS_ROSBAG_STORAGE_LIB}
                        console_bridge)
  list(APPEND PAS_ROS_NODES pas_replay)
else()
  message(STATUS "pas: rosbag_storage not found, skipping pas_replay (python -m pas.replay)")
endif()
# The observation stream on constructed messages: roscpp's message types and tf2, no master.
# Not in the sanitizer build, whose ctest runs with leak detection on: roscpp's libraries are not
# instrumented (the stream runs under ASan in the driver, scripts/sanitize.sh --with-ros).
if(GTest_FOUND AND PAS_BUILD_TESTS AND NOT PAS_SANITIZE)
  add_executable(pas_stream_tests tests/observation_stream_test.cc)
  target_link_libraries(pas_stream_tests PRIVATE pas_driver_lib GTest::gtest GTest::gtest_main)
  target_compile_options(pas_stream_tests PRIVATE -Wall -Wextra)
  gtest_discover_tests(pas_stream_tests DISCOVERY_TIMEOUT 60)
endif()
foreach(t ${PAS_ROS_NODES})
  target_compile_options(${t} PRIVATE -Wall -Wextra)
  set_target_properties(${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PAS_ROS_PKG_DIR})
endforeach()

# A minimal ROS package around the build products, for rosrun / roslaunch.
find_package(Python 3.9 COMPONENTS Interpreter QUIET)
file(WRITE ${PAS_ROS_PKG_DIR}/package.xml
"<?xml version=\"1.0\"?>
<!-- generated by cpp/ros/CMakeLists.txt -->
<package format=\"2\">
  <name>pas_ros</name>
  <version>${PROJECT_VERSION}</version>
  <description>PaS crowd navigation: driver, fake robot and inference process</description>
  <maintainer email=\"pas@example.org\">pas</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
</package>
")
file(WRITE ${PAS_ROS_PKG_DIR}/pas_infer
"#!/bin/sh
# generated by cpp/ros/CMakeLists.txt: the inference process with this checkout's Python code
export PYTHONPATH=\"${PROJECT_SOURCE_DIR}/python\${PYTHONPATH:+:\$PYTHONPATH}\"
exec \"\${PAS_PYTHON:-${Python_EXECUTABLE}}\" -m pas.infer \"$@\"
")
file(WRITE ${PAS_ROS_PKG_DIR}/pas_lcm_hub
"#!/bin/sh
# generated by cpp/ros/CMakeLists.txt: the lcm wheel's TCP hub on 127.0.0.1 (port as argument)
export PYTHONPATH=\"${PROJECT_SOURCE_DIR}/python\${PYTHONPATH:+:\$PYTHONPATH}\"
port=\"\${1:-7700}\"
exec \"\${PAS_PYTHON:-${Python_EXECUTABLE}}\" -m pas.lcm_tools hub --port \"\$port\"
")
execute_process(COMMAND chmod 755 ${PAS_ROS_PKG_DIR}/pas_infer ${PAS_ROS_PKG_DIR}/pas_lcm_hub)
