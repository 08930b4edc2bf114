// pas_fake_robot: the core's crowd, laser and base as ROS topics (see pas_ros/fake_robot.h).
#include <exception>
#include <iostream>

#include <ros/ros.h>

#include "pas_ros/fake_robot.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "pas_fake_robot");
  try {
    pas_ros::FakeRobot robot(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("pas_fake_robot: %s", e.what());
    std::cerr << "pas_fake_robot: " << e.what() << std::endl;  // also when rosconsole is quiet
    return 1;
  }
  return 0;
}
