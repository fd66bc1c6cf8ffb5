"""Does the rmw report a full subscription queue as rmw's message_lost event? A publisher in a
child process sends 3,000 messages at 1 kHz to a RELIABLE, KEEP_LAST depth-5 subscription
whose callback takes 2 ms; this process counts what reached the callback, what the gaps in
the publication sequence numbers say was overwritten, and the message_lost events.

Prints one JSON object. Run by hand (``make bench``), never inside the tests.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
COUNT, RATE, DEPTH, CALLBACK_S = 3000, 1000.0, 5, 0.002


def publish() -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node("lost_pub")
    pub = node.create_publisher(
        Float64MultiArray, "lost_check", QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    )
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    t0 = time.monotonic()
    for k in range(COUNT):
        while time.monotonic() < t0 + k / RATE:
            pass
        pub.publish(Float64MultiArray(data=[float(k)]))
    end = time.monotonic() + 2.0
    while time.monotonic() < end:  # keep the writer up while the reader drains
        rclpy.spin_once(node, timeout_sec=0.05)


def main() -> None:
    if sys.argv[1:] == ["publish"]:
        publish()
        return
    from domain_coordinator import domain_id

    with domain_id() as did:
        os.environ["ROS_DOMAIN_ID"] = str(did)
        import rclpy
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64MultiArray

        rclpy.init()
        node = rclpy.create_node("lost_sub")
        st = {"received": 0, "sequence_gaps": 0, "last": None, "message_lost_events": 0}

        def cb(msg, info):
            st["received"] += 1
            seq = info["publication_sequence_number"]
            if st["last"] is not None and seq > st["last"] + 1:
                st["sequence_gaps"] += seq - st["last"] - 1
            st["last"] = seq
            time.sleep(CALLBACK_S)

        def lost(event):
            st["message_lost_events"] += event.total_count_change

        node.create_subscription(
            Float64MultiArray,
            "lost_check",
            cb,
            QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE),
            event_callbacks=SubscriptionEventCallbacks(message_lost=lost),
        )
        child = subprocess.Popen([sys.executable, __file__, "publish"])
        deadline = time.monotonic() + 60.0
        while child.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.01)
        if child.poll() is None:
            child.kill()
        child.wait()
        import rclpy.utilities

        out = {
            "benchmark": "message_lost_event",
            "rmw": rclpy.utilities.get_rmw_implementation_identifier(),
            "published": COUNT,
            "rate_hz": RATE,
            "depth": DEPTH,
            "callback_s": CALLBACK_S,
            **{k: v for k, v in st.items() if k != "last"},
            "machine": {
                "cores": os.cpu_count(),
                "python": platform.python_version(),
                "processor": platform.machine(),
            },
        }
        node.destroy_node()
        rclpy.try_shutdown()
        print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
