#!/usr/bin/env python3
"""Overload publisher for the simulated chain (run with the system python3 that has rospy).

    python3 ros_flood.py [--factor 2] [--detections 500] [--seconds 30]

For every /scan, /odom and /dr_spaam_detections message of the fake robot it publishes
factor - 1 more copies with a fresh stamp (so the driver sees `factor` times the nominal rate),
and every detections message is replaced by arrays of `detections` poses (random, within 8 m of
the laser, in the fake robot's detection frame). Messages it published itself are not echoed.
Prints one line of counts at the end.
"""

import argparse
import copy
import random

import rospy
from geometry_msgs.msg import Pose, PoseArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--factor", type=int, default=2)
    ap.add_argument("--detections", type=int, default=500)
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args(rospy.myargv()[1:])
    rospy.init_node("pas_flood", anonymous=True, disable_signals=False)
    me = rospy.get_name()
    rng = random.Random(0)
    pubs = {"/scan": rospy.Publisher("/scan", LaserScan, queue_size=20),
            "/odom": rospy.Publisher("/odom", Odometry, queue_size=40),
            "/dr_spaam_detections": rospy.Publisher("/dr_spaam_detections", PoseArray,
                                                    queue_size=20)}
    sent = {k: 0 for k in pubs}

    def crowd(header):
        pa = PoseArray()
        pa.header = copy.deepcopy(header)
        pa.header.stamp = rospy.Time.now()
        for _ in range(args.detections):
            p = Pose()
            p.position.x, p.position.y = rng.uniform(-8, 8), rng.uniform(-8, 8)
            p.orientation.w = 1.0
            pa.poses.append(p)
        return pa

    def relay(topic):
        def cb(msg):
            if msg._connection_header.get("callerid") == me:
                return
            for _ in range(args.factor - (0 if topic == "/dr_spaam_detections" else 1)):
                if topic == "/dr_spaam_detections":
                    out = crowd(msg.header)
                else:
                    out = copy.deepcopy(msg)
                    out.header.stamp = rospy.Time.now()
                pubs[topic].publish(out)
                sent[topic] += 1
        return cb

    subs = [rospy.Subscriber(t, LaserScan if t == "/scan" else Odometry if t == "/odom"
                             else PoseArray, relay(t), queue_size=20) for t in pubs]
    rospy.sleep(args.seconds)
    del subs
    print("flood sent", sent, flush=True)


if __name__ == "__main__":
    main()
