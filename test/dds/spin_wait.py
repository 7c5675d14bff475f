"""Spin an executor for a while or until a condition: the waits the DDS check scripts share."""

import time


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
