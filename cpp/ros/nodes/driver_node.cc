// pas_driver: the ROS 1 side of the deployment chain (see pas_ros/driver.h and
// launch/driver_params.yaml).
#include <exception>
#include <iostream>

#include <ros/ros.h>

#include "pas_ros/driver.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "pas_driver");
  try {
    pas_ros::Driver driver(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("pas_driver: %s", e.what());
    std::cerr << "pas_driver: " << e.what() << std::endl;  // also when rosconsole is quiet
    return 1;
  }
  return 0;
}
