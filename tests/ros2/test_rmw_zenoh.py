"""``lookout-deploy ros2 --rmw zenoh --profile bitbots`` against an ``rmw_zenoh`` peer built from
oracles, not from the node's own code: ``rosbags`` writes and reads the CDR payloads of the
pinned Bit-Bots definitions and computes their type hashes, ``eclipse-zenoh``'s ``zenoh.ext``
serializer writes and reads the attachments. The peer checks the node's liveliness tokens
(what ``ros2 node list`` / ``ros2 topic list`` read on an ``rmw_zenoh`` system), replays a traced
game as the Bit-Bots' stack would publish it (head mode, joint states in the ``HeadPan`` /
``HeadTilt`` layout, localisation, ``soccer_vision_3d`` detections with player numbers), and
checks each ``head_motor_goals`` equals eval's goal, that the node stays silent in a head mode
it does not own, and what the goals carry. No live ``rmw_zenoh`` is involved (docs/ros2.md)."""

from __future__ import annotations

import time

import zenoh
from lookout_test_support import free_port
from zenoh import ext

from .robot_stub import GOAL_ATOL, MODEL, NodeProcess, domain_id, percentiles_ms, robot_view, ros_env, stamp, traced_game
from .ros_types import build, typestore

STEPS, SEED = 60, 9
NAMESPACE = "/robot"
ROBOT_IDS = [(1, 2), (2, 1), (2, 3)]  # own:2, opponent:1, opponent:3 -> slots 0, 1, 2
TOPICS = {  # name -> (ROS type, depth)
    "joint_states": ("sensor_msgs/msg/JointState", 1),
    "pose_with_covariance": ("geometry_msgs/msg/PoseWithCovarianceStamped", 1),
    "balls_relative": ("soccer_vision_3d_msgs/msg/BallArray", 10),
    "robots_relative": ("soccer_vision_3d_msgs/msg/RobotArray", 10),
    "head_mode": ("bitbots_msgs/msg/HeadMode", 10),
    "head_motor_goals": ("bitbots_msgs/msg/JointCommand", 10),
}


def dds_name(ros_type: str) -> str:
    pkg, _, name = ros_type.split("/")
    return f"{pkg}::msg::dds_::{name}_"


class Peer:
    """A Zenoh peer speaking rmw_zenoh's keys with rosbags payloads."""

    def __init__(self, endpoint: str, domain: int):
        config = zenoh.Config()
        config.insert_json5("mode", '"peer"')
        config.insert_json5("connect/endpoints", f'["{endpoint}"]')
        config.insert_json5("listen/endpoints", "[]")
        config.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(config)
        self.domain, self.store, self.sequence = domain, typestore(), 0
        self.hashes = {name: self.store.hash_rihs01(t) for name, (t, _) in TOPICS.items()}
        self.gid = bytes(range(16))
        self.goals: list[tuple[float, bytes, bytes]] = []
        self.sub = self.session.declare_subscriber(self.key("head_motor_goals"), lambda s: self.goals.append((time.perf_counter(), s.payload.to_bytes(), s.attachment.to_bytes() if s.attachment else b"")))

    def key(self, name: str) -> str:
        return f"{self.domain}{NAMESPACE}/{name}/{dds_name(TOPICS[name][0])}/{self.hashes[name]}"

    def tokens(self) -> list[str]:
        return [str(r.ok.key_expr) for r in self.session.liveliness().get(f"@ros2_lv/{self.domain}/**", timeout=2.0) if r.ok]

    def put(self, name: str, value: dict) -> None:
        typename = TOPICS[name][0]
        payload = bytes(self.store.serialize_cdr(build(self.store, typename, value), typename, little_endian=True))
        self.sequence += 1
        attachment = ext.z_serialize((ext.Int64(self.sequence), ext.Int64(time.time_ns()), self.gid))
        self.session.put(self.key(name), payload, attachment=attachment)

    def decode(self, payload: bytes):
        return self.store.deserialize_cdr(payload, TOPICS["head_motor_goals"][0])

    def close(self) -> None:
        self.session.close()


def header(step: dict, frame: str) -> dict:
    sec, nanosec = stamp(step)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame}


