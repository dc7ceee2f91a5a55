"""``lookout-deploy ros2 --profile ros2-control`` against a real ROS 2 (rclpy on Fast DDS, from
the Python wheels): a robot stub replays a traced game step by step, publishing what the
robot's stack would publish from the simulation's state (joint states, its localisation in the
map frame, ball and slot-ordered robot detections relative to its base), and checks that each
``forward_position_controller/commands`` goal equals the goal of ``lookout-deploy eval``'s
action on the same step, to 1e-6 rad. It measures the latency from the last input of a step
to its goal, checks the node is visible in the ROS graph, and that bad input holds the head.

The stub applies the node's goals by construction: the trace's next step is the state those
goals lead to, because each goal is checked equal to the one that produced it."""

from __future__ import annotations

import time

import pytest
# The ROS 2 wheels of learner[test]: a missing one is a failure, not a skip.
import rclpy
from geometry_msgs.msg import Pose, PoseArray, PoseWithCovarianceStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from .robot_stub import GOAL_ATOL, MODEL, NodeProcess, domain_id, percentiles_ms, robot_view, ros_env, stamp, traced_game

STEPS, SEED = 150, 5
NAMESPACE = "/robot"
DISCOVERY_S = 30.0
GOAL_TIMEOUT_S = 2.0


class Stub:
    """The robot's side: publishers of the node's inputs, a subscription to its goals."""

    def __init__(self, domain: int):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("robot_stub", namespace=NAMESPACE, context=self.context)
        qos = lambda depth: QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)  # noqa: E731
        self.joints = self.node.create_publisher(JointState, "joint_states", qos(1))
        self.pose = self.node.create_publisher(PoseWithCovarianceStamped, "pose", qos(1))
        self.balls = self.node.create_publisher(PoseArray, "ball_detections", qos(10))
        self.robots = self.node.create_publisher(PoseArray, "robot_detections", qos(10))
        self.goals: list[tuple[float, list[float]]] = []
        self.sub = self.node.create_subscription(Float64MultiArray, "forward_position_controller/commands", lambda m: self.goals.append((time.perf_counter(), list(m.data))), qos(10))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return done()

    def matched(self) -> bool:
        pubs = (self.joints, self.pose, self.balls, self.robots)
        return all(p.get_subscription_count() > 0 for p in pubs) and self.sub.get_publisher_count() > 0

    def publish_step(self, step: dict, joint_stamp: dict | None = None) -> None:
        """Publishes one traced step (the joint states stamped ``joint_stamp`` when given)."""
        view = robot_view(step)
        sec, nanosec = stamp(step)
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = joint_stamp or (sec, nanosec)
        js.name, js.position = ["head_yaw_joint", "head_pitch_joint"], [view.pan_rad, view.tilt_rad]
        self.joints.publish(js)
        pose = PoseWithCovarianceStamped()
        pose.header.stamp.sec, pose.header.stamp.nanosec, pose.header.frame_id = sec, nanosec, "map"
        pose.pose.pose.position.x, pose.pose.pose.position.y = view.map_xy
        o = pose.pose.pose.orientation
        o.x, o.y, o.z, o.w = view.orientation
        self.pose.publish(pose)
        balls, robots = PoseArray(), PoseArray()
        for array in (balls, robots):
            array.header.stamp.sec, array.header.stamp.nanosec, array.header.frame_id = sec, nanosec, "base_footprint"
        if view.ball:
            p = Pose()
            p.position.x, p.position.y = view.ball
            balls.poses.append(p)
        for seen in view.robots:
            p = Pose()
            if seen:
                p.position.x, p.position.y = seen
            else:
                p.orientation.w = 0.0  # all-zero quaternion: not detected in this frame
            robots.poses.append(p)
        self.balls.publish(balls)
        self.robots.publish(robots)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def test_ros2_control_node_plays_evals_goals_over_fast_dds(tmp_path, monkeypatch):
    overrides, trace = traced_game(tmp_path, STEPS, SEED)
    domain = domain_id()
    args = ["--model", str(MODEL), "--env-overrides", str(overrides), "--profile", "ros2-control", "--ros-args", "-r", f"__ns:={NAMESPACE}", "-p", "robot_association:=slots"]
    with NodeProcess(args, ros_env(domain), tmp_path / "node.log") as node:
        for key, value in ros_env(domain).items():
            if key.startswith(("ROS_", "RMW_")):
                monkeypatch.setenv(key, value)
        stub = Stub(domain)
        try:
            assert stub.spin_until(stub.matched, DISCOVERY_S), f"no match within {DISCOVERY_S} s:\n{node.output()}"
            graph = lambda: ("lookout_head", NAMESPACE) in stub.node.get_node_names_and_namespaces()  # noqa: E731
            visible = stub.spin_until(graph, 10.0)
            worst, latencies = 0.0, []
            for step in trace:
                before = len(stub.goals)
                stub.publish_step(step)
                sent = time.perf_counter()
                assert stub.spin_until(lambda: len(stub.goals) > before, GOAL_TIMEOUT_S), f"no goal for step {step['k']}:\n{node.output()}"
                received, goal = stub.goals[-1]
                latencies.append(received - sent)
                diff = max(abs(a - b) for a, b in zip(goal, step["goal_rad"]))
                worst = max(worst, diff)
                assert diff <= GOAL_ATOL, f"step {step['k']}: node {goal} vs eval {step['goal_rad']}"
            p50, p99 = percentiles_ms(latencies)
            print(f"parity: {len(trace)} steps, max |node - eval| = {worst:.3g} rad; input-to-goal latency p50 {p50:.2f} ms, p99 {p99:.2f} ms; node in the graph: {visible}")
            # Bad input: joint states 2 s older than the frame hold the head at the measured neck.
            last = trace[-1]
            late = dict(last, stamp_ns=last["stamp_ns"] + 20 * 100_000_000)
            before = len(stub.goals)
            stub.publish_step(late, joint_stamp=stamp(last))
            assert stub.spin_until(lambda: len(stub.goals) > before, GOAL_TIMEOUT_S)
            assert stub.goals[-1][1] == pytest.approx(last["neck_rad"], abs=1e-12), "a hold at the measured neck"
            assert visible, "the node is not in rclpy's graph (ros2 node list)"
        finally:
            stub.close()
        assert node.alive(), node.output()
        assert node.stop() == 0, node.output()
    log = node.output()
    assert "stale_input" in log and "ROS 2 head node stopped" in log, log
