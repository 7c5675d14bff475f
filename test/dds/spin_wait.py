"""
The executor set-up and the waits the DDS check scripts share.

`executor` spins the nodes of a script in one thread; `connect` waits for discovery (every
publisher of the feeder matched, every topic the feeder listens to published); `spin_while`,
`spin_for` and `paced` wait on conditions, never on a fixed time alone.
"""

import time

from rclpy.executors import SingleThreadedExecutor


def executor(*nodes):
    """Return a single-threaded executor spinning ``nodes``."""
    ex = SingleThreadedExecutor()
    for node in nodes:
        ex.add_node(node)
    return ex


def connect(ex, publishers, listener, topics, seconds=5.0):
    """
    Spin ``ex`` until discovery is done, ``seconds`` at most.

    Every one of ``publishers`` has a subscriber and every one of ``topics`` a publisher as
    the node ``listener`` sees them.
    """
    spin_while(ex, lambda: (any(p.get_subscription_count() == 0 for p in publishers)
                            or any(listener.count_publishers(t) == 0 for t in topics)),
               seconds, 0.05)


def spin_while(ex, busy, seconds, step):
    """Spin ``ex`` (``step`` [s] a spin) while ``busy()`` holds, for ``seconds`` at most."""
    end = time.monotonic() + seconds
    while time.monotonic() < end and busy():
        ex.spin_once(timeout_sec=step)


def spin_for(ex, seconds, step):
    """Spin ``ex`` for ``seconds`` of wall time, ``step`` [s] a spin."""
    spin_while(ex, lambda: True, seconds, step)


def paced(ex, sent, behind):
    """
    Make a `play` ``before_publish`` hook that sends one message at a time.

    Before each message it spins until ``behind()`` is false (the nodes took what was sent,
    1 s at most), counts the topic in ``sent`` (topic -> messages, only the topics it
    holds) and spins once more without waiting (timers on the sim clock fire).
    """
    def pace(topic):
        spin_while(ex, behind, 1.0, 0.001)
        if topic in sent:
            sent[topic] += 1
        ex.spin_once(timeout_sec=0.0)
    return pace