def publish_step(peer: Peer, step: dict) -> None:
    view = robot_view(step)
    peer.put("joint_states", {"header": header(step, ""), "name": ["HeadPan", "HeadTilt"], "position": [view.pan_rad, -view.tilt_rad], "velocity": [], "effort": []})
    q = dict(zip("xyzw", view.orientation))
    pose = {"position": {"x": view.map_xy[0], "y": view.map_xy[1], "z": 0.0}, "orientation": q}
    peer.put("pose_with_covariance", {"header": header(step, "map"), "pose": {"pose": pose, "covariance": [0.0] * 36}})
    balls = [{"center": {"x": view.ball[0], "y": view.ball[1], "z": 0.0765}, "confidence": {"confidence": 0.9}}] if view.ball else []
    peer.put("balls_relative", {"header": header(step, "base_footprint"), "balls": balls})
    robots = []
    for (team, number), seen in zip(ROBOT_IDS, view.robots):
        if seen:
            center = {"position": {"x": seen[0], "y": seen[1], "z": 0.5}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
            robots.append({"bb": {"center": center, "size": {"x": 0.5, "y": 0.5, "z": 1.0}}, "attributes": {"player_number": number, "team": team, "state": 1, "facing": 0}, "confidence": {"confidence": 0.8}})
    peer.put("robots_relative", {"header": header(step, "base_footprint"), "robots": robots})


def wait(done, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        time.sleep(0.001)
    return done()


def test_bitbots_node_in_rmw_zenohs_key_space(tmp_path):
    overrides, trace = traced_game(tmp_path, STEPS, SEED)
    domain, port = domain_id(), free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    ids = "[" + ", ".join(f"'{'own' if t == 1 else 'opponent'}:{n}'" for t, n in ROBOT_IDS) + "]"
    args = ["--model", str(MODEL), "--env-overrides", str(overrides), "--profile", "bitbots", "--rmw", "zenoh", "--listen", endpoint, "--no-multicast-scouting",
            "--ros-args", "-r", f"__ns:={NAMESPACE}", "-p", "joint_layout:=pan_tilt", "-p", f"robot_ids:={ids}"]
    with NodeProcess(args, ros_env(domain), tmp_path / "node.log") as node:
        peer = None
        try:
            deadline = time.monotonic() + 20
            while peer is None and time.monotonic() < deadline:
                try:
                    peer = Peer(endpoint, domain)
                except zenoh.ZError:
                    time.sleep(0.1)
            assert peer is not None, node.output()
            assert wait(lambda: len(peer.tokens()) >= 7, 15.0), f"tokens: {peer.tokens()}\n{node.output()}"
            tokens = peer.tokens()
            nodes = [t for t in tokens if "/NN/" in t]
            assert len(nodes) == 1 and nodes[0].endswith("/NN/%/%robot/lookout_head"), tokens
            zid = nodes[0].split("/")[2]
            for i, (name, (typename, depth)) in enumerate(TOPICS.items(), start=1):
                kind = "MP" if name == "head_motor_goals" else "MS"
                qos = "::,{}:,:,:,,".format("" if depth == 42 else depth)
                expected = f"@ros2_lv/{domain}/{zid}/0/{i}/{kind}/%/%robot/lookout_head/%robot%{name}/{dds_name(typename)}/{peer.hashes[name]}/{qos}"
                assert expected in tokens, f"{expected} not in {tokens}"
            peer.put("head_mode", {"head_mode": 0})  # TRACK_BALL: the policy's
            time.sleep(0.2)
            latencies, worst, sequences = [], 0.0, []
            for step in trace:
                before = len(peer.goals)
                publish_step(peer, step)
                sent = time.perf_counter()
                assert wait(lambda: len(peer.goals) > before, 2.0), f"no goal for step {step['k']}:\n{node.output()}"
                received, payload, attachment = peer.goals[-1]
                latencies.append(received - sent)
                goal = peer.decode(payload)
                assert list(goal.joint_names) == ["HeadPan", "HeadTilt"]
                pan, tilt = step["goal_rad"]
                diff = max(abs(goal.positions[0] - pan), abs(goal.positions[1] + tilt))
                worst = max(worst, diff)
                assert diff <= GOAL_ATOL, f"step {step['k']}: {list(goal.positions)} vs eval {step['goal_rad']}"
                assert (goal.header.stamp.sec, goal.header.stamp.nanosec) == stamp(step)
                assert list(goal.velocities) == [8.17, 8.17] and list(goal.accelerations) == [14.0, 14.0] and not goal.from_hcm
                seq, ts, gid = ext.z_deserialize(tuple[ext.Int64, ext.Int64, bytes], zenoh.ZBytes(attachment))
                assert len(gid) == 16 and abs(int(ts) - time.time_ns()) < 10e9
                sequences.append(int(seq))
            assert sequences == list(range(sequences[0], sequences[0] + len(sequences))), "sequence numbers count up"
            p50, p99 = percentiles_ms(latencies)
            print(f"rmw_zenoh parity: {len(trace)} steps, max |node - eval| = {worst:.3g} rad; latency p50 {p50:.2f} ms, p99 {p99:.2f} ms")
            # DONT_MOVE is the team's head mover's: the node stays silent.
            peer.put("head_mode", {"head_mode": 3})
            time.sleep(0.2)
            before = len(peer.goals)
            publish_step(peer, dict(trace[-1], stamp_ns=trace[-1]["stamp_ns"] + 100_000_000))
            time.sleep(0.5)
            assert len(peer.goals) == before, "a goal in a head mode the node does not own"
        finally:
            if peer:
                peer.close()
        assert node.stop() == 0, node.output()
