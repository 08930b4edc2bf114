#!/usr/bin/python3
"""Plays a recorded core-env world to pas_driver as ROS messages, one observation at a time.

Run with the Python that has rospy (Debian's /usr/bin/python3), against a running roscore:

    world_player.py WORLD.json OUT.json

WORLD.json (written by tests/test_obs_parity.py from the core env through the Python bindings):
``kinematics`` (holonomic or unicycle); ``goal`` [x, y] in map; ``laser`` {angle_min,
angle_increment, num_beams, range_min, range_max} (the core's beam layout, in the robot's own
frame); ``steps``: per env step ``x, y, yaw`` (robot pose in map [m, rad]), ``vx, vy``
(world-frame velocity [m/s]), ``v, omega`` (unicycle speed along the heading [m/s] and yaw rate
[rad/s]), ``people`` ([[x, y], ...] the humans the core detected, map frame [m]) and ``scan``
(the core's ranges [m], +inf for no return); optional ``laser_yaw_beams`` (m, default 0): the
laser is mounted on base_link turned by m beam increments (its x axis at m * angle_increment
[rad] in base_link), so its scan is the core's shifted by m beams and its detections are turned
with it.

Per step, as the fake robot publishes them (one stamp for all): TF map -> base_link (yaw as a
quaternion about z; base_link -> laser is a static identity), odometry (twist in base_link,
REP-105: a unicycle's as the Kobuki reports it, linear.x = v, linear.y = 0, angular.z = omega; a
holonomic base's world velocity rotated into base_link), detections as a PoseArray in the laser
frame (DR-SPAAM's convention), then the scan. The player then waits for the
driver's grid on /pas_driver/grid with that stamp, keeps it, and lets at least one time step
pass (the driver samples observations every 0.25 s on the scan clock) before the next step.
OUT.json: the grids (``data`` row-major int8, ``width``, ``height``, ``resolution``,
``origin`` [x, y], ``origin_yaw`` [rad], ``stamp``) in step order; a step whose grid does not come within 5 s ends
the run with a non-zero exit status and a line saying which.
"""

import json
import math
import sys
import time

import rospy
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, TransformStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

STEP_PERIOD = 0.3  # [s] wall time between steps: more than the driver's 0.25 s time step


def yaw_quat(q, yaw):
    q.z, q.w = math.sin(yaw / 2), math.cos(yaw / 2)


def transform(parent, child, x, y, yaw, stamp):
    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
    t.transform.translation.x, t.transform.translation.y = x, y
    yaw_quat(t.transform.rotation, yaw)
    return t


def wait_for(cond, timeout, what):
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end or rospy.is_shutdown():
            sys.exit(f"world_player: {what} within {timeout} s")
        time.sleep(0.01)


def main():
    world = json.load(open(sys.argv[1]))
    out_path = sys.argv[2]
    rospy.init_node("world_player", disable_signals=True)
    grids = {}
    rospy.Subscriber("/pas_driver/grid", OccupancyGrid,
                     lambda g: grids.__setitem__(g.header.stamp.to_nsec(), g))
    tf_pub = rospy.Publisher("/tf", TFMessage, queue_size=10)
    tf_static = rospy.Publisher("/tf_static", TFMessage, queue_size=1, latch=True)
    odom_pub = rospy.Publisher("odom", Odometry, queue_size=10)
    det_pub = rospy.Publisher("detections", PoseArray, queue_size=10)
    scan_pub = rospy.Publisher("scan", LaserScan, queue_size=10)
    goal_pub = rospy.Publisher("move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
    pubs = (tf_pub, tf_static, odom_pub, det_pub, scan_pub, goal_pub)
    wait_for(lambda: all(p.get_num_connections() > 0 for p in pubs), 20, "pas_driver did not subscribe")
    lz = world["laser"]
    mount = world.get("laser_yaw_beams", 0)
    mount_yaw = mount * lz["angle_increment"]
    tf_static.publish(TFMessage([transform("base_link", "laser", 0, 0, mount_yaw,
                                           rospy.Time.now())]))
    time.sleep(1.0)  # the driver's grid publisher sees this subscriber; its LCM link is up

    goal = PoseStamped()
    goal.header.frame_id, goal.header.stamp = "map", rospy.Time.now()
    goal.pose.position.x, goal.pose.position.y = world["goal"]
    goal.pose.orientation.w = 1.0
    goal_pub.publish(goal)
    time.sleep(0.3)

    out = []
    for k, st in enumerate(world["steps"]):
        t0 = time.monotonic()
        stamp = rospy.Time.now()
        x, y, yaw = st["x"], st["y"], st["yaw"]
        c, s = math.cos(yaw), math.sin(yaw)
        tf_pub.publish(TFMessage([transform("map", "base_link", x, y, yaw, stamp)]))
        od = Odometry()
        od.header.stamp, od.header.frame_id, od.child_frame_id = stamp, "map", "base_link"
        od.pose.pose.position.x, od.pose.pose.position.y = x, y
        yaw_quat(od.pose.pose.orientation, yaw)
        if world["kinematics"] == "unicycle":
            od.twist.twist.linear.x, od.twist.twist.angular.z = st["v"], st["omega"]
        else:
            od.twist.twist.linear.x = c * st["vx"] + s * st["vy"]
            od.twist.twist.linear.y = -s * st["vx"] + c * st["vy"]
        odom_pub.publish(od)
        pa = PoseArray()
        pa.header.stamp, pa.header.frame_id = stamp, "laser"
        c, s = math.cos(yaw + mount_yaw), math.sin(yaw + mount_yaw)  # the laser's axes
        for hx, hy in st["people"]:
            p = Pose()
            p.position.x = c * (hx - x) + s * (hy - y)
            p.position.y = -s * (hx - x) + c * (hy - y)
            p.orientation.w = 1.0
            pa.poses.append(p)
        det_pub.publish(pa)
        time.sleep(0.05)  # pose, odometry and detections reach the driver before the scan
        sc = LaserScan()
        sc.header.stamp, sc.header.frame_id = stamp, "laser"
        sc.angle_min, sc.angle_increment = lz["angle_min"], lz["angle_increment"]
        sc.angle_max = lz["angle_min"] + lz["angle_increment"] * (lz["num_beams"] - 1)
        sc.scan_time = 0.1
        sc.range_min, sc.range_max = lz["range_min"], lz["range_max"]
        # Laser beam j points along base_link angle angle_min + (j + mount) * increment: the
        # core's beam j + mount.
        sc.ranges = st["scan"][mount:] + st["scan"][:mount]
        scan_pub.publish(sc)
        key = stamp.to_nsec()
        wait_for(lambda: key in grids, 5, f"no grid for step {k}")
        g = grids[key]
        out.append({"data": list(g.data), "width": g.info.width, "height": g.info.height,
                    "resolution": g.info.resolution,
                    "origin": [g.info.origin.position.x, g.info.origin.position.y],
                    "origin_yaw": 2 * math.atan2(g.info.origin.orientation.z,
                                                 g.info.origin.orientation.w),
                    "stamp": key})
        time.sleep(max(0.0, STEP_PERIOD - (time.monotonic() - t0)))
    json.dump(out, open(out_path, "w"))


if __name__ == "__main__":
    main()
